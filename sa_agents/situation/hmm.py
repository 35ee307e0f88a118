"""Sticky hidden-Markov filtering over a set of situation models.

The hidden situation follows a Markov chain that stays put with probability ``1 - h`` and
otherwise jumps to one of the other situations uniformly (``h`` about 1 / the mean segment
length: "sticky"). Each step every situation model scores the new transition (its one-step
log likelihood); the forward filter turns these scores into ``P(situation_t | x_1:t)``, and
forward-backward (for EM) into ``P(situation_t | x_1:T)``. Everything runs in log space, so a
very unlikely transition cannot underflow the belief. An episode start resets the belief to
the initial distribution (a reset is not a switch of the hidden condition).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp


def sticky_transition(n_states: int, switch_prob: float) -> np.ndarray:
    """(K, K) transition matrix: stay with ``1 - switch_prob``, else uniform over the rest."""
    k = int(n_states)
    if k < 1:
        raise ValueError(f"n_states must be >= 1, got {n_states}")
    check_probability(switch_prob, "switch_prob")
    if k == 1:
        return np.ones((1, 1))
    A = np.full((k, k), switch_prob / (k - 1))
    np.fill_diagonal(A, 1.0 - switch_prob)
    return A


def check_probability(p: float, name: str) -> float:
    """``p`` as a float in (0, 1), or a ValueError naming it."""
    p = float(p)
    if not (math.isfinite(p) and 0.0 < p < 1.0):
        raise ValueError(f"{name} must be in (0, 1), got {p}")
    return p


@dataclass(frozen=True)
class FilterResult:
    """Output of a filter pass over ``T`` steps and ``K`` situations.

    ``posterior[t] = P(s_t | x_1:t)`` (filtered), ``predicted[t] = P(s_t | x_1:t-1)`` (the
    belief before seeing step t: what a causal predictor may use), ``ids`` the MAP of the
    posterior and ``map_prob`` its probability; ``log_evidence`` = log p(x_1:T).
    """

    ids: np.ndarray
    posterior: np.ndarray
    predicted: np.ndarray
    map_prob: np.ndarray
    log_evidence: float


def _prepare(loglik, transition, episode_starts, initial):
    L = np.asarray(loglik, dtype=np.float64)
    if L.ndim != 2 or L.shape[1] < 1:
        raise ValueError(f"loglik must be (T, K) with K >= 1, got shape {L.shape}")
    if np.isnan(L).any() or np.isposinf(L).any():
        raise ValueError("loglik has NaN or +inf entries")
    T, K = L.shape
    A = np.asarray(transition, dtype=np.float64)
    if A.shape != (K, K) or (A < 0).any() or not np.allclose(A.sum(axis=1), 1.0):
        raise ValueError(f"transition must be a ({K}, {K}) row-stochastic matrix")
    pi = np.full(K, 1.0 / K) if initial is None else np.asarray(initial, dtype=np.float64)
    if pi.shape != (K,) or (pi < 0).any() or not np.isclose(pi.sum(), 1.0):
        raise ValueError(f"initial must be a probability vector of length {K}")
    starts = np.zeros(T, dtype=bool) if episode_starts is None else np.asarray(episode_starts)
    if starts.shape != (T,):
        raise ValueError(f"episode_starts must have length {T}")
    starts = starts.astype(bool).copy()
    if T:
        starts[0] = True
    with np.errstate(divide="ignore"):
        return L, np.log(A), np.log(pi), starts


def episode_starts_of(episodes: np.ndarray | None, T: int) -> np.ndarray | None:
    """Boolean starts from an episode-index column (True where the index changes)."""
    if episodes is None:
        return None
    e = np.asarray(episodes)
    if e.shape != (T,):
        raise ValueError(f"episodes must have length {T}, got shape {e.shape}")
    s = np.ones(T, dtype=bool)
    s[1:] = e[1:] != e[:-1]
    return s


def _scaled_likelihoods(L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``exp(L - rowmax)`` and the row maxima: probabilities that cannot all underflow."""
    m = L.max(axis=1)
    if not np.all(np.isfinite(m)):
        t = int(np.flatnonzero(~np.isfinite(m))[0])
        raise FloatingPointError(f"step {t}: every situation gives the data zero likelihood")
    return np.exp(L - m[:, None]), m


def forward_filter(
    loglik: np.ndarray,
    transition: np.ndarray,
    episode_starts: np.ndarray | None = None,
    initial: np.ndarray | None = None,
) -> FilterResult:
    """The forward filter: ``P(s_t | x_1:t)`` for every step of a (T, K) log-likelihood table."""
    L, logA, logpi, starts = _prepare(loglik, transition, episode_starts, initial)
    T, K = L.shape
    A, pi = np.exp(logA), np.exp(logpi)
    lik, m = _scaled_likelihoods(L) if T else (L, np.zeros(0))
    post = np.zeros((T, K))
    pred = np.zeros((T, K))
    evidence = 0.0
    b = pi
    for t in range(T):
        prior = pi if starts[t] else b @ A
        joint = prior * lik[t]
        z = joint.sum()
        if not z > 0.0:
            raise _zero_likelihood(t)
        evidence += math.log(z) + m[t]
        b = joint / z
        pred[t] = prior
        post[t] = b
    ids = post.argmax(axis=1) if T else np.zeros(0, dtype=np.int64)
    mp = post.max(axis=1) if T else np.zeros(0)
    return FilterResult(ids, post, pred, mp, evidence)


def forward_backward(
    loglik: np.ndarray,
    transition: np.ndarray,
    episode_starts: np.ndarray | None = None,
    initial: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Smoothed ``P(s_t | x_1:T)`` (T, K), expected transition counts (K, K) within episodes,
    and log p(x_1:T): the E-step of EM for a switching model (scaled recursions).

    Episodes are independent chains (the belief restarts at each start), so when a stream
    holds many of them the recursions advance all episodes together, one step of each per
    iteration (:func:`_recursions_by_episode`): an EM refit over 20,000 rows of 300-step
    episodes loops 300 times, not 20,000. A few long episodes run step by step."""
    L, logA, logpi, starts = _prepare(loglik, transition, episode_starts, initial)
    T, K = L.shape
    A, pi = np.exp(logA), np.exp(logpi)
    lik, m = _scaled_likelihoods(L)
    first = np.flatnonzero(starts)
    lengths = np.diff(np.r_[first, T])
    batched = None
    if T and BATCH_EPISODES_BELOW * int(lengths.max()) <= T:
        batched = _recursions_by_episode(lik, A, pi, first, lengths)
    # step by step: few long episodes, or a zero likelihood (this pass names its first step)
    alpha, beta, W, c = batched or _recursions_by_step(lik, A, pi, starts)
    evidence = float(np.sum(np.log(c)) + np.sum(m))
    # expected transition counts within episodes: sum_t alpha[t]^T W[t], times A
    inside = ~starts[1:]
    xi = A * (alpha[:-1][inside].T @ W[inside]) if T > 1 else np.zeros((K, K))
    g = alpha * beta
    g /= g.sum(axis=1, keepdims=True)
    return g, xi, evidence


#: The episode-parallel recursions run when the longest episode is at most 1/this of the
#: stream (on average this many episodes advance per iteration).
BATCH_EPISODES_BELOW = 4


def _zero_likelihood(t: int) -> FloatingPointError:
    return FloatingPointError(f"step {t}: the data has zero likelihood under the belief")


def _recursions_by_step(lik: np.ndarray, A: np.ndarray, pi: np.ndarray, starts: np.ndarray):
    """Scaled forward (``alpha``, scales ``c``) and backward (``beta``) recursions, one step
    at a time; ``W[t] = lik[t+1] beta[t+1] / c[t+1]`` inside an episode (zero at its end), so
    that ``beta[t] = A W[t]``."""
    T, K = lik.shape
    alpha = np.empty((T, K))
    c = np.empty(T)
    dot, mul, a = np.dot, np.multiply, pi
    fresh = starts.tolist()
    # the recursions are sequential: per step only the few small operations they need
    for t in range(T):
        lt = lik[t]
        prior = pi if fresh[t] else dot(a, A)
        ct = float(dot(prior, lt))
        if not ct > 0.0:
            raise _zero_likelihood(t)
        a = mul(prior, lt, out=alpha[t])
        a /= ct
        c[t] = ct
    beta = np.ones((T, K))
    W = np.zeros((max(T - 1, 0), K))
    b = beta[T - 1] if T else None
    for t in range(T - 2, -1, -1):
        if fresh[t + 1]:
            b = beta[t]  # ones: an episode ends at t
            continue
        w = mul(lik[t + 1], b, out=W[t])
        w /= c[t + 1]
        b = dot(A, w, out=beta[t])
    return alpha, beta, W, c


def _recursions_by_episode(
    lik: np.ndarray, A: np.ndarray, pi: np.ndarray, first: np.ndarray, lengths: np.ndarray
):
    """The same recursions as :func:`_recursions_by_step`, iteration ``j`` advancing step
    ``j`` of every episode longer than ``j`` at once. Episodes are sorted longest first, so
    the ones still running are a prefix and each iteration is a few (n, K) operations.
    ``None`` when some step has zero likelihood under the belief."""
    T, K = lik.shape
    order = np.argsort(-lengths, kind="stable")
    heads, lens = first[order], lengths[order]
    running = np.searchsorted(-lens, -np.arange(int(lens[0]) + 1), side="left")  # len > j
    alpha = np.empty((T, K))
    c = np.empty(T)
    a = np.broadcast_to(pi, (len(heads), K))
    total = np.add.reduce
    with np.errstate(divide="ignore", invalid="ignore"):  # a zero scale is handled below
        for j in range(int(lens[0])):
            n = running[j]
            rows = heads[:n] + j
            joint = (a[:n] @ A if j else a) * lik[rows]
            ct = total(joint, axis=1)
            a = joint / ct[:, None]
            alpha[rows] = a
            c[rows] = ct
    if not np.all(c > 0.0):
        return None
    beta = np.ones((T, K))
    W = np.zeros((max(T - 1, 0), K))
    At = A.T
    for j in range(int(lens[0]) - 2, -1, -1):
        rows = heads[: running[j + 1]] + j  # episodes with a step j + 1
        nxt = rows + 1
        w = lik[nxt] * beta[nxt] / c[nxt][:, None]
        W[rows] = w
        beta[rows] = w @ At
    return alpha, beta, W, c


class OnlineFilter:
    """The forward filter one step at a time, over a set of situations that may grow.

    ``step(loglik)`` takes the log likelihoods of the current transition under each of the
    ``K`` situations (``K`` may grow between calls: a new situation enters with the mass
    ``new_mass``) and returns ``P(s_t | x_1:t)``. ``reset()`` starts an episode: the belief
    returns to uniform (``initial=None``) or to ``initial``.
    """

    def __init__(self, switch_prob: float, new_mass: float = 0.5):
        self.switch_prob = check_probability(switch_prob, "switch_prob")
        self.new_mass = check_probability(new_mass, "new_mass")
        self.log_belief = np.zeros(0)
        self._fresh = True

    def reset(self) -> None:
        self._fresh = True

    def predict(self, k: int) -> np.ndarray:
        """Log of ``P(s_t | x_1:t-1)`` over ``k`` situations (before seeing step t)."""
        if k < 1:
            raise ValueError("the filter needs at least one situation")
        if self._fresh or self.log_belief.size == 0:
            return np.full(k, -math.log(k))
        b = self.log_belief
        if b.size < k:  # new situations enter with new_mass, shared
            extra = k - b.size
            b = np.concatenate(
                [b + math.log1p(-self.new_mass), np.full(extra, math.log(self.new_mass / extra))]
            )
        elif b.size > k:
            raise ValueError(f"the filter held {b.size} situations, got {k}: they cannot shrink")
        if k == 1:
            return np.zeros(1)
        h = self.switch_prob
        # stay with 1 - h, or switch uniformly to one of the other k - 1
        p = np.exp(b - b.max())
        p /= p.sum()
        moved = (1.0 - h) * p + h * (1.0 - p) / (k - 1)
        with np.errstate(divide="ignore"):
            return np.log(np.maximum(moved, 0.0))

    def step(self, loglik: np.ndarray) -> np.ndarray:
        """Fold in one step's log likelihoods (length K); returns the posterior (length K)."""
        L = np.asarray(loglik, dtype=np.float64).reshape(-1)
        if np.isnan(L).any() or np.isposinf(L).any():
            raise ValueError("loglik has NaN or +inf entries")
        joint = self.predict(L.size) + L
        z = float(logsumexp(joint))
        if not math.isfinite(z):
            joint = self.predict(L.size)  # nothing explains the step: keep the prediction
            z = float(logsumexp(joint))
        self.log_belief = joint - z
        self._fresh = False
        return np.exp(self.log_belief)


def viterbi(
    loglik: np.ndarray,
    transition: np.ndarray,
    episode_starts: np.ndarray | None = None,
    initial: np.ndarray | None = None,
) -> np.ndarray:
    """The most probable state sequence ``argmax P(s_1:T | x_1:T)`` (T,) of a (T, K)
    log-likelihood table. Episodes are independent chains, each starting from ``initial``
    (default uniform), so each is decoded on its own. Ties go to the lower state index."""
    L, logA, logpi, starts = _prepare(loglik, transition, episode_starts, initial)
    T, K = L.shape
    path = np.zeros(T, dtype=np.int64)
    bounds = [*np.flatnonzero(starts), T] if T else [0]
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        back = np.zeros((b - a, K), dtype=np.int64)
        delta = logpi + L[a]
        for t in range(1, b - a):
            scores = delta[:, None] + logA  # (from, to)
            back[t] = np.argmax(scores, axis=0)
            delta = scores[back[t], np.arange(K)] + L[a + t]
        k = int(np.argmax(delta))
        for t in range(b - a - 1, -1, -1):
            path[a + t] = k
            k = int(back[t, k])
    return path
