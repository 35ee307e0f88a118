"""Exact behaviour of the :class:`DynamicsIdentifier` forward filter, its frozen step, the EM
refit and :func:`regime_separation`: posteriors against a sticky-HMM forward recursion written
out here in numpy, refits against the documented algorithm assembled from its public parts
(forward-backward labels, k-means restarts, switching EM), the gross-outlier boundary, step
fields (distance, run length, changepoints) and the fork buffer's cap."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sa_agents.situation.dynamics_identifier import DynamicsIdentifier, regime_separation
from sa_agents.situation.hmm import forward_backward, sticky_transition
from sa_agents.situation.switching_em import fit_switching_regression, smoothed_residual_labels

SLOPE, NOISE = 0.5, 0.1


def _rows(rng: np.random.Generator, n: int, offset: float, noise: float = NOISE) -> np.ndarray:
    """Rows ``[z, y]`` of ``y = SLOPE z + offset + noise``: one input, one target."""
    z = rng.normal(size=n)
    return np.c_[z, SLOPE * z + offset + noise * rng.normal(size=n)]


def _frozen(n_entries: int, run: int = 30, **kw) -> tuple[DynamicsIdentifier, np.random.Generator]:
    """A frozen identifier whose prior comes from 40 mixed warm-up rows and whose library
    holds ``n_entries`` runs (``run`` rows each) of offsets 0, 1, ...; the belief is fresh
    (an episode start)."""
    rng = np.random.default_rng(0)
    warm = np.vstack([_rows(rng, 20, 0.0), _rows(rng, 20, 1.0)])
    ident = DynamicsIdentifier(2, 1, warmup=len(warm), refit_every=0, training=False, **kw)
    for x in warm:
        ident.step(x)
    _add_entries(ident, [_rows(rng, run, float(k)) for k in range(n_entries)])
    ident.end_run()
    return ident, rng


def _add_entries(ident: DynamicsIdentifier, runs: list[np.ndarray]) -> None:
    ident.library.unfreeze()
    for run in runs:
        ident.library.add_run(run)
    ident.library.freeze()


def _reference_filter(ident: DynamicsIdentifier, X: np.ndarray):
    """The sticky-HMM forward recursion over [entries..., unknown]: a uniform start, then
    ``p_t = b_{t-1} A`` with ``A = (1 - h) I + h / (n - 1) (1 - I)``, ``h = 1 / lambda``;
    the unknown's log-likelihood lowered by ``unknown_penalty``. Returns the posteriors and
    the log-likelihood rows."""
    h = 1.0 / ident.config.hazard_lambda
    posts, logliks, b = [], [], None
    for x in X:
        L = np.array(ident.library.loglik_row(x), dtype=np.float64)
        L[-1] = L[-1] - ident.config.unknown_penalty
        n = len(L)
        if b is None:
            p = np.full(n, 1.0 / n)
        else:
            A = np.full((n, n), h / max(n - 1, 1))
            np.fill_diagonal(A, 1.0 - h)
            p = b @ A
        w = p * np.exp(L - L.max())
        b = w / w.sum()
        posts.append(b)
        logliks.append(L)
    return np.array(posts), np.array(logliks)


def _check_posteriors(ident, steps, ref):
    K = len(ident)
    for s, r in zip(steps, ref, strict=True):
        np.testing.assert_allclose(s.posterior[:K], r[:K], rtol=1e-9, atol=0)
        assert s.posterior[-1] == pytest.approx(r[-1], rel=1e-9, abs=0)
        assert np.all(s.posterior[K:-1] == 0.0)


# ------------------------------------------------------------------ the forward filter
@pytest.mark.parametrize("n_entries", [1, 2])
def test_frozen_filter_is_the_sticky_forward_recursion(n_entries):
    """Posteriors over [entries..., unknown] of a mixed stream (ambiguous offsets, so no
    belief saturates) equal the recursion written out here, with one entry (n = 2) and with
    two (n = 3), a hazard of 1/4 and an unknown penalty.

    Kills ``_filter`` 10, 11 (penalty), 32, 33 (normalisation of the carried belief), 36 (h),
    42, 43, 44, 46, 47, 52, 53, 54 (the transition), 62 (log prior floor), 69, 75 (the
    belief kept)."""
    ident, rng = _frozen(n_entries, hazard_lambda=4.0, unknown_penalty=0.7, max_situations=3)
    X = np.vstack([_rows(rng, 3, o, noise=0.3) for o in (0.0, 0.5, 1.0, 0.3, 0.8)])
    steps = [ident.step(x) for x in X]
    ref, _ = _reference_filter(ident, X)
    # the premise: the belief is far from saturated, so the transition matters
    assert ref[:, :-1].max() < 0.999 and ref.min() > 1e-6
    _check_posteriors(ident, steps, ref)


def test_filter_without_penalty_matches_the_recursion_and_unknown_can_win():
    """No penalty (the default): the unknown's score is the prior's loglik unchanged; a row
    far from both entries but not a gross outlier puts the belief on "unknown" (id stays the
    best entry, its probability small). Kills ``_filter`` 10 (``L[-1] = 0``)."""
    ident, rng = _frozen(2, hazard_lambda=10.0)
    X = np.vstack([_rows(rng, 2, 0.0), _rows(rng, 3, 4.0)])
    steps = [ident.step(x) for x in X]
    ref, _ = _reference_filter(ident, X)
    _check_posteriors(ident, steps, ref)
    assert steps[-1].posterior[-1] > 0.9


def test_extreme_rows_do_not_underflow_the_posterior():
    """A row 3000 noise sigmas off two well-supported entries and a heavily penalized unknown
    (yet no gross outlier, which is > 1000 prior sigmas) gives log-likelihoods of hundreds
    of nats below zero under every hypothesis: the filter subtracts the maximum before
    exponentiating, so the posterior stays finite and matches the recursion. Kills
    ``_filter`` 64 (``joint += joint.max()`` underflows to 0 / 0)."""
    ident, rng = _frozen(2, run=150, hazard_lambda=10.0, unknown_penalty=400.0)
    X = np.vstack([_rows(rng, 2, 0.0), [[0.0, 300.0]]])
    assert ident.detector._prior_distance(X[-1]) < ident.detector.gross_sigmas**2
    steps = [ident.step(x) for x in X]
    ref, L = _reference_filter(ident, X)
    assert L[-1].max() < -400  # the premise: exp of twice the maximum underflows
    assert np.all(np.isfinite(steps[-1].posterior))
    _check_posteriors(ident, steps, ref)
    assert steps[-1].distance == pytest.approx(-L[-1][steps[-1].id], rel=1e-12)


def test_step_distance_is_minus_the_map_entrys_loglik_and_nothing_is_created():
    """``distance`` is ``-L[MAP entry]`` (not the first entry's, not the unknown's), whichever
    entry is the MAP (both are, in turn); ``created`` is None in the frozen step.

    Kills ``_filter`` 77, 80, 83, 86, 87 and ``_filter_only`` 40, 41, 42, 43."""
    ident, rng = _frozen(2, hazard_lambda=10.0)
    X = np.vstack([_rows(rng, 4, 0.0), _rows(rng, 4, 1.0)])
    steps = [ident.step(x) for x in X]
    ref, L = _reference_filter(ident, X)
    maps = ref[:, :-1].argmax(axis=1)
    assert set(maps.tolist()) == {0, 1}
    for s, k, row in zip(steps, maps, L, strict=True):
        assert s.id == k
        assert s.distance == pytest.approx(-row[k], rel=1e-12, abs=0)
        assert s.created is None
        assert isinstance(s.changepoint, bool)


def test_frozen_changepoint_is_located_where_the_new_map_took_over():
    """Entry 0 for five rows, then entry 1: with ``confirm=3`` the change is declared on the
    third row of entry 1, located at its first row (``changepoint_at``), and ``run_length``
    counts 1, 2, ... from the episode start, then from the located change.

    Kills ``_filter_only`` 13, 14, 15 (the step counter), 37, 41 (``changepoint_at``)."""
    ident, rng = _frozen(2, hazard_lambda=4.0, confirm=3)
    X = np.vstack([_rows(rng, 5, 0.0), _rows(rng, 5, 1.0)])
    steps = [ident.step(x) for x in X]
    ref, _ = _reference_filter(ident, X)
    maps = ref[:, :-1].argmax(axis=1)
    assert maps.tolist() == [0] * 5 + [1] * 5  # the premise
    assert [s.changepoint for s in steps] == [False] * 7 + [True] + [False] * 2
    assert [s.changepoint_at for s in steps] == [None] * 7 + [5] + [None] * 2
    assert [s.run_length for s in steps] == [1, 2, 3, 4, 5, 6, 7, 3, 4, 5]


def test_frozen_step_with_an_empty_library_answers_unknown():
    """No entries (frozen before anything grew): every step's belief is all on "unknown",
    id -1, probability 0, distance inf (no entry's loglik), symbol zeros.

    Kills ``_filter`` 84 (the unknown's loglik as distance) and ``_filter_only`` 26, 31
    (argmax over no entries)."""
    ident, rng = _frozen(0, max_situations=2)
    for x in _rows(rng, 3, 0.0):
        s = ident.step(x)
        assert s.id == -1 and s.probability == 0.0 and s.distance == math.inf
        np.testing.assert_array_equal(s.posterior, [0.0, 0.0, 1.0])
        np.testing.assert_array_equal(s.symbol, [0.0, 0.0])
        assert s.changepoint is False and s.created is None


def test_one_entry_frozen_step_identifies_it():
    """One entry: the MAP is that entry (id 0, its posterior as probability).
    Kills ``_filter_only`` 30 (argmax over ``post[:-2]``, empty with one entry)."""
    ident, rng = _frozen(1, hazard_lambda=10.0)
    X = _rows(rng, 3, 0.0)
    steps = [ident.step(x) for x in X]
    ref, _ = _reference_filter(ident, X)
    for s, r in zip(steps, ref, strict=True):
        assert s.id == 0 and s.probability == pytest.approx(r[0], rel=1e-12)


def test_entries_added_mid_episode_first_identification_is_not_a_change():
    """An empty library, one frozen step (unknown only), then two entries appear in the
    library: the first step that identifies an entry is the episode's first
    identification, not a change, even with ``confirm=1``. Kills ``_filter_only`` 33
    (``_map = +1`` after a step without entries)."""
    ident, rng = _frozen(0, hazard_lambda=10.0, confirm=1)
    assert ident.step(_rows(rng, 1, 0.0)[0]).id == -1
    _add_entries(ident, [_rows(rng, 30, 0.0), _rows(rng, 30, 1.0)])
    steps = [ident.step(x) for x in _rows(rng, 3, 1.0)]
    assert [s.id for s in steps] == [1, 1, 1]
    assert [s.changepoint for s in steps] == [False, False, False]


def test_second_entry_added_mid_episode_is_a_change_after_the_first():
    """One entry identified for three steps; then a second entry appears and the rows are
    its: with ``confirm=1`` the first step on it is a change located there. Kills
    ``_filter_only`` 32 (``len(post) > 2``: with one entry the MAP is never recorded, so
    the switch would count as the episode's first identification)."""
    ident, rng = _frozen(1, hazard_lambda=10.0, confirm=1)
    for x in _rows(rng, 3, 0.0):
        assert ident.step(x).id == 0
    _add_entries(ident, [_rows(rng, 30, 1.0)])
    s = ident.step(_rows(rng, 1, 1.0)[0])
    assert s.id == 1 and s.changepoint is True and s.changepoint_at == 3


# ------------------------------------------------------------------ gross outliers
def test_gross_outlier_boundary_keeps_the_belief_and_reports_no_change(monkeypatch):
    """The frozen step leaves out a row whose prior distance is *above* ``gross_sigmas**2``
    (1e6): the answer is the current belief, no change, distance inf, and the step counter
    does not move. A distance of exactly 1e6, or 5e3 (above ``2 * gross_sigmas``), is
    filtered; 1e7 (below ``gross_sigmas**3``) is left out.

    Kills ``_filter_only`` 2, 3, 4 (the threshold), 5, 11 (the answer), ``_current_post``
    1."""
    ident, rng = _frozen(2, hazard_lambda=10.0)
    X = _rows(rng, 6, 0.3, noise=0.3)
    distances = [None, 1e6, np.nextafter(1e6, np.inf), 5e3, 1e7, None]
    real = ident.detector._prior_distance
    ref, _ = _reference_filter(ident, X[[0, 1, 3, 5]])
    kept = iter(ref)
    belief, run = None, 0
    for x, d in zip(X, distances, strict=True):
        monkeypatch.setattr(
            ident.detector, "_prior_distance", real if d is None else lambda v, d=d: d
        )
        s = ident.step(x)
        gross = d is not None and d > 1e6
        if not gross:
            belief, run = next(kept), run + 1
            assert s.distance < math.inf
        else:
            assert s.distance == math.inf
        np.testing.assert_allclose(s.posterior[:2], belief[:2], rtol=1e-9, atol=0)
        assert s.posterior[-1] == pytest.approx(belief[-1], rel=1e-9)
        assert s.id == int(np.argmax(belief[:2])) and s.run_length == run
        assert s.changepoint is False and s.changepoint_at is None


def test_gross_outlier_first_in_an_episode_answers_no_belief(monkeypatch):
    """A gross outlier before any row of the episode was filtered: no belief yet, so id -1,
    an all-zero posterior and probability 0. Kills ``_current_post`` 1."""
    ident, rng = _frozen(2)
    monkeypatch.setattr(ident.detector, "_prior_distance", lambda v: 1e7)
    s = ident.step(_rows(rng, 1, 0.0)[0])
    assert s.id == -1 and s.probability == 0.0 and s.run_length == 0
    np.testing.assert_array_equal(s.posterior, np.zeros(ident.posterior_dim))


# ------------------------------------------------------------------ regime separation
def _reference_separation(L: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``min(D[i, j], D[j, i])``, ``D[i, j] = sum_t g_ti (L_ti - L_tj) / max(sum_t g_ti,
    1e-12)``, by loops in float64; the diagonal +inf."""
    L, g = L.astype(np.float64), g.astype(np.float64)
    n, K = L.shape
    D = np.zeros((K, K))
    for i in range(K):
        tot = max(sum(g[t, i] for t in range(n)), 1e-12)
        for j in range(K):
            D[i, j] = sum(g[t, i] * (L[t, i] - L[t, j]) for t in range(n)) / tot
    S = np.minimum(D, D.T)
    S[np.diag_indices(K)] = np.inf
    return S


def test_regime_separation_weights_by_responsibility_even_below_one_row():
    """Columns of responsibilities summing to less than one row (0.3 and 0.6) are still
    normalized by their own sum (the 1e-12 floor only guards an empty regime).
    Kills ``regime_separation`` 24 (a floor of 1.000000000001)."""
    rng = np.random.default_rng(3)
    L = rng.normal(size=(5, 3)) * 4.0
    g = rng.dirichlet(np.ones(3), size=5)
    g *= np.array([0.3, 0.6, 2.0]) / g.sum(axis=0)  # column sums 0.3, 0.6 and 2
    np.testing.assert_allclose(regime_separation(L, g), _reference_separation(L, g), rtol=1e-12)


def test_regime_separation_computes_in_float64_whatever_the_input_precision():
    """float32 responsibilities are widened before the weights are formed (not rounded to
    float32 weights), and extended-precision inputs give a float64 result.

    Kills ``regime_separation`` 3, 5 (``loglik`` not cast), 8, 10 (``responsibilities``
    not cast)."""
    rng = np.random.default_rng(4)
    L = rng.normal(size=(6, 3)) * 3.0
    g = rng.dirichlet(np.ones(3), size=6)
    g32 = g.astype(np.float32)
    S = regime_separation(L, g32)
    assert S.dtype == np.float64
    np.testing.assert_allclose(S, _reference_separation(L, g32), rtol=1e-13)
    for LL, gg in ((L.astype(np.longdouble), g), (L, g.astype(np.longdouble))):
        S = regime_separation(LL, gg)
        assert S.dtype == np.float64
        np.testing.assert_allclose(S, _reference_separation(L, g), rtol=1e-12)


# ------------------------------------------------------------------ the EM refit
def _training(episodes: list[np.ndarray], **kw) -> DynamicsIdentifier:
    """A training identifier (no scheduled refits) fed 40 mixed warm-up rows as episode 0
    and then ``episodes``, one episode each."""
    rng = np.random.default_rng(1)
    cfg = {"warmup": 40, "refit_every": 0, "min_support": 5, "hazard_lambda": 20.0, **kw}
    ident = DynamicsIdentifier(2, 1, **cfg)
    for x in np.vstack([_rows(rng, 20, 0.0, 0.4), _rows(rng, 20, 1.0, 0.4)]):
        ident.step(x)
    ident.end_run()
    for X in episodes:
        for x in X:
            ident.step(x)
        ident.end_run()
    return ident


def _alternating(seed: int, n_episodes: int = 6, length: int = 16, noise: float = 0.4):
    """Short episodes alternating offsets 0 and 1 (noisy: single rows are ambiguous)."""
    rng = np.random.default_rng(seed)
    return [_rows(rng, length, float(e % 2), noise) for e in range(n_episodes)]


def _set_library(ident: DynamicsIdentifier, runs: list[np.ndarray]) -> None:
    ident.library.set_entries([ident.prior.update_batch(r) for r in runs], [len(r) for r in runs])


def _reference_refit(ident: DynamicsIdentifier, merge_below: float | None = None):
    """The refit of the module docstring from its public parts: labels of the current
    entries (forward-backward over the buffer's episodes, switch ``1 / lambda``) when they
    use ``K`` regimes, then k-means restarts (restart ``r``: window ``em_windows[r % len]``,
    seed ``seed + r``; at least one when there is no entries' init), sticky switching EM
    from each, the first of highest likelihood; close regimes merged; regimes under
    ``min_support`` rows dropped (``merge_below`` overrides the identifier's). Returns
    (entries, supports)."""
    c, lib = ident.config, ident.library
    merge_below = c.merge_below if merge_below is None else merge_below
    X, ep = np.array(ident._buffer), np.array(ident._buffer_episodes)
    h = 1.0 / c.hazard_lambda
    K = c.n_situations or min(max(len(lib), 2), c.max_situations)

    def em(k, init):
        return fit_switching_regression(
            X, 1, k, episodes=ep, init_labels=init, tied_slopes=c.tied_slopes,
            switch_prob=h, stickiness=c.stickiness, prior=ident.prior,
        )  # fmt: skip

    inits = []
    if len(lib):
        starts = np.ones(len(X), dtype=bool)
        starts[1:] = ep[1:] != ep[:-1]
        g = forward_backward(lib.loglik(X), sticky_transition(len(lib), h), starts)[0]
        if len(set(g.argmax(axis=1).tolist())) >= K:
            inits.append(g.argmax(axis=1))
    first = len(inits)
    for r in range(first, first + max(c.em_restarts, 0 if inits else 1)):
        w = c.em_windows[r % len(c.em_windows)]
        inits.append(smoothed_residual_labels(X, 1, K, ep, window=w, seed=c.seed + r))
    fits = [em(K, init) for init in inits]
    best = fits[int(np.argmax([f.log_likelihood for f in fits]))]  # the first maximum
    while merge_below > 0 and len(best.library) > 1:
        S = regime_separation(best.library.loglik(X), best.responsibilities)
        i, j = np.unravel_index(np.argmin(S), S.shape)
        if S[i, j] >= merge_below:
            break
        labels = best.labels.copy()
        labels[labels == max(i, j)] = min(i, j)
        best = em(len(best.library) - 1, np.unique(labels, return_inverse=True)[1])
    keep = best.responsibilities.sum(axis=0) >= c.min_support
    entries = [e for e, k in zip(best.library.entries, keep, strict=True) if k]
    return entries, [s for s, k in zip(best.library.supports, keep, strict=True) if k]


def _refit_matches_reference(ident: DynamicsIdentifier) -> None:
    entries, supports = _reference_refit(ident)
    ident.refit()
    assert len(ident.library) == len(entries)
    for got, want in zip(ident.library.entries, entries, strict=True):
        for a in ("M", "V", "Psi", "nu"):
            np.testing.assert_allclose(getattr(got, a), getattr(want, a), rtol=1e-10, atol=0)
    np.testing.assert_allclose(ident.library.supports, supports, rtol=1e-10, atol=0)


def test_refit_from_the_current_entries_labels_is_the_documented_em():
    """Two entries, no restarts: the refit starts EM from the entries' smoothed labels over
    the buffer's episodes and fits K = 2 sticky, tied-slope regimes with the identifier's
    switch probability, stickiness and prior.

    Kills ``_em`` 5, 15 (episodes), 7 (tied slopes), 10, 20 (prior), 18, 25 (switch), 19
    (stickiness); ``refit`` 17 (K), 23, 26, 27, 32, 35, 42 (the entries' labels), 48,
    90."""
    rng = np.random.default_rng(5)
    ident = _training(_alternating(2), em_restarts=0, hazard_lambda=8.0)
    _set_library(ident, [_rows(rng, 20, 0.0), _rows(rng, 20, 1.0)])
    _refit_matches_reference(ident)


def test_refit_restarts_use_their_window_and_seed_and_untied_slopes():
    """``n_situations=2`` with one k-means restart after the entries' labels: restart 1
    smooths over ``em_windows[1]`` with seed ``seed + 1``; untied slopes reach EM.
    Kills ``_em`` 17 (tied slopes dropped), ``refit`` 82 (window and seed shifted)."""
    rng = np.random.default_rng(6)
    ident = _training(
        _alternating(3), n_situations=2, em_restarts=1, em_windows=(3, 5), seed=1,
        tied_slopes=False,
    )  # fmt: skip
    _set_library(ident, [_rows(rng, 20, 0.0), _rows(rng, 20, 1.0)])
    _refit_matches_reference(ident)


def test_refit_without_an_entries_init_runs_its_kmeans_restart():
    """One entry cannot label four regimes, so the only init is k-means restart 0: the
    buffer's residuals smoothed within episodes over ``em_windows[0] = 1`` step, seed
    ``seed + 0 = 1`` (four clusters of two regimes: the partition depends on the seed).

    Kills ``refit`` 71 (no init: EM's own default window and seed), 73, 77, 81, 83 (the
    restart's arguments)."""
    rng = np.random.default_rng(7)
    ident = _training(_alternating(2), n_situations=4, em_restarts=1, em_windows=(1,), seed=1)
    _set_library(ident, [_rows(rng, 20, 0.0)])
    _refit_matches_reference(ident)


def test_refit_from_one_entry_fits_two_regimes_with_one_restart():
    """One entry, ``n_situations`` unset, no restarts asked for: K is at least 2 and one
    k-means restart runs (restart 0, window ``em_windows[0] = 9``) even with
    ``em_restarts=0`` and no more (restart 1, window 3, would fit better here).

    Kills ``refit`` 12 (K = 1), 61 (no init at all), 63 (two restarts), 75 (the window
    smoothing across episodes)."""
    rng = np.random.default_rng(8)
    ident = _training(_alternating(2), em_restarts=0, em_windows=(9, 3), seed=1)
    _set_library(ident, [_rows(rng, 20, 0.0)])
    X, ep = np.array(ident._buffer), np.array(ident._buffer_episodes)
    lls = [
        fit_switching_regression(
            X, 1, 2, episodes=ep, init_labels=smoothed_residual_labels(X, 1, 2, ep, w, 1 + r),
            switch_prob=1 / 20, stickiness=1000.0, prior=ident.prior,
        ).log_likelihood
        for r, w in enumerate((9, 3))
    ]  # fmt: skip
    assert lls[1] > lls[0]  # the premise: a second restart would win
    _refit_matches_reference(ident)
    assert len(ident.library) == 2


def test_refit_caps_the_regimes_at_max_situations():
    """A library of three entries (added directly) with ``max_situations=2``: the refit
    fits two regimes, not three. Kills ``refit`` 13 (no upper bound on K)."""
    rng = np.random.default_rng(9)
    ident = _training(_alternating(2), em_restarts=0, max_situations=2)
    _set_library(ident, [_rows(rng, 20, float(k)) for k in range(3)])
    _refit_matches_reference(ident)
    assert len(ident.library) == 2


def test_refit_merges_close_regimes_and_refits_over_the_episodes():
    """Three regimes fitted on two-regime data, two of them closer than ``merge_below``:
    merged, then EM refits two regimes over the buffer's episodes.
    Kills ``refit`` 103 (the merge refit without episodes)."""
    rng = np.random.default_rng(10)
    ident = _training(_alternating(2), n_situations=3, em_restarts=1, merge_below=0.5)
    _set_library(ident, [_rows(rng, 20, 0.0), _rows(rng, 20, 1.0)])
    assert len(_reference_refit(ident, merge_below=0.0)[0]) == 3  # the premise: no drop
    _refit_matches_reference(ident)
    assert len(ident.library) == 2


def test_refit_tie_keeps_the_first_init(monkeypatch):
    """When fits tie in likelihood (forced here), the earlier init wins: the current entries'
    labels before the k-means restart (the entries keep their numbering). Kills ``refit``
    99 (``>=``: the last tied fit)."""
    rng = np.random.default_rng(11)
    ident = _training(_alternating(2), em_restarts=1)
    _set_library(ident, [_rows(rng, 20, 0.0), _rows(rng, 20, 1.0)])
    X, ep = np.array(ident._buffer), np.array(ident._buffer_episodes)
    starts = np.r_[True, ep[1:] != ep[:-1]]
    g = forward_backward(ident.library.loglik(X), sticky_transition(2, 1 / 20), starts)[0]
    want = fit_switching_regression(
        X, 1, 2, episodes=ep, init_labels=g.argmax(axis=1), switch_prob=1 / 20,
        stickiness=1000.0, prior=ident.prior,
    )  # fmt: skip
    real = ident._em
    monkeypatch.setattr(ident, "_em", lambda *a: replace(real(*a), log_likelihood=0.0))
    ident.refit()
    for got, e in zip(ident.library.entries, want.library.entries, strict=True):
        np.testing.assert_allclose(got.M, e.M, rtol=1e-10, atol=0)


def test_refit_keeps_a_regime_of_exactly_min_support_rows():
    """One regime over a buffer of exactly ``min_support`` rows (its responsibilities are
    all 1, so it holds exactly that many): kept, the library replaced by it.
    Kills ``refit`` 111 (``>``: nothing kept, the library left as it was)."""
    rng = np.random.default_rng(12)
    ident = _training([], n_situations=1, min_support=100)
    while len(ident._buffer) < 100:
        ident.step(_rows(rng, 1, 0.0, 0.4)[0])
    assert len(ident._buffer) == 100 and len(ident.library) == 0
    ident.refit()
    assert len(ident.library) == 1 and ident.library.supports == [100.0]


def test_refit_resets_the_schedule_and_the_belief(monkeypatch):
    """After a refit nothing is left to refit: going frozen right after it does not refit
    again (same generation); and the belief restarts: a gross outlier as the next step
    answers no belief (id -1, zeros). Kills ``refit`` 135 (``_since_refit = 1``), 136
    (``_log_belief = ""``)."""
    rng = np.random.default_rng(13)
    ident = _training(_alternating(2), refit_every=10**6, refit_min=2)
    _set_library(ident, [_rows(rng, 20, 0.0), _rows(rng, 20, 1.0)])
    for x in _rows(rng, 3, 0.0):
        ident.step(x)
    ident.refit()
    gen = ident.library.generation
    ident.set_training(False)
    assert ident.library.generation == gen
    monkeypatch.setattr(ident.detector, "_prior_distance", lambda v: 1e7)
    s = ident.step(_rows(rng, 1, 0.0)[0])
    assert s.id == -1
    np.testing.assert_array_equal(s.posterior, np.zeros(ident.posterior_dim))


# ------------------------------------------------------------------ forks' episodes
def test_a_forks_episode_that_overfills_the_buffer_by_one_drops_the_oldest_row():
    """The root's buffer holds ``buffer_size`` rows: a fork's episode that brings it to one
    more drops the oldest; the fork's rows join as an episode of their own (-1), and count
    towards the refit schedule. Kills ``_absorb`` 15 (trimming only from two over)."""
    rng = np.random.default_rng(14)
    root = _training([], buffer_size=60)
    old = [x.copy() for x in root._buffer]
    old_eps, since = list(root._buffer_episodes), root._since_refit
    fork = root.fork()
    rows = _rows(rng, 61 - len(old), 0.0, 0.4)
    for x in rows:
        fork.step(x)
    fork.end_run()
    assert len(root._buffer) == 60
    np.testing.assert_array_equal(np.array(root._buffer), np.vstack([old[1:], rows]))
    assert root._buffer_episodes == old_eps[1:] + [-1] * len(rows)
    assert root._since_refit == since + len(rows)
