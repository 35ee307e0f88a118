"""The run models of the BOCD detectors against their conjugate models, step by step.

Every run of a detector after ``k`` observations must hold the batch posterior of the last
``k`` observations (``NormalWishart.update_batch``, ``MatrixNormalInverseWishart.update_batch``)
and score each observation by that posterior's predictive density; the rank-one path and the
exact rebuild (``_refactor``) must agree; the prior distance that flags gross outliers is the
per-dimension squared Mahalanobis distance under the prior predictive.
"""

import math
import re

import numpy as np
import pytest

from sa_agents.situation.bocd import MultivariateBOCD, RegressionBOCD
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW


class _RecordingNW(MultivariateBOCD):
    """Keeps what every step's ``_predict_and_update`` returned: (run lengths, log density)."""

    def _predict_and_update(self, x, live, rl):
        lp = super()._predict_and_update(x, live, rl)
        self.record.append((np.array(rl, copy=True), np.array(lp, copy=True)))
        return lp


class _RecordingMNIW(RegressionBOCD):
    def _predict_and_update(self, x, live, rl):
        lp = super()._predict_and_update(x, live, rl)
        self.record.append((np.array(rl, copy=True), np.array(lp, copy=True)))
        return lp


def _nw_stream(n=70, d=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d)) * np.array([1.0, 0.5, 2.0])[:d] + np.array([0.3, -1.0, 2.0])[:d]
    X[n // 2 :] += 1.5  # a change half way, so the runs differ
    prior = NormalWishart(
        np.array([0.2, -0.5, 1.0])[:d], 0.7, d + 3.0, np.diag([1.0, 0.4, 3.0])[:d, :d]
    )
    return prior, X


def _mniw_stream(n=70, n_in=2, q=2, seed=1):
    rng = np.random.default_rng(seed)
    Z = rng.normal(size=(n, n_in))
    B = rng.normal(size=(n_in, q))
    Y = Z @ B + 0.3 * rng.normal(size=(n, q)) + np.array([0.5, -0.2])[:q]
    Y[n // 2 :] += Z[n // 2 :] @ rng.normal(size=(n_in, q))  # the dynamics change half way
    X = np.hstack([Z, Y])
    return MNIW.from_data(X[:30], n_in, strength=2.0), X


def _held_runs(det, prior, X, t):
    """(slot, batch posterior) of every run ``det`` holds after ``t`` observations."""
    slots = det._slots()
    for k in range(det._n):
        yield slots[k], (prior.update_batch(X[t - k : t]) if k else prior)


def _nw_run(det, prior, X, t):
    """Assert every held run of ``det`` (after ``t`` observations) is the batch posterior."""
    for s, post in _held_runs(det, prior, X, t):
        np.testing.assert_allclose(det._mu[s], post.mu, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(det._tinv[s], np.linalg.inv(post.scale), rtol=1e-8, atol=1e-10)
        assert det._logdet[s] == pytest.approx(
            np.linalg.slogdet(post.scale)[1], rel=1e-10, abs=1e-10
        )


def _mniw_run(det, prior, X, t):
    for s, post in _held_runs(det, prior, X, t):
        np.testing.assert_allclose(det._V[s], post.V, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(det._M[s], post.M, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(det._pinv[s], np.linalg.inv(post.Psi), rtol=1e-8, atol=1e-10)
        assert det._logdet[s] == pytest.approx(np.linalg.slogdet(post.Psi)[1], rel=1e-10, abs=1e-10)


#: steps whose log densities are checked: the first ones, both sides of the numpy/torch
#: switch at 32 runs and of the capacity doubling at 64, the last
_STEPS = (0, 1, 2, 3, 31, 32, 33, 63, 64, 65, 69)


def _check_predictives(det, prior, X):
    """Each step's log density for run length k is the predictive of the last k points."""
    for t in _STEPS:
        rl, lp = det.record[t]
        for k, value in zip(rl, lp, strict=True):
            post = prior.update_batch(X[t - k : t]) if k else prior
            assert value == pytest.approx(float(post.logpdf(X[t])), rel=1e-10, abs=1e-10), (t, k)


@pytest.mark.parametrize("refactor_every", [1, 10_000])
def test_joint_runs_are_the_batch_posteriors_and_score_by_their_predictive(refactor_every):
    """Rank-one path (never refactored) and exact rebuild (after every step) alike, through a
    capacity doubling (70 > 64 runs): statistics of every run length and every step's log
    predictive equal the Normal-Wishart batch posterior's; the first step's log evidence is
    the prior predictive's. Kills (MultivariateBOCD) most of _alloc_stats, _prepare_prior,
    _set_prior, _tables, _predict_and_update and _refactor."""
    prior, X = _nw_stream()
    det = _RecordingNW(prior, 8.0, None, refactor_every=refactor_every)
    det.record = []
    evidence = 0.0
    for t, x in enumerate(X):
        det.update(x)
        if t == 0:
            evidence = det.log_evidence
        if t + 1 in (1, 2, 40, 70):
            _nw_run(det, prior, X, t + 1)
    assert evidence == pytest.approx(float(prior.logpdf(X[0])), rel=1e-12)
    _check_predictives(det, prior, X)


@pytest.mark.parametrize("refactor_every", [1, 10_000])
def test_regression_runs_are_the_batch_posteriors_and_score_by_their_predictive(refactor_every):
    """The same for the matrix-normal inverse-Wishart runs; up to 32 runs the update uses
    numpy, beyond that torch (70 steps: both, and a capacity doubling).
    Kills xǁRegressionBOCDǁ_alloc_stats 54."""
    prior, X = _mniw_stream()
    det = _RecordingMNIW(prior, 8.0, None, refactor_every=refactor_every)
    det.record = []
    for t, x in enumerate(X):
        det.update(x)
        if t == 0:
            assert det.log_evidence == pytest.approx(prior.logpdf(X[0]), rel=1e-12)
        if t + 1 in (1, 2, 20, 33, 70):
            _mniw_run(det, prior, X, t + 1)
    _check_predictives(det, prior, X)


@pytest.mark.parametrize(
    "cls, stream",
    [(RegressionBOCD, _mniw_stream), (MultivariateBOCD, _nw_stream)],
    ids=["regression", "joint"],
)
def test_log_evidence_of_two_steps_is_the_mixture_of_predictives(cls, stream):
    """p(x0, x1) = p(x0) [(1 - H) p(x1 | x0) + H p(x1)]: pins each model's predictive
    constant (xǁRegressionBOCDǁ_alloc_stats 54; xǁMultivariateBOCDǁ_tables 43, its LOG_PI)."""
    prior, X = stream()
    h = 1 / 8
    det = cls(prior, 8.0, None)
    det.update(X[0])
    det.update(X[1])
    p1 = prior.update(X[0]).logpdf(X[1])
    ref = prior.logpdf(X[0]) + np.logaddexp(math.log1p(-h) + p1, math.log(h) + prior.logpdf(X[1]))
    assert det.log_evidence == pytest.approx(ref, rel=1e-12)


def test_a_refactored_regression_scale_is_exactly_symmetric():
    """The rebuilt V of every run is stored symmetric (torch's inverse is not, by ~1e-16), and
    the rank-one updates keep it so (xǁRegressionBOCDǁ_refactor 88)."""
    prior, X = _mniw_stream()
    det = RegressionBOCD(prior, 8.0, None, refactor_every=7)
    for x in X[:40]:
        det.update(x)
    V, P = det._V[det._slots()], det._pinv[det._slots()]
    np.testing.assert_array_equal(V, V.transpose(0, 2, 1))
    np.testing.assert_array_equal(P, P.transpose(0, 2, 1))


@pytest.mark.parametrize("cls", [MultivariateBOCD, RegressionBOCD])
def test_pruned_runs_keep_their_batch_posteriors(cls):
    """With pruning, runs dropped between held ones leave the live slots an index array: the
    held runs are updated through copies that must be written back
    (xǁMultivariateBOCDǁ_predict_and_update 50, 51)."""
    if cls is MultivariateBOCD:
        prior, X = _nw_stream(n=120)
        check = _nw_run
    else:
        prior, X = _mniw_stream(n=120)
        check = _mniw_run
    det = cls(prior, 30.0, None, refactor_every=10_000, prune_mass=1e-3)
    saw_gap = False
    for x in X:
        det.update(x)
        n = det._n
        held = det._logp[:n] > -np.inf
        saw_gap |= not held.all()
    assert saw_gap
    slots = det._slots()
    held_k = [k for k in range(det._n) if det._logp[slots[k]] > -np.inf]
    assert len(held_k) < det._n
    full = cls(prior, 30.0, None, refactor_every=10_000)
    for x in X:
        full.update(x)
    for k in held_k:
        for a, b in zip(det._stats(), full._stats(), strict=True):
            np.testing.assert_allclose(a[slots[k]], b[full._slots()[k]], rtol=1e-9, atol=1e-10)
    check(full, prior, X, len(X))


def test_joint_prior_distance_is_the_mahalanobis_distance_per_dimension():
    """D^T shape^-1 D / d with the prior predictive's Student-t shape
    (xǁMultivariateBOCDǁ_prior_distance 3, 5-7, 9-11, 13-15)."""
    prior, _ = _nw_stream()
    det = MultivariateBOCD(prior)
    df, loc, shape = prior.predictive()
    for x in (np.array([3.0, -2.0, 0.5]), np.array([0.2, -0.5, 1.0]), np.array([-40.0, 7.0, 9.0])):
        D = x - loc
        assert det._prior_distance(x) == pytest.approx(D @ np.linalg.solve(shape, D) / 3, rel=1e-12)


def test_regression_prior_distance_is_the_larger_of_target_and_regressor_distances():
    """max(e^T Cov^-1 e / q, z^T V z / p) with Cov = shape df / (df - 2) the prior predictive's
    covariance of the targets and p = n_inputs + 1
    (xǁRegressionBOCDǁ_prior_distance 10, 12-14, 19-23)."""
    prior, _ = _mniw_stream()
    det = RegressionBOCD(prior)
    q, p = prior.n_outputs, prior.n_inputs + 1
    for x, which in (
        (np.array([0.1, -0.2, 4.0, -3.0]), "target"),
        (np.array([0.8, 0.3, 1.5, 2.0]), "target"),
        (np.array([30.0, -20.0, 0.0, 0.0]), "regressor"),
    ):
        z = np.append(x[:2], 1.0)
        h = z @ prior.V @ z
        if which == "regressor":
            x[2:] = prior.M.T @ z  # no residual: only the regressors are far
        df, loc, shape = prior.predictive(x)
        e = x[2:] - loc
        target = e @ np.linalg.solve(shape * df / (df - 2.0), e) / q
        regressor = h / p
        assert (target > regressor) == (which == "target")
        assert det._prior_distance(x) == pytest.approx(max(target, regressor), rel=1e-12)


def test_joint_refactor_reports_a_singular_scale():
    """A prior scale below the rounding of the data's scatter: the rebuilt T of the run [x] is
    (T0 + x x^T) - x x^T + 0 = 0 exactly, and the rebuild says so
    (xǁMultivariateBOCDǁ_refactor 64, 67-72)."""
    prior = NormalWishart(np.array([0.5]), 1.0, 3.0, np.array([[1e-300]]))
    det = MultivariateBOCD(prior, 8.0, None, refactor_every=1)
    msg = (
        "a run's scale matrix lost positive definiteness; the prior scale is too small for "
        "the data (use NormalWishart.from_data or a larger scale)"
    )
    with pytest.raises(FloatingPointError, match="^" + re.escape(msg) + "$"):
        det.update(np.array([0.5]))


def test_regression_refactor_reports_a_singular_residual_scale():
    """Intercept-only model with a vague V0 = 1e20 and Psi0 = 1e-20: after one y = 0.1 the
    rebuilt Psi is (1e-20 + 0.01) - 0.1 * 1 * 0.1 = 0 exactly
    (xǁRegressionBOCDǁ_refactor 72, 75-77)."""
    prior = MNIW(np.zeros((1, 1)), np.array([[1e20]]), 3.0, np.array([[1e-20]]), 0)
    det = RegressionBOCD(prior, 8.0, None, refactor_every=1, gross_sigmas=1e15)
    msg = "a run's residual scale lost positive definiteness"
    with pytest.raises(FloatingPointError, match="^" + re.escape(msg) + "$"):
        det.update(np.array([0.1]))
