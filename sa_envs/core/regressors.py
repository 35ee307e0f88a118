"""Named regressors of a transition: what a platform's situation models may regress on.

A situation model is a conditional model ``p(targets | inputs)``. By default its inputs are
``[f(s_prev), a]``: a forward model of the next state. Some conditions show better through
another conditional, for example the ground robot's surface through the motor effort that
the observed motion needed (an inverse-dynamics model: effort given wheel speeds,
accelerations and attitude). Such inputs are nonlinear functions of the whole transition
``(s_prev, a, s)``, which a platform declares once as :class:`TransitionRegressors`; the
situation featurizer appends them to the regressors of every situation vector, and an
identifier config with ``inputs="regressors"`` regresses on them alone.

Only numpy here (``sa_envs`` never imports ``sa_agents``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TransitionRegressors:
    """``names`` and a batched ``function(s_prev, a, s) -> (n, len(names))`` on (n, ·) rows.

    Call it on single transitions (1-D arrays) or on batches (2-D); the result is finite
    float64, checked.
    """

    names: tuple[str, ...]
    function: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
    doc: str = ""

    def __post_init__(self) -> None:
        names = tuple(self.names)
        if not names or len(set(names)) != len(names):
            raise ValueError(f"regressor names must be non-empty and unique, got {names}")
        object.__setattr__(self, "names", names)

    @property
    def dim(self) -> int:
        return len(self.names)

    def __call__(self, s_prev: np.ndarray, action: np.ndarray, s: np.ndarray) -> np.ndarray:
        single = np.ndim(s) == 1
        rows = [np.atleast_2d(np.asarray(v, dtype=np.float64)) for v in (s_prev, action, s)]
        if not (len(rows[0]) == len(rows[1]) == len(rows[2])):
            raise ValueError(
                f"s_prev, action, s must have as many rows, got {[len(r) for r in rows]}"
            )
        out = np.asarray(self.function(*rows), dtype=np.float64)
        if out.shape != (len(rows[0]), self.dim):
            raise ValueError(
                f"regressors returned shape {out.shape}, expected ({len(rows[0])}, {self.dim})"
            )
        if not np.all(np.isfinite(out)):
            raise ValueError("regressors are not finite (NaN or inf in the transition?)")
        return out[0] if single else out
