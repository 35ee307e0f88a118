"""The sticky-HMM filter, dynamics-model entries and the label-fitted oracle."""

import itertools

import numpy as np
import pytest
from scipy import stats
from scipy.special import logsumexp

from sa_agents.situation.dynamics_library import DynamicsLibrary
from sa_agents.situation.hmm import (
    OnlineFilter,
    forward_backward,
    forward_filter,
    sticky_transition,
)
from sa_agents.situation.oracle import ceiling_report, fit_oracle, steps_to_identify
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW
from sa_agents.situation.stream import feed_stream
from sa_agents.situation.synthetic import switching_linear_system


def _small_hmm(seed=0, T=6, K=3):
    rng = np.random.default_rng(seed)
    L = rng.normal(scale=2.0, size=(T, K))
    A = rng.dirichlet(np.ones(K), size=K)
    pi = rng.dirichlet(np.ones(K))
    starts = np.zeros(T, dtype=bool)
    starts[0] = starts[4] = True  # a second episode starts at t = 4
    return L, A, pi, starts


def _path_logp(path, L, A, pi, starts):
    lp = 0.0
    for t, s in enumerate(path):
        lp += (np.log(pi[s]) if starts[t] else np.log(A[path[t - 1], s])) + L[t, s]
    return lp


def test_forward_filter_and_smoother_equal_brute_force_enumeration():
    L, A, pi, starts = _small_hmm()
    T, K = L.shape
    res = forward_filter(L, A, starts, pi)
    gamma, xi, ev = forward_backward(L, A, starts, pi)
    paths = list(itertools.product(range(K), repeat=T))
    full = np.array([_path_logp(p, L, A, pi, starts) for p in paths])
    assert ev == pytest.approx(logsumexp(full), abs=1e-10)
    assert res.log_evidence == pytest.approx(logsumexp(full), abs=1e-10)
    for t in range(T):
        # filtered: paths of the prefix 0..t
        pre = {}
        for p in itertools.product(range(K), repeat=t + 1):
            pre[p] = _path_logp(p, L[: t + 1], A, pi, starts[: t + 1])
        lp = np.array([logsumexp([v for p, v in pre.items() if p[t] == k]) for k in range(K)])
        np.testing.assert_allclose(res.posterior[t], np.exp(lp - logsumexp(lp)), atol=1e-12)
        sm = np.array([logsumexp(full[[p[t] == k for p in paths]]) for k in range(K)])
        np.testing.assert_allclose(gamma[t], np.exp(sm - logsumexp(sm)), atol=1e-12)
    # expected transitions, only within episodes (t -> t + 1 where t + 1 is not a start)
    w = np.exp(full - logsumexp(full))
    want = np.zeros((K, K))
    for p, wp in zip(paths, w, strict=True):
        for t in range(T - 1):
            if not starts[t + 1]:
                want[p[t], p[t + 1]] += wp
    np.testing.assert_allclose(xi, want, atol=1e-12)
    np.testing.assert_array_equal(res.ids, res.posterior.argmax(axis=1))


def test_online_filter_equals_batch_filter_on_a_sticky_chain():
    L, _, _, starts = _small_hmm(seed=1, T=12)
    A = sticky_transition(3, 0.1)
    res = forward_filter(L, A, starts)
    f = OnlineFilter(0.1)
    for t in range(len(L)):
        if starts[t]:
            f.reset()
        np.testing.assert_allclose(f.step(L[t]), res.posterior[t], atol=1e-12)


def test_online_filter_grows_and_rejects_bad_input():
    f = OnlineFilter(0.05, new_mass=0.2)
    f.step(np.array([0.0, -1.0]))
    before = np.exp(f.log_belief)
    pred = np.exp(f.predict(3))
    assert pred[2] == pytest.approx(0.2 * (1 - 0.05) + 0.8 * 0.05 / 2)
    assert pred[:2].sum() == pytest.approx(1 - pred[2])
    assert before.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="NaN"):
        f.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="switch_prob"):
        OnlineFilter(0.0)
    with pytest.raises(ValueError, match="row-stochastic"):
        forward_filter(np.zeros((3, 2)), np.ones((2, 2)))


def test_entry_likelihoods_equal_scipy_multivariate_t():
    sysm = switching_linear_system(n=400, seed=3)
    X, ni = sysm.X, sysm.n_inputs
    prior = MNIW.from_data(X, ni)
    lib = DynamicsLibrary(prior)
    lib.add_run(X[sysm.labels == 0][:50])
    lib.add_run(X[sysm.labels == 1][:7])  # few rows: wide predictive
    got = lib.loglik(X[:20])
    for k, e in enumerate(lib.entries):
        for i, x in enumerate(X[:20]):
            df, loc, shape = e.predictive(x)
            want = stats.multivariate_t(loc=loc, shape=shape, df=df).logpdf(x[ni:])
            assert got[i, k] == pytest.approx(want, abs=1e-9)
    df, loc, shape = prior.predictive(X[0])
    assert lib.prior_loglik(X[:1])[0] == pytest.approx(
        stats.multivariate_t(loc=loc, shape=shape, df=df).logpdf(X[0, ni:]), abs=1e-9
    )
    back = DynamicsLibrary.from_arrays(prior, lib.to_arrays())
    np.testing.assert_allclose(back.loglik(X[:20]), got, atol=1e-12)
    lib.freeze()
    with pytest.raises(RuntimeError, match="frozen"):
        lib.add_run(X[:5])


def test_steps_to_identify_counts_within_the_new_segment():
    labels = np.array([0, 0, 1, 1, 1, 2, 2, 0, 0, 0])
    ids = np.array([0, 0, 0, 1, 1, 0, 0, 0, 0, 0])
    eps = np.array([0, 0, 0, 0, 0, 0, 0, 1, 1, 1])  # the 2 -> 0 change is a reset, not a switch
    lags = steps_to_identify(ids, labels, eps)
    np.testing.assert_array_equal(lags, [1.0, np.nan])


def test_oracle_recovers_regimes_of_a_switching_linear_system():
    train = switching_linear_system(n=3000, seed=0)
    test = switching_linear_system(n=1500, seed=1)
    oracle = fit_oracle(train.X, train.labels, train.n_inputs, episodes=train.episodes)
    assert oracle.switch_prob == pytest.approx(1 / 60, rel=0.3)
    res = oracle.filter(test.X, test.episodes)
    assert res.posterior.shape == (1500, 3)
    assert np.mean(res.ids == test.labels) > 0.95
    rep = ceiling_report(
        train.X,
        train.labels,
        test.X,
        test.labels,
        train.n_inputs,
        train_episodes=train.episodes,
        test_episodes=test.episodes,
    )
    assert rep["accuracy"] > 0.95 and rep["nmi"] > 0.85
    assert rep["steps_to_identify"] <= 2
    assert rep["mse_true"] <= rep["mse_filtered"] < 0.5 * rep["mse_pooled"]
    with pytest.raises(ValueError, match="labels"):
        fit_oracle(train.X, train.labels[:-1], train.n_inputs)


def test_row_path_equals_batch_scores():
    sysm = switching_linear_system(n=300, seed=5)
    lib = DynamicsLibrary(MNIW.from_data(sysm.X, sysm.n_inputs))
    for k in range(3):
        lib.add_run(sysm.X[sysm.labels == k])
    want = np.hstack([lib.loglik(sysm.X[:5]), lib.prior_loglik(sysm.X[:5])[:, None]])
    got = np.array([lib.loglik_row(x) for x in sysm.X[:5]])
    np.testing.assert_allclose(got, want, atol=1e-10)


def test_oracle_identifier_filters_like_the_batch_oracle():
    from sa_agents.situation.oracle import oracle_identifier

    train = switching_linear_system(n=2000, seed=0)
    test = switching_linear_system(n=600, seed=1)
    ident = oracle_identifier(
        train.X, train.labels, train.X.shape[1], train.n_inputs, hazard_lambda=60.0
    )
    batch = fit_oracle(train.X, train.labels, train.n_inputs, switch_prob=1 / 60.0, strength=20.0)
    res = batch.filter(test.X, test.episodes)
    ids = feed_stream(ident, test.X, test.episodes).ids
    assert len(ident) == 3 and not ident.training
    assert np.mean(ids == res.ids) > 0.99


def test_oracle_identifier_takes_a_preset_with_more_situations_than_labels():
    from sa_agents.situation.oracle import oracle_identifier

    train = switching_linear_system(n=900, seed=0, n_regimes=2)
    ident = oracle_identifier(
        train.X, train.labels, train.X.shape[1], train.n_inputs, n_situations=4
    )
    assert len(ident) == 2 and ident.symbol_dim == 8


@pytest.mark.parametrize("start_rows", [(0,), (0, 1), (0, 4), (0, 2, 3), (0, 1, 2, 3, 4)])
def test_smoother_equals_brute_force_for_any_episode_boundaries(start_rows):
    """Boundaries next to each other, at the last row, every row a start (no transitions)."""
    rng = np.random.default_rng(len(start_rows))
    T, K = 5, 2
    L = rng.normal(scale=2.0, size=(T, K))
    A = rng.dirichlet(np.ones(K), size=K)
    pi = rng.dirichlet(np.ones(K))
    starts = np.zeros(T, dtype=bool)
    starts[list(start_rows)] = True
    gamma, xi, ev = forward_backward(L, A, starts, pi)
    paths = list(itertools.product(range(K), repeat=T))
    full = np.array([_path_logp(p, L, A, pi, starts) for p in paths])
    w = np.exp(full - logsumexp(full))
    assert ev == pytest.approx(logsumexp(full), abs=1e-10)
    want_g, want_xi = np.zeros((T, K)), np.zeros((K, K))
    for p, wp in zip(paths, w, strict=True):
        want_g[np.arange(T), p] += wp
        for t in range(T - 1):
            if not starts[t + 1]:
                want_xi[p[t], p[t + 1]] += wp
    np.testing.assert_allclose(gamma, want_g, atol=1e-12)
    np.testing.assert_allclose(xi, want_xi, atol=1e-12)
