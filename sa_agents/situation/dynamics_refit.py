"""The dynamics identifier's EM refit: a sticky switching linear regression over the
buffered training vectors, started from the current entries' smoothed labels and from
k-means restarts, then regimes the filter cannot tell apart merged.

A mixin of :class:`~sa_agents.situation.dynamics_identifier.DynamicsIdentifier`.
"""

from __future__ import annotations

import numpy as np

from sa_agents.situation.hmm import forward_backward, sticky_transition
from sa_agents.situation.switching_em import (
    SwitchingFit,
    fit_switching_regression,
    smoothed_residual_labels,
)


def regime_separation(loglik: np.ndarray, responsibilities: np.ndarray) -> np.ndarray:
    """(K, K) separation of regimes: ``min(D[i, j], D[j, i])`` where ``D[i, j]`` is the mean,
    over the rows of regime ``i`` (weighted by its responsibilities), of the log-likelihood
    ratio ``L_i - L_j`` (an empirical KL divergence); the diagonal is ``+inf``."""
    L = np.asarray(loglik, dtype=np.float64)
    g = np.asarray(responsibilities, dtype=np.float64)
    if L.ndim != 2 or L.shape != g.shape:
        raise ValueError(f"loglik {L.shape} and responsibilities {g.shape} must be equal (n, K)")
    w = g / np.maximum(g.sum(axis=0), 1e-12)
    own = np.sum(w * L, axis=0)  # (K,) mean of L_i over regime i's rows
    D = own[:, None] - w.T @ L  # D[i, j] = sum_t w_ti (L_ti - L_tj)
    S = np.minimum(D, D.T)
    np.fill_diagonal(S, np.inf)
    return S


class RefitMixin:
    """EM refits of the entries (training only, at episode ends when due)."""

    def refit(self) -> None:
        """EM over the buffered training vectors (see the module docstring)."""
        c = self.config
        X = np.array(self._buffer)
        ep = np.array(self._buffer_episodes)
        K = c.n_situations or int(np.clip(len(self.library), 2, self.max_situations))
        inits: list[np.ndarray | None] = []
        if len(self.library) >= 1:
            L = self.library.loglik(X)
            starts = np.r_[True, ep[1:] != ep[:-1]]
            g, _, _ = forward_backward(
                L, sticky_transition(L.shape[1], 1.0 / c.hazard_lambda), starts
            )
            labels = g.argmax(axis=1)
            if len(np.unique(labels)) >= K:
                inits.append(labels)
        windows = c.em_windows
        n_restarts = max(c.em_restarts, 0 if inits else 1)
        for r in range(len(inits), len(inits) + n_restarts):  # seeds as before em_windows
            w = windows[r % len(windows)]
            inits.append(smoothed_residual_labels(X, self.n_inputs, K, ep, w, c.seed + r))
        best = None
        for init in inits:
            fit = self._em(X, ep, K, init)
            if best is None or fit.log_likelihood > best.log_likelihood:
                best = fit
        best = self._merge_close(X, ep, best)
        keep = best.responsibilities.sum(axis=0) >= c.min_support
        entries = [e for e, k in zip(best.library.entries, keep, strict=True) if k]
        supports = [s for s, k in zip(best.library.supports, keep, strict=True) if k]
        if entries:
            self.library.set_entries(entries, supports)
        self._since_refit = 0
        self._log_belief = None

    def _em(self, X: np.ndarray, ep: np.ndarray, K: int, init: np.ndarray) -> SwitchingFit:
        c = self.config
        return fit_switching_regression(
            X, self.n_inputs, K, episodes=ep, init_labels=init, tied_slopes=c.tied_slopes,
            switch_prob=1.0 / c.hazard_lambda, stickiness=c.stickiness, prior=self.prior,
            seed=c.seed,
        )  # fmt: skip

    def _merge_close(self, X: np.ndarray, ep: np.ndarray, fit: SwitchingFit) -> SwitchingFit:
        """Merge regimes the filter cannot tell apart, then refit with one fewer.

        The separation of two regimes is the smaller of the two directed mean log-likelihood
        ratios (:func:`regime_separation`): nats per step by which each one's own rows
        prefer it. Below ``merge_below`` the pair is one situation for the filter: a switch
        between them shows up as MAP flicker and false changepoints, not as identification.
        """
        c = self.config
        while c.merge_below > 0 and len(fit.library) > 1:
            S = regime_separation(fit.library.loglik(X), fit.responsibilities)
            i, j = np.unravel_index(np.argmin(S), S.shape)
            if S[i, j] >= c.merge_below:
                break
            labels = fit.labels.copy()
            labels[labels == max(i, j)] = min(i, j)
            labels = np.unique(labels, return_inverse=True)[1]
            fit = self._em(X, ep, len(fit.library) - 1, labels)
        return fit
