"""The exploratory policy of wheeled and floating platforms commanded by ``[v, omega]``.

Uniform random actions make the ground robot jitter in place; holding piecewise-constant
commands instead lets held-out streams cover the states a planner visits.
"""

from __future__ import annotations

import numpy as np


class GroundExplorer:
    """Piecewise-constant random (v, omega), mostly forward, held 5-30 steps."""

    def __init__(self) -> None:
        self.left, self.cmd = 0, np.zeros(2)

    def reset(self) -> None:
        self.left = 0

    def __call__(self, obs: np.ndarray, info: dict, rng: np.random.Generator) -> np.ndarray:
        if self.left <= 0:
            v = rng.uniform(0.2, 1.0) if rng.random() < 0.85 else rng.uniform(-1.0, 0.0)
            self.cmd = np.array([v, rng.uniform(-np.pi / 2, np.pi / 2)])
            self.left = int(rng.integers(5, 30))
        self.left -= 1
        return self.cmd.copy()
