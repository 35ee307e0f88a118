"""Situation vectors from transitions: ``x_t = [f(s_{t-1}); a_{t-1}; f(s_t)]``.

``f`` drops the position entries (dynamics should not depend on where on the map the robot
is) and replaces every angle by its sine and cosine (no wrap-around discontinuity), keeping
the state's order otherwise. For the 12-D ground-robot state and a 2-D action, d = 26; for the
quadrotor with a 4-D action, d = 28.
"""

from __future__ import annotations

import numpy as np

from sa_agents.situation.validation import as_vector
from sa_envs.core.state import StateLayout


class TransitionFeaturizer:
    """Builds situation vectors for states described by a :class:`StateLayout`."""

    def __init__(self, layout: StateLayout, action_dim: int, keep_positions: tuple[str, ...] = ()):
        if int(action_dim) < 0:
            raise ValueError(f"action_dim must be >= 0, got {action_dim}")
        self.layout = layout
        self.action_dim = int(action_dim)
        #: position entries kept anyway: a condition that varies with height (a wind
        #: gradient) needs the height
        self.keep_positions = tuple(keep_positions)
        kept = set(layout.indices(*self.keep_positions))
        if not kept <= set(layout.position):
            raise ValueError(f"keep_positions must name position entries, got {keep_positions}")
        pos = set(layout.position) - kept
        ang = set(layout.angles)
        # output order follows the state order: plain entries as they are, angles as (sin, cos)
        order: list[tuple[str, int]] = []
        for i in range(layout.size):
            if i in ang:
                order.append(("angle", i))
            elif i not in pos:
                order.append(("plain", i))
        self._order = order
        self.state_feature_dim = sum(2 if k == "angle" else 1 for k, _ in order)
        names: list[str] = []
        # precomputed gathers (the hot path has no Python loop): f(s)[plain_dst] =
        # s[plain_src], f(s)[sin_dst] = sin(s[angle_src]), f(s)[cos_dst] = cos(s[angle_src])
        plain_src, plain_dst, angle_src, sin_dst = [], [], [], []
        for kind, i in order:
            n = layout.names[i]
            if kind == "angle":
                angle_src.append(i)
                sin_dst.append(len(names))
                names += [f"sin_{n}", f"cos_{n}"]
            else:
                plain_src.append(i)
                plain_dst.append(len(names))
                names.append(n)
        self.state_feature_names = tuple(names)
        self._plain_src = np.array(plain_src, dtype=np.intp)
        self._plain_dst = np.array(plain_dst, dtype=np.intp)
        self._angle_src = np.array(angle_src, dtype=np.intp)
        self._sin_dst = np.array(sin_dst, dtype=np.intp)
        self._cos_dst = self._sin_dst + 1
        self._size = int(layout.size)

    @property
    def dim(self) -> int:
        return 2 * self.state_feature_dim + self.action_dim

    @property
    def input_dim(self) -> int:
        """Entries of ``x`` before ``f(s_t)``: the regressors of the conditional detector."""
        return self.state_feature_dim + self.action_dim

    @property
    def names(self) -> tuple[str, ...]:
        prev = tuple(f"{n}_prev" for n in self.state_feature_names)
        act = tuple(f"a{i}" for i in range(self.action_dim))
        return prev + act + self.state_feature_names

    def dynamics_selection(self, targets: tuple[str, ...] | list[str] | None = None) -> list[int]:
        """Column indices of ``x`` that keep every regressor and only the named targets of
        ``f(s)`` (names from :attr:`state_feature_names`; None: all of them)."""
        names = self.state_feature_names if targets is None else tuple(targets)
        ni = self.input_dim
        try:
            outputs = [ni + self.state_feature_names.index(n) for n in names]
        except ValueError:
            raise KeyError(
                f"targets {list(names)} not all in the state features {self.state_feature_names}"
            ) from None
        return list(range(ni)) + outputs

    def previous_columns(self, targets: tuple[str, ...] | list[str] | None = None) -> list[int]:
        """For each named target of ``f(s)``, the column of ``x`` holding its previous value
        (in ``f(s_prev)``): ``x[:, dynamics_selection(t)][:, n_inputs:] - x[:, previous]`` is the
        state change."""
        names = self.state_feature_names if targets is None else tuple(targets)
        return [self.state_feature_names.index(n) for n in names]

    def state_features(self, s: np.ndarray) -> np.ndarray:
        """``f(s)``: positions dropped, angles as (sin, cos)."""
        return self._features(self.layout.check(s))

    def _features(self, s: np.ndarray) -> np.ndarray:
        """``f(s)`` of a state already checked (float64, right shape, finite)."""
        out = np.empty(self.state_feature_dim)
        out[self._plain_dst] = s[self._plain_src]
        ang = s[self._angle_src]
        out[self._sin_dst] = np.sin(ang)
        out[self._cos_dst] = np.cos(ang)
        return out

    def assemble(self, f_prev: np.ndarray, action: np.ndarray, f_s: np.ndarray) -> np.ndarray:
        """``[f_prev; action; f_s]`` from features already computed (``f_prev``, ``f_s`` from
        :meth:`state_features`) and an action already checked (float64, length
        ``action_dim``, finite): what :meth:`__call__` returns, without re-checking."""
        n, k = self.state_feature_dim, self.action_dim
        x = np.empty(2 * n + k)
        x[:n] = f_prev
        x[n : n + k] = action
        x[n + k :] = f_s
        return x

    def assemble_transition(
        self, f_prev: np.ndarray, action: np.ndarray, f_s: np.ndarray, s_prev, s
    ) -> np.ndarray:
        """:meth:`assemble`; the raw states (checked) are for featurizers that need them
        (:class:`~sa_agents.situation.regressor_features.RegressorFeaturizer`)."""
        return self.assemble(f_prev, action, f_s)

    def __call__(self, s_prev: np.ndarray, action: np.ndarray, s: np.ndarray) -> np.ndarray:
        a = as_vector(np.asarray(action, dtype=np.float64).reshape(-1), "action", self.action_dim)
        return self.assemble(self.state_features(s_prev), a, self.state_features(s))
