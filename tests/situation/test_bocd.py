"""Multivariate BOCD: the run-length posterior against brute force, pruning, numerics, detection."""

import itertools

import numpy as np
import pytest
from scipy import stats
from scipy.special import logsumexp

from sa_agents.situation import MultivariateBOCD, NormalWishart
from sa_agents.situation.metrics import changepoint_f1
from sa_agents.situation.synthetic import switching_stream


def _scipy_predictive(prior, run, x):
    """Student-t predictive of x after the batch posterior of ``run``, evaluated by scipy."""
    post = prior.update_batch(run) if len(run) else prior
    df, loc, shape = post.predictive()
    return stats.multivariate_t(loc=loc, shape=shape, df=df).logpdf(x)


def _brute_force_posteriors(prior, X, hazard):
    """The BOCD recursion recomputed from scratch each step with scipy densities."""
    logp, out = np.array([0.0]), []
    for t, x in enumerate(X):
        pred = np.array([_scipy_predictive(prior, X[t - k : t], x) for k in range(len(logp))])
        joint = logp + pred
        new = np.concatenate([[np.log(hazard) + logsumexp(joint)], joint + np.log1p(-hazard)])
        logp = new - logsumexp(new)
        out.append(np.exp(logp))
    return out


def _enumerated_posterior(prior, X, hazard):
    """P(r_t = k | x_1:t) by summing over every segmentation of x_1:t (exponential, tiny t)."""
    t = len(X)
    mass = {}
    for cuts in itertools.product([0, 1], repeat=t):  # cuts[i] = 1: change right after x_i
        logp = sum(np.log(hazard) if c else np.log1p(-hazard) for c in cuts)
        start = 0
        for i in range(t - 1):
            if cuts[i]:
                logp += prior.log_marginal_likelihood(X[start : i + 1])
                start = i + 1
        logp += prior.log_marginal_likelihood(X[start:])
        r = 0 if cuts[-1] else t - start
        mass[r] = np.logaddexp(mass.get(r, -np.inf), logp)
    total = logsumexp(list(mass.values()))
    post = np.zeros(t + 1)
    for r, v in mass.items():
        post[r] = np.exp(v - total)
    return post


@pytest.fixture
def small_stream():
    rng = np.random.default_rng(3)
    X = np.vstack([rng.normal(size=(12, 3)), rng.normal(2.5, 0.4, size=(12, 3))])
    prior = NormalWishart(np.zeros(3), kappa=1.0, nu=5.0, scale=np.eye(3))
    return prior, X


def test_run_length_posterior_equals_brute_force_without_pruning(small_stream):
    prior, X = small_stream
    det = MultivariateBOCD(prior, hazard_lambda=8.0, max_run_length=None, refactor_every=5)
    refs = _brute_force_posteriors(prior, X, 1 / 8)
    for step, ref in zip((det.update(x) for x in X), refs, strict=True):
        np.testing.assert_allclose(step.run_length_posterior, ref, atol=1e-10)


def test_convention_matches_enumeration_over_segmentations(small_stream):
    prior, X = small_stream
    det = MultivariateBOCD(prior, hazard_lambda=4.0, max_run_length=None)
    for t, x in enumerate(X[:9]):
        post = det.update(x).run_length_posterior
        np.testing.assert_allclose(post, _enumerated_posterior(prior, X[: t + 1], 0.25), atol=1e-10)
        assert post[0] == pytest.approx(0.25)  # P(r_t = 0 | x) = H under this convention


def test_log_evidence_equals_enumeration(small_stream):
    prior, X = small_stream
    det = MultivariateBOCD(prior, hazard_lambda=4.0, max_run_length=None)
    for x in X[:6]:
        det.update(x)
    terms = []
    for cuts in itertools.product([0, 1], repeat=5):
        logp, start = 0.0, 0
        for i, c in enumerate(cuts):
            logp += np.log(0.25) if c else np.log(0.75)
            if c:
                logp += prior.log_marginal_likelihood(X[start : i + 1])
                start = i + 1
        terms.append(logp + prior.log_marginal_likelihood(X[start:6]))
    assert det.log_evidence == pytest.approx(logsumexp(terms), rel=1e-10)


def test_pruning_keeps_mass_and_agrees_before_the_cap(small_stream):
    prior, X = small_stream
    full = MultivariateBOCD(prior, hazard_lambda=8.0, max_run_length=None)
    capped = MultivariateBOCD(prior, hazard_lambda=8.0, max_run_length=6)
    for t, x in enumerate(X):
        a, b = full.update(x).run_length_posterior, capped.update(x).run_length_posterior
        assert b.sum() == pytest.approx(1.0)
        assert len(b) == min(t + 2, 7)
        if t < 6:
            np.testing.assert_allclose(a, b, atol=1e-12)
        else:  # the tail beyond the cap is folded into the last hypothesis
            assert b[-1] >= a[6] - 1e-12


@pytest.mark.parametrize("refactor_every", [50, 100])
def test_capped_run_statistics_stay_exact_after_long_streams(refactor_every):
    """Sherman-Morrison drift is removed by refactoring; every held run equals its batch fit."""
    rng = np.random.default_rng(0)
    d, R = 26, 40
    X = rng.normal(size=(1600, d)) * rng.uniform(0.01, 10, size=d)  # badly scaled features
    prior = NormalWishart.from_data(X[:200])
    det = MultivariateBOCD(prior, 60.0, max_run_length=R, refactor_every=refactor_every)
    for x in X[:1537]:
        det.update(x)
    slots = det._slots()
    for k in (1, 7, R):
        post = prior.update_batch(X[1537 - k : 1537])
        s = slots[k]
        np.testing.assert_allclose(det._mu[s], post.mu, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(det._tinv[s] @ post.scale, np.eye(d), atol=1e-6)
        assert det._logdet[s] == pytest.approx(np.linalg.slogdet(post.scale)[1], rel=1e-9)


def test_detects_sustained_changes_at_d26():
    f1s = []
    for seed in range(3):
        s = switching_stream(d=26, seed=seed, separation=1.0)
        det = MultivariateBOCD(NormalWishart.from_data(s.X[:52]), hazard_lambda=60.0)
        found = [st.changepoint_at for st in map(det.update, s.X) if st.changepoint]
        f1s.append(changepoint_f1(s.changepoints, found, margin=10)["f1"])
    assert min(f1s) >= 0.85 and np.mean(f1s) >= 0.9, f1s


def test_single_outliers_do_not_fire_but_a_sustained_shift_does():
    rng = np.random.default_rng(5)
    d = 26
    X = rng.normal(size=(400, d))
    X[120] += 12.0 * rng.choice([-1.0, 1.0], size=d)  # single gross outliers
    X[250, :5] -= 25.0
    X[330:] += 1.5  # sustained change
    det = MultivariateBOCD(NormalWishart.from_data(X[:60]), hazard_lambda=60.0)
    steps = [det.update(x) for x in X]
    found = [(s.t, s.changepoint_at) for s in steps if s.changepoint]
    assert len(found) == 1, found
    declared, located = found[0]
    assert abs(located - 330) <= 2 and declared - 330 <= 10


def test_bad_input_raises():
    prior = NormalWishart(np.zeros(3), 1.0, 5.0, np.eye(3))
    det = MultivariateBOCD(prior)
    with pytest.raises(ValueError, match="length 3"):
        det.update(np.zeros(2))
    with pytest.raises(ValueError, match="non-finite"):
        det.update(np.array([1.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="hazard_lambda"):
        MultivariateBOCD(prior, hazard_lambda=1.0)
    with pytest.raises(ValueError, match="max_run_length"):
        MultivariateBOCD(prior, max_run_length=0)
    with pytest.raises(TypeError, match="NormalWishart"):
        MultivariateBOCD({"mu": 0})
