"""Unsupervised situations: EM for a sticky switching linear regression.

The transitions ``y_t | z_t`` follow one of ``K`` linear-Gaussian dynamics, and which one is a
sticky Markov chain. EM alternates a forward-backward E-step (:func:`.hmm.forward_backward`)
with a weighted least-squares M-step. With ``tied_slopes`` (default) the regimes share the
slopes and differ by their intercept and noise covariance: a hidden force (wind, current)
adds to the state change without changing how the robot responds to its own state and
commands, and ``K`` intercepts are far easier to estimate from short, mixed runs than ``K``
full slope matrices. Initialization: k-means on the pooled model's residuals smoothed over a
few steps within episodes (a situation is a persistent offset; one step's residual is mostly
noise). The result is a :class:`~.dynamics_library.DynamicsLibrary`, the same kind of entry
the oracle fits on labels, so the same filter runs over both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.cluster.vq import kmeans2

from sa_agents.situation.dynamics_library import DynamicsLibrary
from sa_agents.situation.hmm import episode_starts_of, forward_backward, sticky_transition
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.validation import as_matrix


@dataclass(frozen=True)
class SwitchingFit:
    """An EM fit: the entries, the learned transition matrix, the smoothed responsibilities
    of the training rows, the log likelihood, and BIC (lower is better)."""

    library: DynamicsLibrary
    transition: np.ndarray
    responsibilities: np.ndarray
    log_likelihood: float
    bic: float
    iterations: int

    @property
    def labels(self) -> np.ndarray:
        return self.responsibilities.argmax(axis=1)

    @property
    def switch_prob(self) -> float:
        """Mean probability of leaving a regime, weighted by how often each is visited."""
        occ = self.responsibilities.sum(axis=0)
        stay = np.diag(self.transition)
        return float(np.clip(np.sum(occ * (1.0 - stay)) / max(occ.sum(), 1e-12), 1e-4, 0.5))


def _design(X: np.ndarray, n_inputs: int) -> tuple[np.ndarray, np.ndarray]:
    return np.hstack([X[:, :n_inputs], np.ones((len(X), 1))]), X[:, n_inputs:]


def smoothed_residual_labels(
    X: np.ndarray,
    n_inputs: int,
    n_regimes: int,
    episodes: np.ndarray | None = None,
    window: int = 7,
    seed: int = 0,
) -> np.ndarray:
    """Initial labels: k-means of the pooled least-squares residuals, standardized and
    averaged over a centred window of ``window`` steps within each episode."""
    Z, Y = _design(X, n_inputs)
    G = Z.T @ Z + 1e-6 * len(Z) * np.eye(Z.shape[1])
    R = Y - Z @ np.linalg.solve(G, Z.T @ Y)
    R = R / np.maximum(R.std(axis=0), 1e-12)
    ep = np.zeros(len(X), dtype=np.int64) if episodes is None else np.asarray(episodes)
    S = np.zeros_like(R)
    half = max(int(window) // 2, 0)
    for e in np.unique(ep):
        idx = np.flatnonzero(ep == e)
        c = np.vstack([np.zeros((1, R.shape[1])), np.cumsum(R[idx], axis=0)])
        lo = np.clip(np.arange(len(idx)) - half, 0, len(idx))
        hi = np.clip(np.arange(len(idx)) + half + 1, 0, len(idx))
        S[idx] = (c[hi] - c[lo]) / (hi - lo)[:, None]
    rng = np.random.default_rng(seed)
    _, labels = kmeans2(S, int(n_regimes), minit="++", seed=rng)
    return labels.astype(np.int64)


def _m_step(Z, Y, gamma, tied, ridge, prior_scatter, prior_n, free=()):
    """Coefficients (K, p, q) and noise covariances (K, q, q) maximizing the expected
    complete-data likelihood (up to the small ridge and covariance prior)."""
    n, p = Z.shape
    K, q = gamma.shape[1], Y.shape[1]
    nk = gamma.sum(axis=0) + 1e-12
    if tied:
        # design [z, e_k * u] for slopes shared by all regimes and, per regime, an intercept
        # and the slopes of the ``free`` inputs u (expected sufficient statistics)
        free = [int(i) for i in free]
        ps = Z.shape[1] - 1
        Zs = Z[:, :-1]
        U = Z[:, free + [ps]]  # per-regime columns: the free inputs and the constant
        m = U.shape[1]
        blocks = [Zs] + [U * gamma[:, k : k + 1] for k in range(K)]
        D = np.hstack(blocks)
        # E[D^T D]: the per-regime blocks never overlap (one regime per row)
        G = np.zeros((ps + K * m, ps + K * m))
        G[:ps, :ps] = Zs.T @ Zs
        for k in range(K):
            sl = slice(ps + k * m, ps + (k + 1) * m)
            G[:ps, sl] = Zs.T @ (U * gamma[:, k : k + 1])
            G[sl, :ps] = G[:ps, sl].T
            G[sl, sl] = (U * gamma[:, k : k + 1]).T @ U
        rhs = D.T @ Y
        reg = ridge * max(float(np.mean(np.diag(G[:ps, :ps]))), 1e-12)
        G += reg * np.eye(len(G))
        theta = np.linalg.solve(G, rhs)
        coefs = np.zeros((K, p, q))
        for k in range(K):
            coefs[k, :ps] = theta[:ps]
            tk = theta[ps + k * m : ps + (k + 1) * m]
            coefs[k, free] += tk[:-1]
            coefs[k, ps] = tk[-1]
    else:
        coefs = np.zeros((K, p, q))
        for k in range(K):
            Gk = (Z * gamma[:, k : k + 1]).T @ Z
            reg = ridge * max(float(np.mean(np.diag(Gk))), 1e-12)
            coefs[k] = np.linalg.solve(Gk + reg * np.eye(p), (Z * gamma[:, k : k + 1]).T @ Y)
    covs = np.zeros((K, q, q))
    for k in range(K):
        R = Y - Z @ coefs[k]
        S = (R * gamma[:, k : k + 1]).T @ R + prior_scatter
        covs[k] = 0.5 * (S + S.T) / (nk[k] + prior_n)
    return coefs, covs


def _gaussian_loglik(Z, Y, coefs, covs) -> np.ndarray:
    """(n, K) Gaussian one-step log densities of every row under every regime."""
    n, q = Y.shape
    out = np.zeros((n, len(coefs)))
    for k in range(len(coefs)):
        L = np.linalg.cholesky(covs[k])
        U = np.linalg.solve(L, (Y - Z @ coefs[k]).T)
        out[:, k] = (
            -0.5 * np.sum(U * U, axis=0)
            - np.log(np.diag(L)).sum()
            - 0.5 * q * math.log(2 * math.pi)
        )
    return out


def fit_switching_regression(
    X: np.ndarray,
    n_inputs: int,
    n_regimes: int,
    episodes: np.ndarray | None = None,
    init_labels: np.ndarray | None = None,
    tied_slopes: bool = True,
    switch_prob: float = 0.03,
    stickiness: float = 100.0,
    iterations: int = 30,
    tol: float = 1e-4,
    ridge: float = 1e-3,
    prior: MatrixNormalInverseWishart | None = None,
    free_inputs: tuple[int, ...] = (),
    seed: int = 0,
) -> SwitchingFit:
    """EM for ``n_regimes`` sticky linear-Gaussian dynamics on rows ``X`` (n, n_inputs + q).

    ``stickiness``: pseudo-counts of self-transitions per regime in the Dirichlet prior of
    the transition matrix (the initial matrix stays with ``1 - switch_prob``); the prior
    keeps EM from explaining noise by fast switching. ``prior`` (default: from the data)
    also regularizes each regime's covariance with its expected noise covariance, worth
    ``2 q`` rows, so a regime that loses most of its rows stays proper.
    """
    X = as_matrix(X, None, "X")
    K = int(n_regimes)
    if K < 1:
        raise ValueError(f"n_regimes must be >= 1, got {n_regimes}")
    Z, Y = _design(X, int(n_inputs))
    n, q = Y.shape
    if prior is None:
        prior = MatrixNormalInverseWishart.from_data(X, n_inputs, strength=1.0)
    if not prior.nu > q + 1:
        raise ValueError(
            f"prior.nu must exceed q + 1 = {q + 1} (its E[Sigma] is the noise prior), "
            f"got {prior.nu}"
        )
    noise0 = prior.Psi / (prior.nu - q - 1.0)
    prior_n = 2.0 * q
    prior_scatter = prior_n * noise0
    starts = episode_starts_of(episodes, n)
    if init_labels is None:
        init_labels = smoothed_residual_labels(X, n_inputs, K, episodes, seed=seed)
    gamma = np.zeros((n, K))
    gamma[np.arange(n), np.asarray(init_labels) % K] = 1.0
    gamma = 0.98 * gamma + 0.02 / K
    A = sticky_transition(K, switch_prob)
    pi = np.full(K, 1.0 / K)
    prev_ll, ll, done = -np.inf, -np.inf, 0
    for it in range(1, int(iterations) + 1):
        done = it
        coefs, covs = _m_step(Z, Y, gamma, tied_slopes, ridge, prior_scatter, prior_n, free_inputs)
        L = _gaussian_loglik(Z, Y, coefs, covs)
        gamma, xi, ll = forward_backward(L, A, starts, pi)
        counts = xi + stickiness * np.eye(K) + 1.0
        A = counts / counts.sum(axis=1, keepdims=True)
        first = gamma[starts if starts is not None else np.r_[True, np.zeros(n - 1, bool)]]
        pi = (first.sum(axis=0) + 1.0) / (first.sum() + K)
        if abs(ll - prev_ll) < tol * abs(ll):
            break
        prev_ll = ll
    coefs, covs = _m_step(Z, Y, gamma, tied_slopes, ridge, prior_scatter, prior_n, free_inputs)
    lib = DynamicsLibrary(prior)
    lib.set_entries(
        [_entry(prior, Z, gamma[:, k], coefs[k], covs[k]) for k in range(K)],
        list(gamma.sum(axis=0)),
    )
    free_n = len(tuple(free_inputs))
    slopes = (Z.shape[1] - 1 + (K - 1) * free_n) * q if tied_slopes else K * (Z.shape[1] - 1) * q
    n_params = slopes + K * q + K * q * (q + 1) / 2 + K * (K - 1) + (K - 1)
    return SwitchingFit(lib, A, gamma, float(ll), float(-2 * ll + n_params * math.log(n)), done)


def _entry(prior, Z, w, coef, cov) -> MatrixNormalInverseWishart:
    """An MNIW entry whose predictive is centred on the EM coefficients: coefficient
    uncertainty from the regime's weighted design, noise scale from its covariance."""
    nk = float(w.sum())
    V = np.linalg.inv(np.linalg.inv(prior.V) + (Z * w[:, None]).T @ Z)
    nu = prior.nu + nk
    q = cov.shape[0]
    return MatrixNormalInverseWishart(
        coef, 0.5 * (V + V.T), nu, cov * (nu - q - 1.0), prior.n_inputs
    )


def select_regimes(
    X: np.ndarray,
    n_inputs: int,
    candidates: tuple[int, ...] = (1, 2, 3, 4, 5, 6),
    episodes: np.ndarray | None = None,
    restarts: int = 2,
    seed: int = 0,
    **kw,
) -> SwitchingFit:
    """The fit of lowest BIC over ``candidates`` numbers of regimes (best of ``restarts``
    k-means initializations each)."""
    best = None
    for K in candidates:
        for r in range(int(restarts) if K > 1 else 1):
            fit = fit_switching_regression(
                X, n_inputs, K, episodes=episodes, seed=seed + 1000 * r + K, **kw
            )
            if best is None or fit.bic < best.bic:
                best = fit
    assert best is not None
    return best
