"""BOCD beyond the online recursion: gross outliers, pruning, MAP segmentation of a series."""

import itertools

import numpy as np
import pytest

from sa_agents.situation import MultivariateBOCD, NormalWishart, RegressionBOCD
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW
from sa_agents.situation.synthetic import switching_stream


def _unit_prior(d=2):
    return NormalWishart(np.zeros(d), kappa=0.5, nu=d + 3.0, scale=np.eye(d) * (d + 1.0))


def test_one_huge_vector_is_an_outlier_not_nan():
    rng = np.random.default_rng(0)
    det = MultivariateBOCD(_unit_prior(3), hazard_lambda=50.0)
    X = rng.normal(size=(300, 3))
    X[120] = 1e10
    flags = [det.update(x).outlier for x in X]
    assert flags[120] and sum(flags) == 1
    post = det.run_length_posterior
    assert np.all(np.isfinite(post)) and post.sum() == pytest.approx(1.0)
    assert det.t == 299  # the outlier got no index
    # the regression detector too, with a huge regressor or a huge target
    Z = rng.normal(size=(200, 2))
    Xr = np.hstack([Z, Z @ np.array([[1.0], [-0.5]]) + 0.1 * rng.normal(size=(200, 1))])
    rdet = RegressionBOCD(MNIW.from_data(Xr[:50], 2), hazard_lambda=50.0)
    Xr[80, 0] = 1e10
    Xr[90, 2] = -1e10
    out = [rdet.update(x).outlier for x in Xr]
    assert out[80] and out[90] and sum(out) == 2
    assert np.all(np.isfinite(rdet.run_length_posterior))


def test_soak_heavy_tails_and_gross_outliers_never_nan():
    """A short soak (the 10^6-step version: benchmarks/soak_bocd.py, 721 s, no NaN)."""
    rng = np.random.default_rng(1)
    det = MultivariateBOCD(_unit_prior(2), hazard_lambda=100.0, max_run_length=50)
    n = 8_000
    X = rng.standard_t(1.5, size=(n, 2))  # infinite variance
    gross = rng.random(n) < 0.002
    X[gross] = rng.choice([-1.0, 1.0], size=(gross.sum(), 2)) * 10.0 ** rng.uniform(
        4, 12, size=(gross.sum(), 1)
    )
    for i, x in enumerate(X):
        det.update(x)
        if i % 997 == 0:
            assert np.all(np.isfinite(det.run_length_posterior))
    assert np.all(np.isfinite(det.run_length_posterior))


def test_pruning_keeps_the_posterior_and_the_decisions():
    s = switching_stream(d=4, n_situations=3, n_segments=8, separation=2.0, seed=2)
    prior = NormalWishart.from_data(s.X[:60])
    full = MultivariateBOCD(prior, 60.0, max_run_length=300)
    pruned = MultivariateBOCD(prior, 60.0, max_run_length=300, prune_mass=1e-8)
    sizes, live = [], []
    for x in s.X:
        a, b = full.update(x), pruned.update(x)
        assert a.changepoint == b.changepoint and a.map_run_length == b.map_run_length
        k = len(b.run_length_posterior)
        # a dropped run's mass in the full detector may regrow a little (to 1.5e-6 here)
        np.testing.assert_allclose(b.run_length_posterior, a.run_length_posterior[:k], atol=1e-5)
        sizes.append(k)
        live.append(int(np.count_nonzero(b.run_length_posterior)))
    assert np.mean(sizes) < 0.5 * np.mean([min(t + 2, 301) for t in range(len(s.X))])
    assert np.mean(live) < 0.85 * np.mean(sizes)  # runs dropped between the live ones
    with pytest.raises(ValueError, match="prune_mass"):
        MultivariateBOCD(prior, 60.0, prune_mass=0.5)


def _brute_force_map(prior, X, hazard):
    """Best segmentation by enumerating all 2^(T-1) boundary sets."""
    T = len(X)
    best, arg = -np.inf, None
    for cuts in itertools.product([0, 1], repeat=T - 1):
        lp, start, starts = 0.0, 0, []
        for i, c in enumerate(cuts):
            lp += np.log(hazard) if c else np.log1p(-hazard)
            if c:
                lp += prior.log_marginal_likelihood(X[start : i + 1])
                start = i + 1
                starts.append(start)
        lp += prior.log_marginal_likelihood(X[start:])
        if lp > best:
            best, arg = lp, starts
    return arg


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_segment_equals_brute_force_map_segmentation(seed):
    rng = np.random.default_rng(seed)
    X = np.vstack([rng.normal(0, 1, (4, 2)), rng.normal(3, 0.5, (4, 2)), rng.normal(-2, 1, (3, 2))])
    prior = _unit_prior(2)
    det = MultivariateBOCD(prior, hazard_lambda=5.0)
    assert det.segment(X) == _brute_force_map(prior, X, 1 / 5.0)


def test_segment_regression_brute_force_and_missing_rows():
    rng = np.random.default_rng(4)
    Z = rng.normal(size=(10, 1))
    Y = np.where(np.arange(10)[:, None] < 5, 2 * Z, -2 * Z + 1) + 0.05 * rng.normal(size=(10, 1))
    X = np.hstack([Z, Y])
    prior = MNIW(np.zeros((2, 1)), np.eye(2), 4.0, np.eye(1) * 0.1, 1)
    det = RegressionBOCD(prior, hazard_lambda=5.0)
    want = _brute_force_map(prior, X, 0.2)
    assert det.segment(X) == want
    Xm = np.insert(X, 3, np.nan, axis=0)  # a missing row shifts the indices, nothing else
    assert det.segment(Xm) == [w + 1 if w > 3 else w for w in want]
    with pytest.raises(ValueError, match="shape"):
        det.segment(X[:, :1])
