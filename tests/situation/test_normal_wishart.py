"""The Normal-Wishart math against batch formulas and scipy."""

import numpy as np
import pytest
from scipy import stats

from sa_agents.situation import NormalWishart


def _prior(d, rng):
    A = rng.normal(size=(d, d))
    return NormalWishart(rng.normal(size=d), kappa=0.7, nu=d + 3.5, scale=A @ A.T + d * np.eye(d))


@pytest.mark.parametrize("d", [1, 3, 26])
def test_recursive_updates_equal_batch_posterior(d):
    rng = np.random.default_rng(d)
    prior = _prior(d, rng)
    X = rng.normal(size=(40, d)) * 2.0 + 1.0
    post = prior
    for x in X:
        post = post.update(x)
    batch = prior.update_batch(X)
    assert post.kappa == pytest.approx(prior.kappa + 40)
    assert post.nu == pytest.approx(prior.nu + 40)
    np.testing.assert_allclose(post.mu, batch.mu, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(post.scale, batch.scale, rtol=1e-10)


def test_one_sample_update_has_no_scatter_term():
    """The paper's Lemma 2 adds S at every step; the correct update adds only kappa/(k+1) DD^T."""
    prior = NormalWishart(np.zeros(2), kappa=1.0, nu=4.0, scale=np.eye(2))
    x = np.array([2.0, -1.0])
    post = prior.update(x)
    np.testing.assert_allclose(post.scale, np.eye(2) + 0.5 * np.outer(x, x))
    np.testing.assert_allclose(post.mu, x / 2)


@pytest.mark.parametrize("d", [2, 26])
def test_predictive_matches_scipy_multivariate_t(d):
    rng = np.random.default_rng(1)
    post = _prior(d, rng).update_batch(rng.normal(size=(30, d)))
    df, loc, shape = post.predictive()
    assert df == pytest.approx(post.nu - d + 1)
    np.testing.assert_allclose(shape, post.scale * (post.kappa + 1) / (post.kappa * df))
    Y = rng.normal(size=(5, d)) * 1.5
    ref = stats.multivariate_t(loc=loc, shape=shape, df=df).logpdf(Y)
    np.testing.assert_allclose(post.logpdf(Y), ref, rtol=1e-10)
    assert post.logpdf(Y[0]) == pytest.approx(ref[0], rel=1e-10)


def test_closed_form_evidence_equals_product_of_predictives():
    rng = np.random.default_rng(2)
    prior = _prior(4, rng)
    X = rng.normal(size=(25, 4))
    seq, post = 0.0, prior
    for x in X:
        seq += post.logpdf(x)
        post = post.update(x)
    assert prior.log_marginal_likelihood(X) == pytest.approx(seq, rel=1e-10)


def test_from_data_prior_is_proper_even_on_constant_features():
    X = np.zeros((60, 5))
    X[:, 0] = np.random.default_rng(0).normal(size=60)  # four features never move
    for scale_from in ("differences", "sample"):
        prior = NormalWishart.from_data(X, scale_from=scale_from)
        assert prior.nu == 3 * 5 + 1 and prior.kappa == pytest.approx(0.1)
        assert np.all(np.linalg.eigvalsh(prior.scale) > 0)
    sample = NormalWishart.from_data(X, scale_from="sample")
    np.testing.assert_allclose(sample.expected_covariance()[0, 0], np.var(X[:, 0]), rtol=1e-4)


def test_from_data_scale_ignores_mean_shifts_between_situations():
    rng = np.random.default_rng(1)
    X = rng.normal(scale=0.1, size=(200, 3))
    X[100:] += 5.0  # two situations in the warm-up data
    within = NormalWishart.from_data(X).expected_covariance()
    pooled = NormalWishart.from_data(X, scale_from="sample").expected_covariance()
    assert np.all(np.diag(within) < 0.1)  # about the within-run 0.01 (one jump adds 0.06)
    assert np.all(np.diag(pooled) > 5.0)  # the sample variance absorbs the shift
    with pytest.raises(ValueError, match="scale_from"):
        NormalWishart.from_data(X, scale_from="median")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"nu": 1.5}, "nu must exceed"),
        ({"kappa": 0.0}, "kappa must be positive"),
        ({"scale": -np.eye(3)}, "positive definite"),
        ({"scale": np.array([[1.0, 0.5, 0], [0, 1, 0], [0, 0, 1]])}, "symmetric"),
        ({"mu": np.array([0.0, np.nan, 0.0])}, "non-finite"),
        ({"scale": np.eye(2)}, "shape"),
    ],
)
def test_bad_parameters_raise(kwargs, match):
    args = {"mu": np.zeros(3), "kappa": 1.0, "nu": 5.0, "scale": np.eye(3)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        NormalWishart(**args)


def test_bad_observations_raise():
    prior = NormalWishart(np.zeros(3), 1.0, 5.0, np.eye(3))
    with pytest.raises(ValueError, match="length 3"):
        prior.update(np.zeros(4))
    with pytest.raises(ValueError, match="non-finite"):
        prior.update(np.array([0.0, np.inf, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        prior.logpdf(np.zeros((2, 2)))
