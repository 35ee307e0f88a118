"""Situation vectors with a platform's extra regressors, and the featurizer of a platform.

``x_t = [f(s_{t-1}); a_{t-1}; r(s_{t-1}, a_{t-1}, s_t); f(s_t)]``: the
:class:`~sa_agents.situation.features.TransitionFeaturizer` vector with the platform's
:class:`~sa_envs.core.regressors.TransitionRegressors` ``r`` inserted before ``f(s_t)``, so
they count among the regressors (``input_dim``) and every column index of ``f(s_t)``
(``dynamics_selection``) moves with them. The ground robot's ``r`` are the inverse-dynamics
terms its surface models predict the motor effort from (:mod:`sa_envs.ugv.regressors`).

:func:`featurizer_for` is the one place that decides which featurizer a platform gets:
with regressors where the platform declares them, the plain one otherwise.
"""

from __future__ import annotations

import numpy as np

from sa_agents.situation.features import TransitionFeaturizer
from sa_agents.situation.validation import as_vector
from sa_envs.core.regressors import TransitionRegressors


class RegressorFeaturizer:
    """A :class:`TransitionFeaturizer` ``base`` plus ``regressors`` (see the module doc).

    Has the base's interface (``dim``, ``input_dim``, ``names``, ``state_feature_names``,
    ``dynamics_selection``, ``previous_columns``, ``state_features``, call), with the
    regressor columns at :attr:`regressor_columns`.
    """

    def __init__(self, base: TransitionFeaturizer, regressors: TransitionRegressors):
        if not isinstance(base, TransitionFeaturizer):
            raise TypeError(f"base must be a TransitionFeaturizer, got {type(base).__name__}")
        if not isinstance(regressors, TransitionRegressors):
            got = type(regressors).__name__
            raise TypeError(f"regressors must be TransitionRegressors, got {got}")
        self.base, self.regressors = base, regressors
        self.layout, self.action_dim = base.layout, base.action_dim
        self.state_feature_dim = base.state_feature_dim
        self.state_feature_names = base.state_feature_names

    @property
    def input_dim(self) -> int:
        return self.base.input_dim + self.regressors.dim

    @property
    def dim(self) -> int:
        return self.input_dim + self.state_feature_dim

    @property
    def regressor_columns(self) -> list[int]:
        """Columns of ``x`` holding ``r(s_prev, a, s)``."""
        return list(range(self.base.input_dim, self.input_dim))

    @property
    def names(self) -> tuple[str, ...]:
        b = self.base.names
        ni = self.base.input_dim
        return b[:ni] + self.regressors.names + b[ni:]

    def dynamics_selection(self, targets: tuple[str, ...] | list[str] | None = None) -> list[int]:
        """Every regressor column (state, action and extra) and the named targets of ``f(s)``."""
        shift = self.regressors.dim
        sel = self.base.dynamics_selection(targets)
        ni = self.base.input_dim
        return list(range(self.input_dim)) + [c + shift for c in sel[ni:]]

    def previous_columns(self, targets: tuple[str, ...] | list[str] | None = None) -> list[int]:
        """As the base's: the previous values sit in ``f(s_prev)``, before the regressors."""
        return self.base.previous_columns(targets)

    def state_features(self, s: np.ndarray) -> np.ndarray:
        return self.base.state_features(s)

    def _features(self, s: np.ndarray) -> np.ndarray:
        """``f(s)`` of a state already checked (the base's)."""
        return self.base._features(s)

    def assemble_transition(
        self, f_prev: np.ndarray, action: np.ndarray, f_s: np.ndarray, s_prev, s
    ) -> np.ndarray:
        """What :meth:`__call__` returns, from features already computed and states and an
        action already checked (the tracker's hot path: each state featurized once)."""
        ni = self.base.input_dim
        x = self.base.assemble(f_prev, action, f_s)
        return np.concatenate([x[:ni], self.regressors(s_prev, action, s), x[ni:]])

    def __call__(self, s_prev: np.ndarray, action: np.ndarray, s: np.ndarray) -> np.ndarray:
        a = as_vector(np.asarray(action, dtype=np.float64).reshape(-1), "action", self.action_dim)
        sp, sn = self.layout.check(s_prev), self.layout.check(s)  # each state checked once
        return self.assemble_transition(self._features(sp), a, self._features(sn), sp, sn)


Featurizer = TransitionFeaturizer | RegressorFeaturizer
