"""Defects the dynamics identifier's mutation run found, each pinned: a gross outlier after
the library changed answered with a belief over the old entries (or crashed), and corrupt
files loaded (more entries than ``max_situations``, a prior without E[Sigma], a fractional
``dim``, a support that is not a count, metadata that is not a mapping)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.situation.dynamics_identifier import FORMAT, VERSION, DynamicsIdentifier
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW
from sa_agents.util import load_npz_checked, save_npz_atomic
from tests.situation.test_dynamics_identifier_runs_mutation_kills import (
    _ready,
    _rows,
    _with_entries,
)


def _uniform_over(ident, k: int) -> np.ndarray:
    """The answer's posterior for a uniform belief over ``k`` entries and "unknown"."""
    full = np.zeros(ident.posterior_dim)
    full[:k] = full[-1] = 1.0 / (k + 1)
    return full


def _gross(rng) -> np.ndarray:
    x = _rows(rng, 1, 0)[0]
    x[2:] = 1e10
    return x


@pytest.mark.parametrize("symbol", ["bias", "logmgf", "posterior"])
def test_a_gross_outlier_after_an_entry_was_created_answers_with_the_uniform_belief(symbol):
    # before: "bias" / "logmgf" raised a matmul shape error, "posterior" described the
    # entries of before the episode's end_run
    ident = _ready(keep_belief=True, symbol=symbol)
    rng = np.random.default_rng(0)
    for k in (1, 2):
        for x in _rows(rng, 20, k):
            ident.step(x)
        ident.end_run()
    assert len(ident.library) == 2 and len(ident._log_belief) == 2  # one entry, unknown
    out = ident.step(_gross(rng))
    np.testing.assert_array_equal(out.posterior, _uniform_over(ident, 2))
    assert (out.id, out.probability, out.changepoint) == (0, 1.0 / 3.0, False)
    assert out.symbol.shape == (ident.symbol_dim,) and np.all(np.isfinite(out.symbol))


def test_a_forks_gross_outlier_after_the_root_grew_answers_with_the_uniform_belief():
    ident = _ready(symbol="bias")
    rng = np.random.default_rng(0)
    ident.library.add_run(_rows(rng, 50, 0))
    fork = ident.fork()
    for x in _rows(rng, 5, 0):
        fork.step(x)
    ident.library.add_run(_rows(rng, 50, 1))  # the shared library grows
    out = fork.step(_gross(rng))
    np.testing.assert_array_equal(out.posterior, _uniform_over(fork, 2))


def test_a_gross_outlier_after_a_refit_renumbered_the_entries_answers_uniformly():
    # the same number of entries, but a new generation: the old belief's ids mean others now
    ident = _with_entries()
    rng = np.random.default_rng(3)
    for x in _rows(rng, 10, 1):
        ident.step(x)
    lib = ident.library
    lib.set_entries(lib.entries[::-1], lib.supports[::-1])
    out = ident.step(_gross(rng))
    np.testing.assert_array_equal(out.posterior, _uniform_over(ident, 3))


def test_a_gross_outlier_with_an_unchanged_library_keeps_the_belief():
    ident = _with_entries()
    ident.set_training(False)
    rng = np.random.default_rng(3)
    for x in _rows(rng, 10, 1):
        before = ident.step(x).posterior
    out = ident.step(_gross(rng))
    np.testing.assert_allclose(out.posterior, before, rtol=1e-12)
    assert out.id == 1


def _resaved(tmp_path, header_fn=None, arrays_fn=None, **kw) -> str:
    ident = _with_entries(**kw)
    header, arrays = load_npz_checked(ident.save(tmp_path / "ok.npz"), FORMAT, VERSION)
    arrays.pop("__header__", None)
    if header_fn is not None:
        header_fn(header)
    if arrays_fn is not None:
        arrays_fn(arrays)
    return str(save_npz_atomic(tmp_path / "bad.npz", header, arrays))


def _weak_prior(header, arrays, nu: float = 3.0):
    q = 2
    prior = MNIW(np.zeros((3, q)), np.eye(3), nu, np.eye(q), 2)  # nu = q + 1: no E[Sigma]
    meta, prior_arrays = prior.state()
    header["prior"] = meta
    arrays.update({f"prior_{k}": v for k, v in prior_arrays.items()})


def _set(key, value):
    return lambda d: d.update({key: value})


CASES = [
    ("fractional dim", _set("dim", 4.7), None, "dim must be an integer, got 4.7"),
    ("dim a string", _set("dim", "4"), None, "dim must be an integer, got '4'"),
    ("metadata a number", _set("metadata", 5), None, "metadata must be a mapping, got 5"),
    (
        "negative support",
        None,
        lambda a: a["entry_support"].__setitem__(0, -3.0),
        "entry supports must be finite and >= 0, got [-3.0, 200.0, 200.0]",
    ),
    (
        "NaN support",
        None,
        lambda a: a["entry_support"].__setitem__(1, np.nan),
        "entry supports must be finite and >= 0, got [200.0, nan, 200.0]",
    ),
    (
        "prior of another kind",
        lambda h: h["prior"].update(kind="normal_wishart"),
        None,
        "the saved prior is a 'normal_wishart', not a 'matrix_normal_inverse_wishart'",
    ),
]


@pytest.mark.parametrize(
    "header_fn, arrays_fn, reason", [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_a_corrupt_dynamics_identifier_file_is_refused_by_name(
    tmp_path, header_fn, arrays_fn, reason
):
    path = _resaved(tmp_path, header_fn, arrays_fn)
    msg = f"{path} is not a valid dynamics identifier file: {reason}"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        DynamicsIdentifier.load(path)


def test_a_file_with_more_entries_than_max_situations_is_refused(tmp_path):
    # before: it loaded, and the first step failed with a broadcast error
    path = _resaved(tmp_path, lambda h: h["config"].update(max_situations=2))
    msg = (
        f"{path} is not a valid dynamics identifier file: the file holds 3 entries, more "
        "than max_situations=2"
    )
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        DynamicsIdentifier.load(path)
    ok = _resaved(tmp_path, lambda h: h["config"].update(max_situations=3))
    assert len(DynamicsIdentifier.load(ok).library) == 3


def test_the_smallest_prior_nu_above_q_plus_one_loads(tmp_path):
    ident = _with_entries()
    header, arrays = load_npz_checked(ident.save(tmp_path / "ok.npz"), FORMAT, VERSION)
    arrays.pop("__header__", None)
    _weak_prior(header, arrays, nu=3.5)
    path = save_npz_atomic(tmp_path / "weak.npz", header, arrays)
    assert DynamicsIdentifier.load(path).prior.nu == 3.5


def test_a_prior_without_a_noise_covariance_is_refused(tmp_path):
    # before: it loaded, and a 1e8 vector scored prior distance 0.03 (no gross outliers)
    ident = _with_entries()
    header, arrays = load_npz_checked(ident.save(tmp_path / "ok.npz"), FORMAT, VERSION)
    arrays.pop("__header__", None)
    _weak_prior(header, arrays)
    path = save_npz_atomic(tmp_path / "bad.npz", header, arrays)
    msg = f"{path} is not a valid dynamics identifier file: the prior needs nu > q + 1 = 3, got 3.0"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        DynamicsIdentifier.load(path)


def test_warm_up_vectors_are_buffered_once_each_with_their_episode():
    # before: the current episode's warm-up rows went to the buffer twice (once when the
    # prior was built, again as step replayed them), and earlier episodes' rows took the
    # current episode's index, so EM weighted them double and chained across episodes
    ident = DynamicsIdentifier(4, 2, warmup=10, refit_every=0, min_support=5)
    X = _rows(np.random.default_rng(4), 14, 0)
    for x in X[:6]:
        ident.step(x)
    ident.end_run()
    for x in X[6:14]:
        ident.step(x)
    assert ident.prior is not None
    np.testing.assert_array_equal(np.array(ident._buffer), X)
    assert ident._buffer_episodes == [0] * 6 + [1] * 8
    assert ident._since_refit == 14
