"""Forward-backward advancing all episodes together (the EM refit's E-step) against brute-force
enumeration and against the step-by-step recursions, and the dispatch between the two."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.special import logsumexp

from sa_agents.situation import hmm
from sa_agents.situation.hmm import forward_backward, sticky_transition


def _episodes(lengths: list[int], K: int, seed: int):
    rng = np.random.default_rng(seed)
    T = sum(lengths)
    L = rng.normal(scale=2.0, size=(T, K))
    starts = np.zeros(T, dtype=bool)
    starts[np.cumsum([0, *lengths[:-1]])] = True
    A = rng.dirichlet(np.ones(K), size=K)
    pi = rng.dirichlet(np.ones(K))
    return L, A, pi, starts


def _brute_force(L, A, pi, starts):
    T, K = L.shape
    paths = list(itertools.product(range(K), repeat=T))
    lp = np.zeros(len(paths))
    for i, p in enumerate(paths):
        for t, s in enumerate(p):
            lp[i] += (np.log(pi[s]) if starts[t] else np.log(A[p[t - 1], s])) + L[t, s]
    w = np.exp(lp - logsumexp(lp))
    gamma = np.zeros((T, K))
    xi = np.zeros((K, K))
    for p, wp in zip(paths, w, strict=True):
        gamma[np.arange(T), p] += wp
        for t in range(T - 1):
            if not starts[t + 1]:
                xi[p[t], p[t + 1]] += wp
    return gamma, xi, float(logsumexp(lp))


def test_both_recursions_equal_brute_force_on_unequal_episodes(hmm_recursions):
    # lengths out of order and a one-step episode: the running prefix changes every step
    L, A, pi, starts = _episodes([2, 4, 1, 3], K=2, seed=3)
    gamma, xi, ev = forward_backward(L, A, starts, pi)
    want_g, want_xi, want_ev = _brute_force(L, A, pi, starts)
    np.testing.assert_allclose(gamma, want_g, atol=1e-12)
    np.testing.assert_allclose(xi, want_xi, atol=1e-12)
    assert ev == pytest.approx(want_ev, abs=1e-10)


def test_by_episode_equals_by_step_on_a_refit_sized_stream(monkeypatch):
    rng = np.random.default_rng(0)
    lengths = [int(n) for n in rng.integers(1, 400, size=60)]
    L, _, pi, starts = _episodes(lengths, K=4, seed=1)
    A = sticky_transition(4, 1 / 30)
    out = {}
    for name, below in (("episode", 0), ("step", 10**9)):
        monkeypatch.setattr(hmm, "BATCH_EPISODES_BELOW", below)
        out[name] = forward_backward(L, A, starts, pi)
    (g1, x1, e1), (g2, x2, e2) = out["episode"], out["step"]
    np.testing.assert_allclose(g1, g2, rtol=0, atol=1e-13)
    np.testing.assert_allclose(x1, x2, rtol=1e-12)
    assert e1 == pytest.approx(e2, rel=1e-13)
    np.testing.assert_array_equal(g1.argmax(axis=1), g2.argmax(axis=1))


def test_many_short_episodes_take_the_episode_path_and_one_long_one_the_step_path(monkeypatch):
    calls = []
    for name in ("_recursions_by_episode", "_recursions_by_step"):
        real = getattr(hmm, name)
        monkeypatch.setattr(hmm, name, lambda *a, _r=real, _n=name: calls.append(_n) or _r(*a))
    A = sticky_transition(3, 0.05)
    L, _, pi, starts = _episodes([25] * 8, K=3, seed=0)  # longest = T / 8
    forward_backward(L, A, starts, pi)
    L, _, pi, starts = _episodes([60, 20, 20], K=3, seed=0)  # longest = T / 1.7
    forward_backward(L, A, starts, pi)
    assert calls == ["_recursions_by_episode", "_recursions_by_step"]
    assert hmm.BATCH_EPISODES_BELOW == 4


def test_zero_likelihood_names_the_first_such_step_on_either_path(hmm_recursions):
    L, A, pi, starts = _episodes([5, 5, 5, 5, 5], K=2, seed=2)
    A = np.array([[1.0, 0.0], [0.0, 1.0]])  # no switching
    pi = np.array([1.0, 0.0])  # every episode starts in state 0
    L[[7, 13], 0] = -np.inf  # state 0 impossible at steps 7 and 13
    with pytest.raises(FloatingPointError, match="step 7:"):
        forward_backward(L, A, starts, pi)
