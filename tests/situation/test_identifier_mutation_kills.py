"""Exact behaviour of ``sa_agents.situation.identifier`` that its mutation run found unpinned.

``symbol_source="run"`` encodes the current run's own shrunk Gaussian (its last
``match_window`` vectors), zeros while warming up or with no vector in the run; the detector
gets the configured hazard, run cap and confirmation count; a closed run becomes a situation
from exactly ``min_support`` vectors and from exactly ``tau`` away, and with ``refine`` a close
one is pooled into its entry exactly; the changepoint step reports the situation its closed run
created; the residual library holds the residuals of the prior's pooled dynamics; and
``save``/``load`` round-trip every setting, the symbol, the metadata and the library exactly,
with exact messages for every file that is not a valid identifier file.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from sa_agents.situation.bocd import MultivariateBOCD, RegressionBOCD
from sa_agents.situation.config import PaperConfig
from sa_agents.situation.identifier import SituationIdentifier
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.util import save_npz_atomic

D = 3
#: no change can be confirmed (the MAP run is never ``confirm`` long): runs close by end_run only
QUIET = {"hazard_lambda": 1e6, "confirm": 10_000}
PLATFORM_MISMATCH = (
    "the saved library was learned with platform='ground', this env has 'quad': "
    "a library does not transfer across platforms"
)


def _exact(message: str) -> str:
    return f"^{re.escape(message)}$"


def _prior(d: int = D, seed: int = 0) -> NormalWishart:
    return NormalWishart.from_data(np.random.default_rng(seed).normal(size=(40, d)))


def _correlated(n: int, seed: int = 1) -> np.ndarray:
    """(n, 3) rows with strongly correlated entries (so the shrinkage of the correlations shows)."""
    z = np.random.default_rng(seed).normal(size=(n, 3))
    return z @ np.array([[1.0, 0.8, 0.5], [0.0, 0.6, 0.4], [0.0, 0.0, 0.3]])


def _shrunk(X: np.ndarray, a: float, mv: float) -> np.ndarray:
    """``(1 - a) S + a diag(S) + mv I`` of the MLE covariance ``S`` of ``X``, written out."""
    n, d = X.shape
    mu = X.sum(axis=0) / n
    S = np.zeros((d, d))
    for x in X:
        S += np.outer(x - mu, x - mu)
    S /= n
    return (1.0 - a) * S + a * np.diag(np.diag(S)) + mv * np.eye(d)


def _scatter(X: np.ndarray) -> np.ndarray:
    C = X - X.mean(axis=0)
    return C.T @ C


def _logmgf(X: np.ndarray, a: float, mv: float, t: float = 0.1) -> float:
    tv = np.full(X.shape[1], t)
    return float(tv @ X.mean(axis=0) + 0.5 * tv @ _shrunk(X, a, mv) @ tv)


def _dynamics(n: int, seed: int = 3) -> np.ndarray:
    """(n, 4) vectors ``[z1, z2, y1, y2]`` with ``y = z A + b + noise`` (a clear intercept)."""
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(n, 2))
    y = z @ np.array([[0.9, -0.4], [0.3, 0.7]]) + np.array([1.5, -2.0])
    return np.hstack([z, y + 0.1 * rng.normal(size=(n, 2))])


# ------------------------------------------------------------------ _run_symbol
def test_the_run_symbol_is_zero_while_the_prior_warms_up():
    """_run_symbol 1 (the placeholder zeros of the warm-up window are no run)."""
    ident = SituationIdentifier(D, warmup=5, symbol_source="run")
    for x in _correlated(4):
        out = ident.step(x)
        assert ident.detector is None
        assert out.id == -1 and out.run_length >= 1
        np.testing.assert_array_equal(out.symbol, np.zeros(1))


def test_the_run_symbol_is_zero_for_an_outlier_that_opens_a_run():
    """_run_symbol 1, 3, 4 (detector exists, no vector in the run yet)."""
    ident = SituationIdentifier(D, prior=_prior(), symbol_source="run", **QUIET)
    out = ident.step(np.full(D, 1e8))  # a gross outlier: left out of the (empty) run
    assert (out.id, out.run_length, out.distance) == (-1, 0, float("inf"))
    np.testing.assert_array_equal(out.symbol, np.zeros(1))


def test_the_run_symbol_is_the_logmgf_of_the_whole_runs_shrunk_gaussian():
    """_run_symbol 2, 3, 4, 5, 12-23, 25, 26, 28-31, 34, 35."""
    X = _correlated(8)
    ident = SituationIdentifier(
        D, prior=_prior(), symbol_source="run", shrinkage=0.3, min_variance=1e-2, **QUIET
    )
    for k, x in enumerate(X):
        out = ident.step(x)
        assert not out.changepoint and out.run_length == k + 1
        assert out.symbol.shape == (1,) and out.symbol.dtype == np.float64
        assert out.symbol[0] == pytest.approx(_logmgf(X[: k + 1], 0.3, 1e-2), rel=1e-12)
    # one vector: its own mean and the variance floor alone
    first = SituationIdentifier(D, prior=_prior(), symbol_source="run", min_variance=1e-2)
    s = first.step(X[0]).symbol[0]
    assert s == pytest.approx(0.1 * X[0].sum() + 0.5 * 0.01 * 1e-2 * D, rel=1e-12)


def test_the_run_symbol_reads_the_last_match_window_vectors():
    """_run_symbol 6-11."""
    X = _correlated(8, seed=2)
    ident = SituationIdentifier(
        D, prior=_prior(), symbol_source="run", match_window=3, shrinkage=0.3, **QUIET
    )
    for k, x in enumerate(X):
        out = ident.step(x)
        tail = X[max(0, k - 2) : k + 1]
        assert out.symbol[0] == pytest.approx(_logmgf(tail, 0.3, 1e-6), rel=1e-12)


def test_the_run_symbol_with_the_mean_encoding_is_the_runs_mean():
    """_run_symbol 25, 34, 35 (the mean of the rows, per entry)."""
    X = _correlated(5, seed=4)
    ident = SituationIdentifier(D, prior=_prior(), symbol="mean", symbol_source="run", **QUIET)
    for k, x in enumerate(X):
        out = ident.step(x)
        np.testing.assert_allclose(out.symbol, X[: k + 1].mean(axis=0), rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------ _make_detector
def test_the_detector_gets_the_configured_hazard_run_cap_and_confirmation():
    """_make_detector 5, 8, 9, 10 (given prior, and the one built after warm-up)."""
    settings = {"hazard_lambda": 25.0, "max_run_length": 40, "confirm": 3}
    given = SituationIdentifier(D, prior=_prior(), **settings)
    warmed = SituationIdentifier(D, warmup=4, **settings)
    for x in _correlated(4):
        warmed.step(x)
    for ident in (given, warmed):
        det = ident.detector
        assert type(det) is MultivariateBOCD and det.prior is ident.prior
        assert (det.hazard_lambda, det.max_run_length, det.confirm) == (25.0, 40, 3)
    uncapped = SituationIdentifier(D, prior=_prior(), max_run_length=None)
    assert uncapped.detector.max_run_length is None


# ------------------------------------------------------------------ _close
def test_a_run_of_exactly_min_support_vectors_becomes_a_situation():
    """_close 3 (and the one shorter is not added)."""
    X = _correlated(6)
    ident = SituationIdentifier(D, prior=_prior(), min_support=6, **QUIET)
    for x in X:
        ident.step(x)
    assert ident.end_run() == 0
    assert ident.library[0].support == 6
    np.testing.assert_allclose(ident.library[0].mean, X.mean(axis=0), rtol=1e-12)
    short = SituationIdentifier(D, prior=_prior(), min_support=7, **QUIET)
    for x in X:
        short.step(x)
    assert short.end_run() is None and len(short.library) == 0


def test_a_run_exactly_tau_from_its_closest_situation_is_novel():
    """_close 6: ``dist >= tau`` creates; just under tau does not."""
    run1, run2 = _correlated(10, seed=5), _correlated(10, seed=6) + 0.5
    ref = SituationIdentifier(D, prior=_prior(), min_support=5, **QUIET)
    for x in run1:
        ref.step(x)
    assert ref.end_run() == 0
    k, dist = ref.library.closest(run2)
    assert k == 0 and 0.0 < dist < 1e3
    for tau, created in [(dist, 1), (float(np.nextafter(dist, np.inf)), None)]:
        ident = SituationIdentifier(D, prior=_prior(), min_support=5, tau=tau, **QUIET)
        for x in run1:
            ident.step(x)
        assert ident.end_run() == 0
        for x in run2:
            ident.step(x)
        assert ident.end_run() == created
        assert len(ident.library) == (2 if created else 1)


def test_refine_pools_a_close_run_into_its_situation_exactly():
    """_close 9, 10, 11, 12."""
    run1, run2 = _correlated(10, seed=7), _correlated(7, seed=8) + 0.2
    a, mv = 0.3, 1e-3
    for refine in (True, False):
        ident = SituationIdentifier(
            D, prior=_prior(), min_support=5, tau=1e6, refine=refine, shrinkage=a,
            min_variance=mv, **QUIET,
        )  # fmt: skip
        for x in run1:
            ident.step(x)
        assert ident.end_run() == 0
        for x in run2:
            ident.step(x)
        assert ident.end_run() is None and len(ident.library) == 1
        sit = ident.library[0]
        if not refine:
            assert sit.support == 10
            np.testing.assert_allclose(sit.covariance, _shrunk(run1, a, mv), rtol=1e-12)
            continue
        assert sit.support == 17
        np.testing.assert_allclose(sit.mean, np.vstack([run1, run2]).mean(axis=0), rtol=1e-12)
        # the pooled within-run scatter, shrunk the same way
        S = (_scatter(run1) + _scatter(run2)) / 17
        want = (1 - a) * S + a * np.diag(np.diag(S)) + mv * np.eye(D)
        np.testing.assert_allclose(sit.covariance, want, rtol=1e-10, atol=1e-14)


# ------------------------------------------------------------------ _step
def test_the_changepoint_step_reports_the_situation_its_closed_run_created():
    """_step 33, 36."""
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(size=(60, 2)), rng.normal(size=(40, 2)) + 6.0])
    ident = SituationIdentifier(2, prior=NormalWishart.from_data(X[:60]), min_support=20)
    outs = [ident.step(x) for x in X]
    fired = [t for t, o in enumerate(outs) if o.changepoint]
    assert fired == [64]
    o = outs[64]
    assert (o.changepoint_at, o.created, o.run_length, o.id) == (60, 0, 5, 0)
    assert all(p.created is None for t, p in enumerate(outs) if t != 64)
    assert ident.library[0].support == 60
    np.testing.assert_allclose(ident.library[0].mean, X[:60].mean(axis=0), rtol=1e-12)


# ------------------------------------------------------------------ _to_library
def test_the_residual_library_holds_the_residuals_of_the_pooled_dynamics():
    """_to_library 4-12."""
    X = _dynamics(60)
    prior = MatrixNormalInverseWishart.from_data(X, 2)
    assert np.all(np.abs(prior.M[-1]) > 1.0)  # a real intercept, distinct from the slopes
    ident = SituationIdentifier(
        4, prior=prior, detector="conditional", n_inputs=2, library_model="residual",
        min_support=5, symbol="mean", symbol_source="run", **QUIET,
    )  # fmt: skip
    run = X[:12]
    R = np.array([x[2:] - sum(x[i] * prior.M[i] for i in range(2)) - prior.M[2] for x in run])
    assert np.abs(R.mean(axis=0)).max() < 0.2  # small: the prior fits these dynamics
    for k, x in enumerate(run):
        out = ident.step(x)
        np.testing.assert_allclose(out.symbol, R[: k + 1].mean(axis=0), rtol=1e-9, atol=1e-12)
    assert ident.end_run() == 0
    sit = ident.library[0]
    assert ident.library_dim == 2 and sit.mean.shape == (2,)
    np.testing.assert_allclose(sit.mean, R.mean(axis=0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sit.covariance, _shrunk(R, 0.1, 1e-6), rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ check_compatible
def test_check_compatible_compares_the_identifiers_metadata():
    """check_compatible 1."""
    ident = SituationIdentifier(D, metadata={"platform": "ground"})
    ident.check_compatible(platform="ground")
    ident.check_compatible(platform=None, featurizer_dim=7)  # None / unknown keys are skipped
    with pytest.raises(ValueError, match=_exact(PLATFORM_MISMATCH)):
        ident.check_compatible(platform="quad")


# ------------------------------------------------------------------ save / load
def test_save_before_the_prior_exists_is_refused_with_the_exact_message(tmp_path):
    """save 3."""
    ident = SituationIdentifier(D, warmup=5)
    with pytest.raises(
        RuntimeError, match=_exact("nothing to save yet: the prior is still warming up")
    ):
        ident.save(tmp_path / "never.npz")
    assert not list(tmp_path.iterdir())


def _trained(kind: str) -> tuple[SituationIdentifier, np.ndarray]:
    """An identifier of every non-default setting with two entries, and vectors to step on."""
    dim = D if kind == "joint" else 4
    common = dict(
        tau=5.0, min_support=5, hazard_lambda=30.0, max_run_length=50, confirm=4,
        shrinkage=0.3, min_variance=1e-3, match="likelihood", match_window=6, refine=True,
        symbol="logmgf_multi", symbol_kwargs={"n_directions": 3, "t_scale": 0.2, "seed": 5},
        metadata={"platform": "ground", "featurizer_dim": dim, "state_layout": ["a", "b"]},
    )  # fmt: skip
    if kind == "joint":
        X = np.vstack([_correlated(40, seed=9), _correlated(40, seed=10) + 8.0])
        ident = SituationIdentifier(D, prior=_prior(), library_floor=0.5, **common)
    else:
        X = _dynamics(80, seed=11)
        X[40:, 2:] += 3.0  # a second situation: the dynamics' offset moves
        prior = MatrixNormalInverseWishart.from_data(X[:40], 2)
        extra = {"library_floor": 0.5} if kind == "residual" else {}
        ident = SituationIdentifier(
            4, prior=prior, detector="conditional", n_inputs=2, library_model=kind,
            **extra, **common,
        )  # fmt: skip
    for part in (X[:12], X[40:52]):
        for x in part:
            ident.step(x)
        ident.end_run()
    assert len(ident.library) == 2
    return ident, X


def _same_library(a, b) -> None:
    A, B = a.to_arrays(), b.to_arrays()
    assert sorted(A) == sorted(B)
    for key in A:
        np.testing.assert_array_equal(A[key], B[key])
        assert A[key].dtype == B[key].dtype
    assert (a.shrinkage, a.min_variance, a.match, a.conditional) == (
        b.shrinkage,
        b.min_variance,
        b.match,
        b.conditional,
    )


@pytest.mark.parametrize("kind", ["joint", "conditional", "residual"])
def test_save_load_round_trip_is_exact(tmp_path, kind):
    """load 22, 26, 27, 52, 56, 57, 58, 66, 70-73, 82-85, 91, 92; save 16, 17."""
    ident, X = _trained(kind)
    path = ident.save(tmp_path / "ident.npz")
    frozen = SituationIdentifier.load(path)
    assert not frozen.training and frozen.library.frozen
    loaded = SituationIdentifier.load(path, training=True)
    assert loaded.training is True and not loaded.library.frozen
    assert loaded.dim == ident.dim and loaded.config == ident.config
    assert loaded.metadata == ident.metadata
    assert loaded.encoder.config() == ident.encoder.config() and loaded.symbol_dim == 3
    assert type(loaded.prior) is type(ident.prior)
    meta_a, arr_a = ident.prior.state()
    meta_b, arr_b = loaded.prior.state()
    assert meta_a == meta_b and sorted(arr_a) == sorted(arr_b)
    for key in arr_a:
        np.testing.assert_array_equal(arr_a[key], arr_b[key])
    det = loaded.detector
    assert type(det) is (MultivariateBOCD if kind == "joint" else RegressionBOCD)
    assert (det.hazard_lambda, det.max_run_length, det.confirm) == (30.0, 50, 4)
    _same_library(ident.library, loaded.library)
    if kind == "conditional":
        assert loaded.library.regression_prior is not None
    for i in range(len(ident.library)):
        np.testing.assert_array_equal(ident.symbol_of(i), loaded.symbol_of(i))
    # the same new run on both: same answers, and the same library once it closes
    for n, x in enumerate(X[20:32]):
        a, b = ident.step(x), loaded.step(x)
        assert b.run_length == n + 1
        assert (a.id, a.distance, a.changepoint, a.run_length) == (
            b.id,
            b.distance,
            b.changepoint,
            b.run_length,
        )
        np.testing.assert_array_equal(a.symbol, b.symbol)
    assert ident.end_run() == loaded.end_run()
    _same_library(ident.library, loaded.library)
    assert len(ident.library) == 2  # refined: the run was merged into an entry
    assert sorted(s.support for s in loaded.library) == [12, 24]


def _rewrite(src: Path, dst: Path, header_fn=None, arrays_fn=None) -> str:
    """A copy of a saved identifier file with its header and arrays changed."""
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(arrays.pop("__header__").tobytes().decode())
    if header_fn is not None:
        header_fn(header)
    if arrays_fn is not None:
        arrays_fn(arrays)
    return str(save_npz_atomic(dst, header, arrays))


@pytest.fixture
def saved(tmp_path) -> Path:
    """A small joint identifier with one entry, saved (metadata without featurizer_dim)."""
    ident = SituationIdentifier(
        D, prior=_prior(), min_support=5, metadata={"platform": "ground"}, **QUIET
    )
    for x in _correlated(10):
        ident.step(x)
    ident.end_run()
    return ident.save(tmp_path / "good.npz")


def test_a_file_whose_config_names_no_detector_loads_the_joint_one(tmp_path, saved):
    """load 23, 25, 28, 29."""
    path = _rewrite(saved, tmp_path / "old.npz", lambda h: h["config"].pop("detector"))
    ident = SituationIdentifier.load(path)
    assert ident.config.detector == "joint"
    assert type(ident.detector) is MultivariateBOCD and type(ident.prior) is NormalWishart
    assert len(ident.library) == 1


def test_load_checks_the_featurizer_dim_against_the_vector_length(saved):
    """load 93, 94, 95, 97, 98, 99."""
    path = str(saved)
    assert SituationIdentifier.load(path, featurizer_dim=D).dim == D
    assert SituationIdentifier.load(path, featurizer_dim=None).dim == D
    want = f"{path} holds an identifier for 3-D vectors, this env builds 4-D ones"
    with pytest.raises(ValueError, match=_exact(want)):
        SituationIdentifier.load(path, featurizer_dim=4)
    with pytest.raises(ValueError, match=_exact(PLATFORM_MISMATCH)):
        SituationIdentifier.load(path, platform="quad")
    assert SituationIdentifier.load(path, platform="ground").metadata == {"platform": "ground"}


def _set(key, value):
    return lambda d: d.update({key: value})


def _pop(key):
    return lambda d: d.pop(key)


def _in_config(fn):
    return lambda h: fn(h["config"])


def _negate_covariances(a):
    a["covariances"] = -a["covariances"]


def _nan_mean(a):
    a["means"][0, 0] = np.nan


INVALID = "{path} is not a valid situation identifier file: "
INVALID_CASES = [
    ("no dim", _pop("dim"), None, "'dim'"),
    ("no config", _pop("config"), None, "'config'"),
    ("no symbol", _pop("symbol"), None, "'symbol'"),
    ("no encoding", lambda h: h["symbol"].pop("encoding"), None, "'encoding'"),
    ("no prior", _pop("prior"), None, "'prior'"),
    ("no prior mean", None, _pop("prior_mu"), "'mu'"),
    ("no means", None, _pop("means"), "'means'"),
    ("unknown detector", _in_config(_set("detector", "bogus")), None, "'bogus'"),
    (
        "unknown setting",
        _in_config(_set("bogus", 1)),
        None,
        # the config names the unknown key and every one it has
        "unknown 'paper' identifier settings ['bogus']; it has "
        f"{sorted(PaperConfig.field_names())}",
    ),
    ("bad tau", _in_config(_set("tau", "x")), None, "tau must be a number, got 'x'"),
    (
        "config not a mapping",
        _set("config", [1]),
        None,
        "cannot convert dictionary update sequence element #0 to a sequence",
    ),
    ("wrong dim", _set("dim", 4), None, "prior has dimension 3, identifier expects 4"),
    (
        "wrong shapes",
        None,
        _set("means", np.zeros((2, D))),
        "situation arrays have inconsistent shapes",
    ),
    (
        "covariance not positive definite",
        None,
        _negate_covariances,
        "situation covariance must be positive definite",
    ),
    ("non-finite mean", None, _nan_mean, "situation parameters must be finite"),
    # corrupt files that loaded before (defects the identifier's mutation run found)
    ("fractional dim", _set("dim", 3.7), None, "dim must be an integer, got 3.7"),
    (
        "negative support",
        None,
        _set("supports", np.array([-10])),
        "situation support must be an integer >= 1, got -10",
    ),
    (
        "fractional support",
        None,
        _set("supports", np.array([2.7])),
        "situation support must be an integer >= 1, got 2.7",
    ),
    (
        "a floor its settings do not make",
        None,
        _set("floor", np.eye(D)),
        "the library's floor does not match library_floor and the prior",
    ),
    (
        "prior of another kind",
        lambda h: h["prior"].update(kind="matrix_normal_inverse_wishart"),
        None,
        "the saved prior is a 'matrix_normal_inverse_wishart', not a 'normal_wishart'",
    ),
    ("metadata a number", _set("metadata", 5), None, "metadata must be a mapping, got 5"),
    ("metadata a list", _set("metadata", ["ab"]), None, "metadata must be a mapping, got ['ab']"),
]


@pytest.mark.parametrize(
    "header_fn, arrays_fn, reason",
    [c[1:] for c in INVALID_CASES],
    ids=[c[0] for c in INVALID_CASES],
)
def test_an_invalid_identifier_file_is_rejected_naming_the_file_and_the_reason(
    tmp_path, saved, header_fn, arrays_fn, reason
):
    """load 78."""
    path = _rewrite(saved, tmp_path / "bad.npz", header_fn, arrays_fn)
    head = INVALID.format(path=path)
    if isinstance(reason, re.Pattern):
        pattern = f"^{re.escape(head)}{reason.pattern}$"
    else:
        pattern = _exact(head + reason)
    with pytest.raises(ValueError, match=pattern):
        SituationIdentifier.load(path)


def test_a_corrupt_or_foreign_file_is_rejected_with_the_exact_message(tmp_path, saved):
    """The messages of the format check every load makes first."""
    raw = saved.read_bytes()
    not_it = "{} is not a sa_agents.situation_identifier file (corrupt or wrong type): "
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    (tmp_path / "junk.npz").write_bytes(b"not a zip at all")
    np.savez(tmp_path / "plain.npz", means=np.zeros(3))
    save_npz_atomic(tmp_path / "other.npz", {"format": "something.else", "version": 1}, {})
    save_npz_atomic(
        tmp_path / "future.npz", {"format": "sa_agents.situation_identifier", "version": 2}, {}
    )
    cases = {
        "trunc.npz": not_it + "a damaged .npz archive (File is not a zip file)",
        "junk.npz": not_it + "not an .npz archive (no zip signature; 16 bytes, starting "
        "b'not a zi')",
        "plain.npz": not_it + "an .npz archive without the header this project writes",
        "other.npz": "{} holds 'something.else', expected 'sa_agents.situation_identifier'",
        "future.npz": "{} has sa_agents.situation_identifier version 2; this code reads <= 1",
    }
    for name, message in cases.items():
        path = tmp_path / name
        with pytest.raises(ValueError, match=_exact(message.format(path))):
            SituationIdentifier.load(path)
    with pytest.raises(FileNotFoundError):
        SituationIdentifier.load(tmp_path / "missing.npz")


@pytest.mark.parametrize("factor, loads", [(1 + 1e-13, True), (1 + 1e-10, False)])
def test_the_saved_floor_must_be_the_derived_one_to_rtol_1e_12(tmp_path, factor, loads):
    """_check_floor 14-17 of the final run (since _check_saved_floor): rtol and atol; a floor
    off by 1e-10 relative is a corrupt file."""
    ident, _ = _trained("joint")
    saved = ident.save(tmp_path / "floor.npz")
    path = _rewrite(
        saved, tmp_path / "scaled.npz", None, lambda a: a.update(floor=a["floor"] * factor)
    )
    if loads:
        assert SituationIdentifier.load(path).library.floor is not None
    else:
        msg = (
            INVALID.format(path=path)
            + "the library's floor does not match library_floor and the prior"
        )
        with pytest.raises(ValueError, match=_exact(msg)):
            SituationIdentifier.load(path)
