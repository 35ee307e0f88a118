"""Exact behaviour of the dynamics identifier outside its filter and EM: the offline MAP
labels and segmentation, closing runs into entries, the refit schedule at episode ends, the
buffer, forks, the symbols, the answer before an episode's first step, the detector path's
outliers, warm-up, merging close regimes, and the on-disk format (issue 14: the survivors
of the mutation run of ``situation:dynamics_identifier`` at 251644e, all but the
filter/EM functions)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from sa_agents.situation.dynamics_identifier import (
    FORMAT,
    VERSION,
    DynamicsIdentifier,
    regime_separation,
)
from sa_agents.situation.dynamics_library import DynamicsLibrary
from sa_agents.situation.hmm import sticky_transition, viterbi
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW
from sa_agents.situation.switching_em import SwitchingFit
from sa_agents.util import load_npz_checked, save_npz_atomic

#: shared slopes of the three regimes (2 regressors, 2 targets) and their offsets
B = np.array([[0.5, -0.3], [0.2, 0.4]])
OFF = np.array([[0.0, 0.0], [3.0, -2.0], [-3.0, 2.5]])


def _rows(rng, n: int, k: int, noise: float = 0.1) -> np.ndarray:
    Z = rng.normal(size=(n, 2))
    return np.hstack([Z, Z @ B + OFF[k] + noise * rng.normal(size=(n, 2))])


def _ready(**kw) -> DynamicsIdentifier:
    """An identifier whose prior is built (40 warm-up vectors of all three regimes) and
    whose library is empty, training, with nothing buffered (the warm-up ran frozen)."""
    cfg = {"warmup": 40, "refit_every": 0, "min_support": 5, "hazard_lambda": 20.0, **kw}
    ident = DynamicsIdentifier(4, 2, training=False, **cfg)
    rng = np.random.default_rng(0)
    for x in np.vstack([_rows(rng, 20, 0), _rows(rng, 10, 1), _rows(rng, 10, 2)]):
        ident.step(x)
    ident.end_run()
    ident.set_training(True)
    assert len(ident.library) == 0 and ident._buffer == []
    return ident


def _with_entries(n_entries: int = 3, **kw) -> DynamicsIdentifier:
    """``_ready`` plus one entry of 200 rows per regime (ids = regimes)."""
    ident = _ready(**kw)
    rng = np.random.default_rng(1)
    for k in range(n_entries):
        ident.library.add_run(_rows(rng, 200, k))
    return ident


def _feed(ident: DynamicsIdentifier, X: np.ndarray) -> list:
    return [ident.step(x) for x in X]


# ------------------------------------------------------------------ map_labels / segment
def _reference_labels(ident, X, episodes=None, switch=None):
    """Viterbi of the penalised table, gross rows zeroed, each episode a chain of its own."""
    lib = ident.library
    L = np.column_stack([lib.loglik(X), lib.prior_loglik(X)])
    L[:, -1] -= ident.config.unknown_penalty
    gross = np.array([ident.detector._prior_distance(x) for x in X])
    L[gross > ident.detector.gross_sigmas**2] = 0.0
    n = L.shape[1]
    A = sticky_transition(n, switch or 1.0 / ident.config.hazard_lambda)
    ep = np.zeros(len(X), int) if episodes is None else np.asarray(episodes)
    path = np.concatenate([viterbi(L[ep == e], A) for e in np.unique(ep)])
    return np.where(path == n - 1, -1, path)


def test_map_labels_is_the_viterbi_path_of_the_penalised_table_per_episode():
    """map_labels 45, 46, 47, 72, 75, 76, 82, 84, 85."""
    ident = _with_entries(unknown_penalty=1.5, hazard_lambda=5.0)
    rng = np.random.default_rng(5)
    # noisy rows: the evidence per row is weak, so the path depends on the switch
    # probability, the penalty and the episode starts
    X = np.vstack([_rows(rng, 30, k, noise=1.0) for k in (0, 1, 2, 1)])
    ep = np.repeat([0, 1, 2], [35, 45, 40])
    got = ident.map_labels(X, ep)
    assert got.dtype == np.int64
    np.testing.assert_array_equal(got, _reference_labels(ident, X, ep))
    assert (got == -1).any() and {0, 1, 2} <= set(got.tolist())
    # the data discriminate: another switch probability or penalty gives another path
    assert not np.array_equal(got, _reference_labels(ident, X, ep, switch=2.0 / 5.0))
    ident.config = ident.config.replace(unknown_penalty=0.0)
    assert not np.array_equal(got, ident.map_labels(X, ep))


def _reset_matters_series(ident):
    """Episode 0: 20 rows of regime 0; episode 1: two rows that mildly favour entry 0
    (by 1.55 nats each, less than one switch, log(57) = 4.04), then 20 rows of regime 1."""
    rng = np.random.default_rng(7)
    z = np.array([0.3, -0.2])
    mild = np.tile(np.r_[z, z @ B + 0.18 * OFF[1]], (2, 1))
    L = ident.library.loglik(mild)
    assert 1.0 < L[0, 0] - L[0, 1] < 2.0 and 2 * (L[0, 0] - L[0, 1]) < math.log(57.0)
    X = np.vstack([_rows(rng, 20, 0), mild, _rows(rng, 20, 1)])
    return X, np.repeat([0, 1], [20, 22])


def test_a_fresh_chain_at_an_episode_start_takes_the_new_regime_at_once():
    """map_labels 18, 19, 63, 66; segment 3, 5: without the episode start the chain would
    stay in entry 0 over the two mild rows and change within episode 1."""
    ident = _with_entries(unknown_penalty=10.0)
    X, ep = _reset_matters_series(ident)
    np.testing.assert_array_equal(ident.map_labels(X, ep), np.repeat([0, 1], [20, 22]))
    assert ident.segment(X, ep) == []
    np.testing.assert_array_equal(ident.map_labels(X), np.repeat([0, 1], [22, 20]))
    assert ident.segment(X) == [22]


def test_segment_without_episodes_is_every_change_of_the_map_labels():
    """segment 6, 8, 10, 15, 16, 18 (7 is equivalent: np.ones(None) is a 0-d True)."""
    ident = _with_entries()
    rng = np.random.default_rng(2)
    X = np.vstack([_rows(rng, 15, 0), _rows(rng, 15, 1), _rows(rng, 15, 2), _rows(rng, 15, 0)])
    np.testing.assert_array_equal(ident.map_labels(X), np.repeat([0, 1, 2, 0], 15))
    assert ident.segment(X) == [15, 30, 45]
    # a change at an episode start is not a changepoint
    assert ident.segment(X, np.repeat([0, 1], [30, 30])) == [15, 45]
    assert ident.segment(X[:1]) == [] and ident.segment(X[:0]) == []


def test_map_labels_scores_gross_outliers_as_uninformative_rows():
    """map_labels 53, 54, 55, 56: a row beyond gross_sigmas**2 (1e6) of the prior takes its
    neighbours' label; one at 2.5e4 (beyond 2 gross_sigmas, within gross_sigmas**3 of
    the 2.5e6 one) is scored, and the unknown explains it best; the bound is strict."""
    ident = _with_entries()
    X = _rows(np.random.default_rng(3), 9, 0)
    near, far = X.copy(), X.copy()
    near[4, 2:] += 300.0
    far[4, 2:] += 3000.0
    d_near = ident.detector._prior_distance(near[4])
    d_far = ident.detector._prior_distance(far[4])
    assert 2e3 < d_near < 1e6 < d_far < 1e9
    assert ident.detector.gross_sigmas == 1e3
    np.testing.assert_array_equal(ident.map_labels(near), [0, 0, 0, 0, -1, 0, 0, 0, 0])
    np.testing.assert_array_equal(ident.map_labels(far), np.zeros(9))
    # exactly at the bound: still scored
    g = math.sqrt(d_near)
    while g * g != d_near:
        g = np.nextafter(g, np.inf if g * g < d_near else 0.0)
    ident.detector.gross_sigmas = float(g)
    np.testing.assert_array_equal(ident.map_labels(near), [0, 0, 0, 0, -1, 0, 0, 0, 0])
    ident.detector.gross_sigmas = float(np.nextafter(g, 0.0))
    np.testing.assert_array_equal(ident.map_labels(near), np.zeros(9))


def test_map_labels_edge_cases_and_errors():
    """map_labels 3, 5, 15, 27, 29 (32, 35 are equivalent: np.full of -1 is int64)."""
    ident = _ready()
    X = _rows(np.random.default_rng(4), 6, 1)
    for out in (ident.map_labels(X), ident.map_labels(X[:0])):
        assert out.dtype == np.int64
    np.testing.assert_array_equal(ident.map_labels(X), np.full(6, -1))
    assert DynamicsIdentifier(4, 2, warmup=40).map_labels(X).tolist() == [-1] * 6
    ident.library.add_run(_rows(np.random.default_rng(1), 200, 1))
    np.testing.assert_array_equal(ident.map_labels(X), np.zeros(6))  # one entry
    np.testing.assert_array_equal(ident.map_labels(X[:1]), [0])  # one row
    no_rows = ident.map_labels(X[:0])
    assert no_rows.shape == (0,) and no_rows.dtype == np.int64
    np.testing.assert_array_equal(ident.map_labels(X.astype(object)), np.zeros(6))
    with pytest.raises(ValueError, match=re.escape("X must have shape (n, 4), got (6, 3)")):
        ident.map_labels(X[:, :3])
    bad = X.copy()
    bad[2, 1] = np.inf
    with pytest.raises(ValueError, match=r"^X has NaN or infinite entries$"):
        ident.map_labels(bad)


# ------------------------------------------------------------------ closing runs
def test_a_closed_run_needs_exactly_min_support_vectors():
    """_close 2, 3; end_run 6, 7, 14: 7 vectors are dropped, 8 make entry 0 (returned)."""
    ident = _ready(min_support=8)
    rng = np.random.default_rng(6)
    _feed(ident, _rows(rng, 7, 1))
    assert ident.end_run() is None and len(ident.library) == 0
    run = _rows(rng, 8, 1)
    _feed(ident, run)
    assert ident.end_run() == 0
    assert ident.library.supports == [8.0]
    np.testing.assert_allclose(ident.library[0].M, ident.prior.update_batch(run).M)


def _one_entry_and_a_run(**kw):
    ident = _ready(**kw)
    ident.library.add_run(_rows(np.random.default_rng(1), 100, 1))
    return ident, _rows(np.random.default_rng(8), 20, 1)


def test_a_run_of_a_known_situation_refines_its_entry_unless_novelty_says_new():
    """_close 9, 15: novelty is added to the fresh model's evidence."""
    ident, run = _one_entry_and_a_run()
    _feed(ident, run)
    assert ident.end_run() is None
    assert ident.library.supports == [120.0]
    ident, run = _one_entry_and_a_run(novelty=1e3)
    _feed(ident, run)
    assert ident.end_run() == 1
    assert ident.library.supports == [100.0, 20.0]


def test_a_fresh_model_must_explain_the_run_strictly_better():
    """_close 18: with novelty making the fresh evidence equal the entry's, it merges."""
    ident, run = _one_entry_and_a_run()
    fresh = ident.prior.log_marginal_likelihood(run)
    score = ident.library[0].log_marginal_likelihood(run)
    nov = score - fresh
    while fresh + nov != score:
        nov = np.nextafter(nov, np.inf if fresh + nov < score else -np.inf)
    ident.config = ident.config.replace(novelty=float(nov))
    _feed(ident, run)
    assert ident.end_run() is None
    assert ident.library.supports == [120.0]


def test_a_full_library_merges_even_a_new_situation_into_its_best_entry():
    """_close 20, 27: max_situations=2 and two entries; a run of regime 2 (better
    explained by a fresh model) goes to the better of the two, entry 1."""
    ident = _with_entries(n_entries=2, max_situations=2)
    run = _rows(np.random.default_rng(9), 20, 2)
    scores = [e.log_marginal_likelihood(run) for e in ident.library.entries]
    assert ident.prior.log_marginal_likelihood(run) > max(scores) and scores[1] > scores[0]
    _feed(ident, run)
    assert ident.end_run() is None
    assert ident.library.supports == [200.0, 220.0]


def test_a_frozen_identifier_with_bocd_changes_keeps_its_run_out_of_the_library():
    """end_run 5: frozen, the run it collects (bocd path) is never closed."""
    ident = _with_entries(changepoint_source="bocd")
    ident.set_training(False)
    _feed(ident, _rows(np.random.default_rng(10), 20, 1))
    assert len(ident._run) > 0
    assert ident.end_run() is None
    assert ident.library.supports == [200.0, 200.0, 200.0] and ident.library.generation == 0


# ------------------------------------------------------------------ refit schedule, buffer
def _refit_after(n_rows: int, **kw) -> bool:
    """Whether end_run refits after ``n_rows`` training vectors (two regimes, one episode)."""
    ident = _ready(em_restarts=1, **kw)
    rng = np.random.default_rng(11)
    _feed(ident, np.vstack([_rows(rng, n_rows // 2, 0), _rows(rng, n_rows - n_rows // 2, 1)]))
    assert len(ident._buffer) == ident._since_refit == n_rows
    ident.end_run()
    return ident.library.generation == 1


def test_end_run_refits_exactly_when_due():
    """end_run 12, 13, 14, 18, 19, 20, 23; _remember 7."""
    assert _refit_after(30, refit_every=30, refit_min=30)  # both bounds met exactly
    assert _refit_after(30, refit_every=1, refit_min=2)
    assert not _refit_after(30, refit_every=31, refit_min=2)  # one vector short
    assert not _refit_after(30, refit_every=2, refit_min=31)  # buffer one short
    assert not _refit_after(30, refit_every=0, refit_min=2)  # never


def test_every_episode_has_its_own_index_in_the_buffer():
    """end_run 26 (28 is equivalent: only changes of the index are read)."""
    ident = _ready()
    rng = np.random.default_rng(12)
    for _ in range(3):
        _feed(ident, _rows(rng, 2, 0))
        ident.end_run()
    eps = ident._buffer_episodes
    assert len(eps) == 6 and eps[0::2] == eps[1::2] and len(set(eps)) == 3


def test_a_full_buffer_drops_the_oldest_vector_with_its_episode():
    """_remember 12: buffer_size=3, one vector of one episode then three of the next."""
    ident = _ready(buffer_size=3)
    rng = np.random.default_rng(13)
    _feed(ident, _rows(rng, 1, 0))
    ident.end_run()
    newer = _rows(rng, 3, 0)
    _feed(ident, newer)
    np.testing.assert_array_equal(np.array(ident._buffer), newer)
    assert ident._buffer_episodes == [ident._episode] * 3


# ------------------------------------------------------------------ forks
def test_a_fork_needs_the_prior_and_shares_the_metadata():
    """fork 3, 12, 15 (20 is equivalent: the fork's belief is still empty on its first
    filter step, so resetting it there changes nothing)."""
    meta = {"platform": "synthetic", "featurizer_dim": 4}
    early = DynamicsIdentifier(4, 2, warmup=40, metadata=meta)
    msg = "the identifier has no prior yet (still warming up): nothing to share"
    with pytest.raises(RuntimeError, match=f"^{re.escape(msg)}$"):
        early.fork()
    ident = _ready(metadata=meta)
    fork = ident.fork()
    assert fork.metadata == meta
    with pytest.raises(ValueError, match="platform"):
        fork.check_compatible(platform="quadx")


# ------------------------------------------------------------------ answers and symbols
def test_the_answer_before_an_episode_starts():
    """reset_step 6, 8, 27 (17: the field's default is 0.0; 23: float() reads "INF")."""
    ident = _with_entries(symbol="bias")
    out = ident.reset_step(created=2)
    assert (out.id, out.changepoint, out.changepoint_at, out.run_length, out.created) == (
        -1, False, None, 0, 2,
    )  # fmt: skip
    assert type(out.probability) is float and out.probability == 0.0
    assert out.distance == math.inf
    np.testing.assert_array_equal(out.symbol, np.zeros(2))
    np.testing.assert_array_equal(out.posterior, np.zeros(9))
    assert ident.reset_step().created is None


def test_bias_and_logmgf_symbols_of_a_single_entry():
    """_symbol 27; _entry_summaries 3, 26: the offset ``b`` and ``t^T b + t^T E[Sigma] t / 2``
    with ``t = 0.1`` and ``E[Sigma] = Psi / max(nu - q - 1, 1)``."""
    ident = _with_entries(n_entries=1)
    e = ident.library[0]
    b = e.M[-1] - ident.prior.M[-1]
    t = np.full(2, 0.1)
    ident.config = ident.config.replace(symbol="bias")
    np.testing.assert_allclose(ident.symbol_of(0), b, rtol=1e-12)
    assert np.abs(b).max() > 0.1
    ident.config = ident.config.replace(symbol="logmgf")
    want = b @ t + 0.5 * t @ (e.Psi / (e.nu - 3.0)) @ t
    np.testing.assert_allclose(ident.symbol_of(0), [want], rtol=1e-12)
    # nu - q - 1 below 1 (a valid model): the noise is Psi itself
    ident.library.set_entries([MNIW(e.M, e.V, 2.5, e.Psi, 2)], [1.0])
    want = b @ t + 0.5 * t @ e.Psi @ t
    np.testing.assert_allclose(ident.symbol_of(0), [want], rtol=1e-12)


def test_the_onehot_symbol_is_zero_when_no_entry_has_mass():
    """_symbol 16, 17: a vector ~800 nats likelier under the prior than under every entry
    (but no gross outlier) leaves the entries exactly zero posterior."""
    ident = _with_entries(symbol="onehot")
    ident.set_training(False)
    x = _rows(np.random.default_rng(3), 5, 0)[4]
    x[2:] += 150.0
    assert ident.detector._prior_distance(x) < ident.detector.gross_sigmas**2
    out = ident.step(x)
    np.testing.assert_array_equal(out.posterior, [0.0] * 8 + [1.0])
    np.testing.assert_array_equal(out.symbol, np.zeros(8))
    np.testing.assert_array_equal(ident.symbol_of(1), np.eye(8)[1])


def test_symbol_of_an_unknown_id_names_it():
    """symbol_of 5, 6."""
    ident = _with_entries(n_entries=2)
    with pytest.raises(IndexError, match=r"^no situation 2; the library has 2$"):
        ident.symbol_of(2)
    np.testing.assert_array_equal(ident.symbol_of(1), np.eye(8)[1])


# ------------------------------------------------------------------ stepping
def test_only_the_frozen_filter_path_skips_the_detector():
    """_step 5, 6, 7: frozen with filter changes the detector sees nothing (the fast
    path); frozen with bocd changes it sees every vector."""
    X = _rows(np.random.default_rng(14), 5, 0)
    for source, seen in (("filter", 0), ("bocd", 5)):
        ident = _with_entries(changepoint_source=source)
        ident.set_training(False)
        _feed(ident, X)
        assert ident.detector.t == seen


def test_a_gross_outlier_on_the_detector_path_keeps_the_belief():
    """_step 11, 13, 14, 15, 16 (12 is equivalent: the flag goes through bool())."""
    ident = _with_entries()
    X = _rows(np.random.default_rng(15), 6, 1)
    before = _feed(ident, X)[-1]
    assert before.id == 1
    huge = X[0].copy()
    huge[2:] = 1e10
    out = ident.step(huge)
    assert (out.id, out.changepoint, out.changepoint_at, out.created) == (1, False, None, None)
    np.testing.assert_allclose(out.posterior, before.posterior, rtol=1e-12, atol=0)
    assert out.probability == pytest.approx(before.probability, rel=1e-12)
    assert out.distance == math.inf
    assert out.run_length == before.run_length == 6


def test_warm_up_builds_the_prior_with_its_strength_and_counts_the_run():
    """_start 8, 18 (19 is equivalent: the warm-up list is never read once the prior
    exists)."""
    ident = DynamicsIdentifier(4, 2, warmup=20, prior_strength=5.0, refit_every=0)
    X = _rows(np.random.default_rng(16), 20, 0)
    outs = _feed(ident, X)
    assert [o.run_length for o in outs] == list(range(1, 21))
    want = MNIW.from_data(X, 2, strength=5.0)
    np.testing.assert_array_equal(ident.prior.V, want.V)
    np.testing.assert_array_equal(ident.prior.M, want.M)


# ------------------------------------------------------------------ merging close regimes
def _fit_of(lib: DynamicsLibrary, labels: np.ndarray) -> SwitchingFit:
    g = np.eye(len(lib))[labels]
    return SwitchingFit(lib, np.eye(len(lib)), g, 0.0, 0.0, 1)


def _merge_setup(close: bool):
    """Entries 0 and 1 (regime 0 and a copy shifted by 0.05 if ``close``, regime 1
    otherwise) and 2 (regime 2); 60 labelled rows, 20 of each."""
    ident = _ready()
    rng = np.random.default_rng(17)
    lib = DynamicsLibrary(ident.prior)
    data = [_rows(rng, 200, 0), _rows(rng, 200, 0 if close else 1), _rows(rng, 200, 2)]
    if close:
        data[1][:, 2:] += 0.05
    for D in data:
        lib.add_run(D)
    X = np.vstack([D[:20] for D in data])
    labels = np.repeat([0, 1, 2], 20)
    return ident, lib, X, np.repeat([5, 6], 30), labels


class _EMRecorder:
    """Stands in for ``_em``: records its arguments, returns a one-regime fit."""

    def __init__(self, prior, n):
        lib = DynamicsLibrary(prior)
        lib.add_run(np.zeros((0, 4)))
        self.out = SwitchingFit(lib, np.ones((1, 1)), np.ones((n, 1)), 0.0, 0.0, 1)
        self.calls = []

    def __call__(self, X, ep, K, init):
        self.calls.append((X, ep, K, None if init is None else np.array(init)))
        return self.out


def test_merge_close_merges_the_closest_pair_and_refits_one_fewer():
    """_merge_close 27, 36, 37, 38, 40, 41, 45, 47, 52 (the timeout): entries 0 and 1 merge
    into 0, entry 2 becomes 1, EM restarts from those labels with K = 2."""
    ident, lib, X, ep, labels = _merge_setup(close=True)
    ident.config = ident.config.replace(merge_below=1.0)
    em = ident._em = _EMRecorder(ident.prior, len(X))
    assert ident._merge_close(X, ep, _fit_of(lib, labels)) is em.out
    [(x, e, K, init)] = em.calls
    assert x is X and e is ep and K == 2
    np.testing.assert_array_equal(init, np.repeat([0, 0, 1], 20))


def test_merge_close_of_two_regimes_refits_one():
    """_merge_close 8."""
    ident, lib, X, ep, labels = _merge_setup(close=True)
    lib.set_entries(lib.entries[:2], lib.supports[:2])
    ident.config = ident.config.replace(merge_below=1e6)
    em = ident._em = _EMRecorder(ident.prior, 40)
    assert ident._merge_close(X[:40], ep[:40], _fit_of(lib, labels[:40])) is em.out
    assert [(c[2], c[3].tolist()) for c in em.calls] == [(1, [0] * 40)]


def test_merge_close_keeps_a_pair_separated_by_exactly_merge_below():
    """_merge_close 21."""
    ident, lib, X, ep, labels = _merge_setup(close=False)
    fit = _fit_of(lib, labels)
    S = regime_separation(lib.loglik(X), fit.responsibilities)
    ident.config = ident.config.replace(merge_below=float(S.min()))
    em = ident._em = _EMRecorder(ident.prior, len(X))
    assert ident._merge_close(X, ep, fit) is fit and em.calls == []
    ident.config = ident.config.replace(merge_below=float(np.nextafter(S.min(), np.inf)))
    assert ident._merge_close(X, ep, fit) is em.out


def test_merge_below_zero_never_merges_even_a_negative_separation():
    """_merge_close 2, 5 (7 is equivalent: one regime's separation is +inf, never below a
    finite merge_below): rows labelled with the wrong entries separate them by < 0 nats."""
    ident, lib, X, ep, labels = _merge_setup(close=False)
    fit = _fit_of(lib, (labels + 1) % 3)
    assert regime_separation(lib.loglik(X), fit.responsibilities).min() < 0
    em = ident._em = _EMRecorder(ident.prior, len(X))
    assert ident.config.merge_below == 0.0
    assert ident._merge_close(X, ep, fit) is fit and em.calls == []


# ------------------------------------------------------------------ persistence
def test_save_refuses_before_the_prior_and_round_trips_exactly(tmp_path):
    """save 2, 3, 4, and the exact round trip of the format."""
    early = DynamicsIdentifier(4, 2, warmup=40)
    msg = "nothing to save yet: the prior is still warming up"
    with pytest.raises(RuntimeError, match=f"^{re.escape(msg)}$"):
        early.save(tmp_path / "early.npz")
    meta = {"platform": "synthetic", "featurizer_dim": 4}
    ident = _with_entries(metadata=meta, unknown_penalty=0.5, symbol="bias")
    path = ident.save(tmp_path / "ident.npz")
    header, arrays = load_npz_checked(path, FORMAT, VERSION)
    assert (header["format"], header["version"], header["dim"]) == (FORMAT, VERSION, 4)
    assert header["config"] == ident.config.own_settings() and header["metadata"] == meta
    assert header["config"]["select"] == [0, 1, 2, 3] and "kind" not in header["config"]
    back = DynamicsIdentifier.load(path)
    assert not back.training and back.library.frozen and back.config == ident.config
    assert back.metadata == meta and back.dim == 4
    pairs = zip(back.library.entries, ident.library.entries, strict=True)
    for a, b in ((back.prior, ident.prior), *pairs):
        assert a.nu == b.nu and a.n_inputs == b.n_inputs
        for u, v in ((a.M, b.M), (a.V, b.V), (a.Psi, b.Psi)):
            np.testing.assert_array_equal(u, v)
    assert back.library.supports == ident.library.supports
    ident.set_training(False)
    for x in _rows(np.random.default_rng(18), 10, 2):
        r, s = back.step(x), ident.step(x)
        assert r.id == s.id == 2
        np.testing.assert_array_equal(r.posterior, s.posterior)
        np.testing.assert_array_equal(r.symbol, s.symbol)
    assert DynamicsIdentifier.load(path, training=True).training


@pytest.mark.parametrize("n_inputs", [1, 2])
def test_load_refuses_a_prior_that_does_not_match_the_configuration(tmp_path, n_inputs):
    """load 37, 40, 41, 42: a prior of another n_inputs (same length, 1 + 3) or of another
    length (2 + 1) than the configuration's 2 + 2."""
    ident = _with_entries()
    header, arrays = load_npz_checked(ident.save(tmp_path / "ok.npz"), FORMAT, VERSION)
    rng = np.random.default_rng(19)
    other = MNIW.from_data(rng.normal(size=(50, 4 if n_inputs == 1 else 3)), n_inputs)
    meta, prior_arrays = other.state()
    header["prior"] = meta
    arrays.update({f"prior_{k}": v for k, v in prior_arrays.items()})
    arrays.pop("__header__", None)
    path = save_npz_atomic(tmp_path / "bad.npz", header, arrays)
    msg = (
        f"{path} is not a valid dynamics identifier file: "
        "the prior does not match the configuration"
    )
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        DynamicsIdentifier.load(path)
