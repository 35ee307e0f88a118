"""The conditional (dynamics-only) detector: MNIW math and what it ignores."""

import numpy as np
import pytest
from scipy import stats
from scipy.special import logsumexp

from sa_agents.situation import SituationIdentifier
from sa_agents.situation.bocd import MultivariateBOCD, RegressionBOCD
from sa_agents.situation.metrics import changepoint_f1
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW


def _regression_stream(rng, n_in=3, q=2, n=40, switch=20, noise=0.1):
    Z = rng.normal(size=(n, n_in))
    B1, B2 = rng.normal(size=(n_in, q)), rng.normal(size=(n_in, q))
    Y = np.vstack([Z[:switch] @ B1, Z[switch:] @ B2]) + noise * rng.normal(size=(n, q))
    return np.hstack([Z, Y])


def test_recursive_equals_batch_and_evidence_equals_predictives():
    rng = np.random.default_rng(0)
    X = _regression_stream(rng)
    prior = MNIW.from_data(X, 3)
    post, seq = prior, 0.0
    for x in X[:25]:
        seq += post.logpdf(x)
        post = post.update(x)
    batch = prior.update_batch(X[:25])
    for a, b in ((post.M, batch.M), (post.V, batch.V), (post.Psi, batch.Psi)):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    assert prior.log_marginal_likelihood(X[:25]) == pytest.approx(seq, rel=1e-10)


def test_evidence_of_a_posterior_and_a_repeated_call_equal_the_predictives():
    """A posterior made by an update (built without re-validation, its inverse and log
    determinants cached on first use) scores data as the chain of predictives does, and the
    cached second call equals the first."""
    rng = np.random.default_rng(5)
    X = _regression_stream(rng, n_in=4, q=3)
    post = MNIW.from_data(X, 4).update_batch(X[:12])
    seq, p = 0.0, post
    for x in X[12:30]:
        seq += p.logpdf(x)
        p = p.update(x)
    first = post.log_marginal_likelihood(X[12:30])
    assert first == pytest.approx(seq, rel=1e-10)
    assert post.log_marginal_likelihood(X[12:30]) == first
    np.testing.assert_allclose(post._inverse_and_logdets()[0] @ post.V, np.eye(5), atol=1e-9)


@pytest.mark.parametrize(("a", "d"), [(0.6, 1), (5.5, 3), (20.25, 12), (100.0, 27)])
def test_multivariate_gamma_equals_scipy(a, d):
    from scipy.special import multigammaln

    from sa_agents.situation.regression import _multigammaln

    assert _multigammaln(a, d) == pytest.approx(multigammaln(a, d), rel=1e-13, abs=1e-12)


def test_predictive_matches_scipy():
    rng = np.random.default_rng(1)
    X = _regression_stream(rng)
    post = MNIW.from_data(X, 3).update_batch(X[:10])
    df, loc, shape = post.predictive(X[11])
    ref = stats.multivariate_t(loc=loc, shape=shape, df=df).logpdf(X[11, 3:])
    assert post.logpdf(X[11]) == pytest.approx(ref, rel=1e-10)


@pytest.mark.parametrize("max_run_length", [None, 100])
def test_run_length_posterior_equals_brute_force(max_run_length):
    rng = np.random.default_rng(2)
    X = _regression_stream(rng)
    prior = MNIW.from_data(X, 3)
    det = RegressionBOCD(prior, 8.0, max_run_length, refactor_every=7)
    logp, h = np.array([0.0]), 1 / 8
    for t, x in enumerate(X):
        step = det.update(x)
        pred = np.array(
            [(prior.update_batch(X[t - k : t]) if k else prior).logpdf(x) for k in range(len(logp))]
        )
        joint = logp + pred
        new = np.concatenate([[np.log(h) + logsumexp(joint)], joint + np.log1p(-h)])
        logp = new - logsumexp(new)
        np.testing.assert_allclose(step.run_length_posterior, np.exp(logp), atol=1e-9)


def test_conditional_detector_ignores_policy_changes_the_joint_one_sees():
    """Inputs change distribution (a new command regime) while the dynamics stay: only the
    joint detector fires. Then the dynamics change: the conditional detector fires there."""
    rng = np.random.default_rng(3)
    n_in, q = 6, 6
    B = rng.normal(size=(n_in, q)) / np.sqrt(n_in)
    B2 = B + 0.6 * rng.normal(size=(n_in, q)) / np.sqrt(n_in)
    Z = rng.normal(size=(600, n_in))
    Z[200:400] = 2.0 + 0.4 * rng.normal(size=(200, n_in))  # policy regime change at 200
    Y = Z @ B + 0.05 * rng.normal(size=(600, q))
    Y[450:] = Z[450:] @ B2 + 0.05 * rng.normal(size=(150, q))  # dynamics change at 450
    X = np.hstack([Z, Y])
    # strength=1: on this low-noise, exactly linear stream the default (20) also fires a few
    # spurious changes in the stationary part (documented in MNIW.from_data)
    cond = RegressionBOCD(MNIW.from_data(X[:100], n_in, strength=1.0), 60.0)
    joint = MultivariateBOCD(NormalWishart.from_data(X[:100]), 60.0)
    found_c = [s.changepoint_at for s in map(cond.update, X) if s.changepoint]
    found_j = [s.changepoint_at for s in map(joint.update, X) if s.changepoint]
    assert changepoint_f1(np.array([450]), np.array(found_c), 10)["f1"] == 1.0, found_c
    assert any(abs(c - 200) <= 10 for c in found_j), found_j  # the joint model sees the policy


def test_identifier_with_conditional_detector_saves_and_loads(tmp_path):
    rng = np.random.default_rng(4)
    X = np.vstack([_regression_stream(rng, n=200, switch=100) for _ in range(2)])
    ident = SituationIdentifier(5, detector="conditional", n_inputs=3, tau=5.0, min_support=30)
    outs = [ident.step(x) for x in X]
    assert any(o.changepoint for o in outs) and isinstance(ident.prior, MNIW)
    loaded = SituationIdentifier.load(ident.save(tmp_path / "c.npz"))
    assert loaded.config.detector == "conditional" and isinstance(loaded.prior, MNIW)
    np.testing.assert_array_equal(loaded.prior.M, ident.prior.M)
    with pytest.raises(ValueError, match="n_inputs"):
        SituationIdentifier(5, detector="conditional")
    with pytest.raises(ValueError, match="unknown detector"):
        SituationIdentifier(5, detector="hmm")
    with pytest.raises(TypeError, match="MatrixNormalInverseWishart"):
        SituationIdentifier(5, detector="conditional", n_inputs=3, prior=NormalWishart.from_data(X))
