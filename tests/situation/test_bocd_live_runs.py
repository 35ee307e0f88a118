"""Pruned BOCD scores and updates only the live runs (copies: ``test_detector_copies.py``)."""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest

from sa_agents.situation import MultivariateBOCD, NormalWishart, RegressionBOCD
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW


def _regression_stream(n=400, seed=0):
    rng = np.random.default_rng(seed)
    Z = rng.normal(size=(n, 3))
    Y = Z @ rng.normal(size=(3, 2)) + 0.1 * rng.normal(size=(n, 2))
    Y[n // 2 :] += 1.0  # the dynamics' offset changes half-way
    return np.hstack([Z, Y])


def _detectors(seed=0):
    X = _regression_stream(seed=seed)
    reg = RegressionBOCD(MNIW.from_data(X[:100], 3), 30.0)
    nw = MultivariateBOCD(NormalWishart.from_data(X[:100]), 30.0)
    return X, (reg, nw)


@pytest.mark.parametrize("which", [0, 1])
def test_an_index_array_of_every_slot_updates_exactly_as_the_slice(which):
    X, dets = _detectors()
    det = dets[which]
    for x in X[:60]:
        det.update(x)
    other = copy.deepcopy(det)
    n, rl = det._n, (det._head - np.arange(det._n)) % det._cap
    a = det._predict_and_update(X[60], slice(0, n), rl)
    b = other._predict_and_update(X[60], np.arange(n), rl)
    np.testing.assert_array_equal(a, b)
    for s1, s2 in zip(det._stats(), other._stats(), strict=True):
        np.testing.assert_array_equal(s1, s2)


@pytest.mark.parametrize("which", [0, 1])
def test_a_subset_updates_only_its_slots(which):
    X, dets = _detectors(seed=1)
    det = dets[which]
    for x in X[:60]:
        det.update(x)
    full = copy.deepcopy(det)
    before = [s.copy() for s in det._stats()]
    n, rl = det._n, (det._head - np.arange(det._n)) % det._cap
    live = np.array([0, 3, 7, n - 1])
    lp = det._predict_and_update(X[60], live, rl[live])
    lp_full = full._predict_and_update(X[60], slice(0, n), rl)
    np.testing.assert_allclose(lp, lp_full[live], rtol=1e-12)
    dead = np.setdiff1d(np.arange(det._cap), live)
    for s, s_full, s0 in zip(det._stats(), full._stats(), before, strict=True):
        np.testing.assert_allclose(s[live], s_full[live], rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(s[dead], s0[dead])  # untouched


def test_dropped_runs_have_no_mass_and_are_not_updated():
    X = _regression_stream(n=600, seed=2)
    X[300:, 3:] -= 1.0  # undo the offset change: one long segment
    det = RegressionBOCD(MNIW.from_data(X[:100], 3), 30.0, max_run_length=1000, prune_mass=1e-6)
    for x in X:
        det.update(x)
    post = det.run_length_posterior
    assert len(post) > 400  # the long run is held (the ring has not wrapped)
    assert np.count_nonzero(post) < 0.5 * len(post)  # 223 of 601 live here
    dead = det._slots()[post == 0]
    assert np.all(det._logp[dead] == -np.inf)
    frozen = [s[dead].copy() for s in det._stats()]
    det.update(X[-1])
    assert np.all(det._logp[dead] == -np.inf)
    for s, s0 in zip(det._stats(), frozen, strict=True):
        np.testing.assert_array_equal(s[dead], s0)  # neither scored nor updated


def test_the_returned_posterior_is_the_held_mass_after_pruning():
    """The step's posterior (zeroed and renormalised in place of a recomputation) equals
    the one recomputed from the held log masses, including after a compaction."""
    X = _regression_stream(n=600, seed=4)
    det = RegressionBOCD(MNIW.from_data(X[:100], 3), 30.0, max_run_length=300, prune_mass=1e-4)
    lengths = set()
    for x in X:
        out = det.update(x)
        np.testing.assert_allclose(out.run_length_posterior, det.run_length_posterior, rtol=1e-12)
        assert out.map_run_length == int(np.argmax(det.run_length_posterior))
        lengths.add(len(out.run_length_posterior))
    assert min(lengths) < max(lengths) - 8  # the tail was cut at least once


def _matching_window(det: RegressionBOCD, slot: int, X_seen: np.ndarray) -> int | None:
    """The k for which the slot's statistics are the batch posterior of the last k rows."""
    for k in range(1, len(X_seen) + 1):
        post = det.prior.update_batch(X_seen[-k:])
        if np.allclose(det._M[slot], post.M, rtol=1e-6, atol=1e-9) and np.allclose(
            det._V[slot], post.V, rtol=1e-6, atol=1e-12
        ):
            return k
    return None


def test_the_capped_run_keeps_current_statistics_when_its_neighbour_was_dropped():
    """At the run-length cap the oldest run folds into run ``max_run_length``. With pruning
    that run may have been dropped (stale statistics): the folded run must then carry the
    oldest run's statistics (all its observations since its start), never the stale ones."""
    rng = np.random.default_rng(7)
    Z = rng.normal(size=(160, 3))
    Y = Z @ rng.normal(size=(3, 2)) + 0.05 * rng.normal(size=(160, 2))
    X = np.hstack([Z, Y])
    N = 20
    det = RegressionBOCD(
        MNIW.from_data(X[:60], 3), 30.0, max_run_length=N, prune_mass=1e-3, refactor_every=10**6
    )
    folds_onto_dropped = 0
    for t, x in enumerate(X):
        if det._n == det._cap:
            second = (det._head + 2) % det._cap
            folds_onto_dropped += bool(det._logp[second] == -np.inf)
        det.update(x)
        post = det.run_length_posterior
        capped = det._slots()[-1]
        if len(post) == N + 1 and post[-1] > 0:
            k = _matching_window(det, capped, X[: t + 1])
            assert k is not None and k >= N, (t, k)
    assert folds_onto_dropped >= 5  # the case happened (10 times here)


def test_pruning_a_posterior_thinner_than_prune_mass_everywhere_keeps_the_most_probable_run():
    """With prune_mass near its bound, a posterior spread over more than 1 / prune_mass run
    lengths has no entry above it; pruning used to drop every run (a 0 / 0 posterior, NaN
    from then on). The most probable run is kept, with all the mass."""
    X = np.random.default_rng(3).normal(size=(40, 2))
    det = MultivariateBOCD(NormalWishart.from_data(X[:20]), 60.0)
    for x in X[:20]:
        det.update(x)
    det.prune_mass = 0.09  # set now: every one of the 21 runs is still held
    n = det._n
    assert n > 1 / 0.09
    thin = np.full(n, 0.5 / n)
    thin[5] = 0.6 / n  # the most probable, still below prune_mass
    thin /= thin.sum()
    post = det._prune(thin)
    assert np.all(np.isfinite(post))
    np.testing.assert_array_equal(np.flatnonzero(post), [5])
    assert post[5] == 1.0
    step = det.update(X[20])  # the detector goes on from the kept run
    assert np.all(np.isfinite(step.run_length_posterior))


@pytest.mark.parametrize("lam, mass", [(60.0, 1 / 60.0), (60.0, 0.05), (20.0, 0.09)])
def test_a_prune_mass_at_or_above_the_hazard_is_refused(lam, mass):
    """A fresh run's mass is exactly H = 1/lambda, so a prune_mass >= H would prune every
    new run and no change could be found (a 6-sigma shift went unseen at 0.02 / 60)."""
    prior = NormalWishart(np.zeros(2), 0.5, 5.0, np.eye(2))
    msg = (
        f"prune_mass must be below the hazard 1/hazard_lambda = {1.0 / lam:.6g}, got {mass}: "
        "a fresh run's mass is the hazard, so every new run would be pruned and no change found"
    )
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        MultivariateBOCD(prior, lam, prune_mass=mass)
    MultivariateBOCD(prior, lam, prune_mass=float(np.nextafter(1.0 / lam, 0.0)))


def test_a_shift_is_found_with_the_largest_prune_mass_allowed():
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(0, 1, (150, 2)), rng.normal(6, 1, (60, 2))])
    prior = NormalWishart.from_data(X[:50])
    det = MultivariateBOCD(prior, 60.0, prune_mass=0.9 / 60.0)
    found = [s.changepoint_at for s in map(det.update, X) if s.changepoint]
    assert found == [150]


def test_the_dynamics_identifier_refuses_such_a_prune_mass_when_built():
    from sa_agents.situation.dynamics_identifier import DynamicsIdentifier

    with pytest.raises(ValueError, match=r"below the hazard 1/hazard_lambda = 0.0333333, got 0.05"):
        DynamicsIdentifier(4, n_inputs=2, hazard_lambda=30.0, prune_mass=0.05)
