"""The dynamics identifier's identification: the sticky-HMM forward filter over its entries
plus "unknown", the confirmed-change rule, the answer and symbol of a belief, and the
offline MAP path (Viterbi) of the same chain.

A mixin of :class:`~sa_agents.situation.dynamics_identifier.DynamicsIdentifier`: it reads
the identifier's library, prior, detector and settings, and keeps the belief state.
"""

from __future__ import annotations

import math

import numpy as np

from sa_agents.situation.base import SituationStep
from sa_agents.situation.hmm import episode_starts_of, sticky_transition, viterbi


class FilterMixin:
    """Belief, changepoints, symbols and offline labels of a dynamics identifier."""

    def _entry_summaries(self) -> tuple[np.ndarray, np.ndarray]:
        """(K, q) intercept offsets and (K,) log-MGF scalars of the entries."""
        lib = self.library
        if len(lib) == 0:
            return np.zeros((0, self.n_outputs)), np.zeros(0)
        b = lib.biases()
        q = self.n_outputs
        t = np.full(q, 0.1)
        noise = np.array([e.Psi / max(e.nu - q - 1.0, 1.0) for e in lib.entries])
        return b, b @ t + 0.5 * np.einsum("i,kij,j->k", t, noise, t)

    def _symbol(self, weights: np.ndarray) -> np.ndarray:
        """The symbol of a belief over the entries (length K; may sum to < 1: the rest is
        "unknown", which contributes nothing)."""
        s = self.config.symbol
        K = len(weights)
        if s == "posterior":
            out = np.zeros(self.max_situations)
            out[:K] = weights
            return out
        if s == "onehot":
            out = np.zeros(self.max_situations)
            if K and weights.max() > 0:
                out[int(np.argmax(weights))] = 1.0
            return out
        b, mgf = self._entry_summaries()
        if s == "bias":
            return weights @ b if K else np.zeros(self.n_outputs)
        return np.array([weights @ mgf if K else 0.0])

    def symbol_of(self, situation_id: int) -> np.ndarray:
        """The symbol when the belief is all on ``situation_id`` (-1: none, all zeros)."""
        K = len(self)
        if situation_id < 0:
            return np.zeros(self.symbol_dim)
        if situation_id >= K:
            raise IndexError(f"no situation {situation_id}; the library has {K}")
        w = np.zeros(K)
        w[situation_id] = 1.0
        return self._symbol(w)

    def _filter(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        """Fold ``x`` into the belief over [entries..., unknown]; (posterior, MAP loglik)."""
        lib = self.library
        if lib.generation != self._generation:  # refitted (renumbered): a fresh belief
            self._generation = lib.generation
            self._log_belief, self._map = None, -1
        K = len(lib)
        L = lib.loglik_row(x)
        L[-1] -= self.config.unknown_penalty
        n = K + 1
        if self._log_belief is None or len(self._log_belief) != n:
            prior = np.full(n, 1.0 / n)
        else:
            b = np.exp(self._log_belief - self._log_belief.max())
            b /= b.sum()
            h = 1.0 / self.config.hazard_lambda
            prior = (1.0 - h) * b + h * (1.0 - b) / max(n - 1, 1)
        joint = np.log(np.maximum(prior, 1e-300)) + L
        joint -= joint.max()
        post = np.exp(joint)
        post /= post.sum()
        self._log_belief = np.log(np.maximum(post, 1e-300))
        k = int(np.argmax(post[:K])) if K else -1
        return post, (float(L[k]) if k >= 0 else float("nan"))

    def _filter_only(self, x: np.ndarray) -> SituationStep:
        """The frozen step with filter changepoints: no detector needed (the fast path)."""
        if self.detector._prior_distance(x) > self.detector.gross_sigmas**2:
            return self._answer(self._current_post(), False, None, None)
        t = self._t_ep
        self._t_ep += 1
        post, ll = self._filter(x)
        changepoint, at = self._filter_change(post, t)
        if changepoint:
            self._last_change = at
        self._map = int(np.argmax(post[:-1])) if len(post) > 1 else -1
        return self._answer(post, changepoint, at, None, ll)

    def _filter_change(self, post: np.ndarray, t: int) -> tuple[bool, int | None]:
        """A change: a MAP entry other than the confirmed one has held ``confirm`` steps
        and its posterior is at least ``confirm_prob``; located where it took over."""
        K = len(post) - 1
        if K == 0:
            return False, None
        k = int(np.argmax(post[:K]))
        if self._map < 0:  # the episode's first identification is not a change
            self._cand, self._cand_count, self._confirmed = k, self.config.confirm, k
            return False, None
        if k == self._cand:
            self._cand_count += 1
        else:
            self._cand, self._cand_since, self._cand_count = k, t, 1
        if (
            self._cand != self._confirmed
            and self._cand_count >= self.config.confirm
            and post[k] >= self.config.confirm_prob
        ):
            self._confirmed = self._cand
            return True, self._cand_since
        return False, None

    def _current_post(self) -> np.ndarray | None:
        """The belief a gross outlier answers with (it is not folded in): the last filtered
        one, or, when the library changed since (an entry created or refitted, here or by
        a fork's root), the uniform belief :meth:`_filter` would start the next step from."""
        if self._log_belief is None:
            return None
        lib = self.library  # a DynamicsLibrary: a belief exists only once the prior does
        n = len(lib) + 1
        if lib.generation != self._generation or len(self._log_belief) != n:
            return np.full(n, 1.0 / n)
        b = np.exp(self._log_belief)
        return b / b.sum()

    def _answer(self, post, changepoint, at, created, ll: float = float("nan")) -> SituationStep:
        full = np.zeros(self.posterior_dim)
        if post is None or len(post) == 1:
            sid, prob, w = -1, 0.0, np.zeros(len(self))
            if post is not None:
                full[-1] = 1.0
        else:
            K = len(post) - 1
            full[:K], full[-1] = post[:K], post[K]
            sid = int(np.argmax(post[:K]))
            prob, w = float(post[sid]), post[:K]
        return SituationStep(
            id=sid,
            symbol=self._symbol(w) if len(w) else np.zeros(self.symbol_dim),
            distance=-ll if math.isfinite(ll) else float("inf"),
            changepoint=bool(changepoint),
            changepoint_at=at,
            run_length=self._t_ep - self._last_change,
            created=created,
            posterior=full,
            probability=prob,
        )

    def map_labels(self, X: np.ndarray, episodes: np.ndarray | None = None) -> np.ndarray:
        """The MAP situation of every row of a whole series ``X`` (n, dim): Viterbi over the
        same sticky chain the online filter runs (entries plus "unknown", switch probability
        ``1 / hazard_lambda``, a fresh chain at every episode start; ``keep_belief`` is an
        online option and ignored here). Gross outliers score as uninformative rows, as the
        online filter keeps its belief on them. ``-1`` where "unknown" is the MAP or before
        the prior exists. The library is not changed."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"X must have shape (n, {self.dim}), got {X.shape}")
        if not np.isfinite(X).all():
            raise ValueError("X has NaN or infinite entries")
        starts = episode_starts_of(episodes, len(X))
        if self.prior is None or len(self.library) == 0 or len(X) == 0:
            return np.full(len(X), -1, dtype=np.int64)
        Xs = X[:, self._sel]
        lib = self.library
        L = np.column_stack([lib.loglik(Xs), lib.prior_loglik(Xs)])
        L[:, -1] -= self.config.unknown_penalty
        gross = np.array([self.detector._prior_distance(x) for x in Xs])
        L[gross > self.detector.gross_sigmas**2] = 0.0
        n = L.shape[1]
        path = viterbi(L, sticky_transition(n, 1.0 / self.config.hazard_lambda), starts)
        return np.where(path == n - 1, -1, path)

    def segment(self, X: np.ndarray, episodes: np.ndarray | None = None) -> list[int]:
        """MAP segmentation of a whole series: the rows (not 0, not episode starts) where the
        MAP situation of :meth:`map_labels` changes within an episode."""
        ids = self.map_labels(X, episodes)
        same = np.ones(max(len(ids) - 1, 0), dtype=bool)
        if episodes is not None:
            e = np.asarray(episodes)
            same = e[1:] == e[:-1]
        return [int(t) + 1 for t in np.flatnonzero((ids[1:] != ids[:-1]) & same)]
