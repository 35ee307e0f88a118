"""The dynamics identifier's library growth: closed runs create or refine entries (Bayes
factor against a fresh model), and training vectors are buffered for the EM refits (a
fork's episodes join its root's buffer whole, as episodes of their own).

A mixin of :class:`~sa_agents.situation.dynamics_identifier.DynamicsIdentifier`.
"""

from __future__ import annotations

import numpy as np

from sa_agents.situation.dynamics_library import DynamicsLibrary


class GrowthMixin:
    """Growth of the library from closed runs, and the refit buffer."""

    def _remember(self, x: np.ndarray, episode: int | None = None) -> None:
        if self._root is not None:  # a fork: its episode goes to the shared buffer at its end
            self._pending.append(x)
            return
        self._buffer.append(x)
        self._buffer_episodes.append(self._episode if episode is None else episode)
        self._since_refit += 1
        if len(self._buffer) > self.config.buffer_size:
            del self._buffer[0], self._buffer_episodes[0]

    def _close(self, run: np.ndarray) -> int | None:
        """Grow or refine the library with a closed run (training only)."""
        c = self.config
        if len(run) < c.min_support or not isinstance(self.library, DynamicsLibrary):
            return None
        lib = self.library
        fresh = self.prior.log_marginal_likelihood(run) + c.novelty
        scores = [e.log_marginal_likelihood(run) for e in lib.entries]
        # growth may exceed n_situations between refits (capping it there lowered the tuning
        # seed's NMI on E3 from 0.60 to 0.57): the refit brings the library back to it
        if (not scores or fresh > max(scores)) and len(lib) < self.max_situations:
            return lib.add_run(run)
        if scores:
            lib.merge_run(int(np.argmax(scores)), run)
        return None

    def _absorb(self, rows: list[np.ndarray]) -> None:
        """A fork's finished episode joins the buffer as an episode of its own."""
        if not rows:
            return
        self._foreign += 1
        for x in rows:
            self._buffer.append(x)
            self._buffer_episodes.append(-self._foreign)  # never a neighbour's index
        self._since_refit += len(rows)
        over = len(self._buffer) - self.config.buffer_size
        if over > 0:
            del self._buffer[:over], self._buffer_episodes[:over]
