"""The quadrotor's exploratory policy: attitude and altitude hold with random set-points.

Uniform random body rates crash the drone within ~60 steps; this one stays aloft, so a
stream covers flight under every wind condition.
"""

from __future__ import annotations

import numpy as np

#: Thrust command that holds the crazyflie at altitude in still air (PyFlyt's mode 0), as
#: ``benchmarks/hover_thrust.py`` measures it (bisection over seeds 0-3 of E1's calm air;
#: the seeds' own values spread by ~0.0005).
HOVER_THRUST: float = 0.2997

#: The explorer's feed-forward thrust. Its altitude loop closes the difference to
#: :data:`HOVER_THRUST` (it holds ~0.1 m above its set-point); it stays at the value every
#: recorded quadrotor dataset and result was collected with, so they reproduce exactly.
EXPLORER_THRUST: float = 0.31


class QuadExplorer:
    """Attitude + altitude hold around hover with random, piecewise-constant set-points.

    ``max_tilt`` (rad) bounds the roll / pitch set-points: 0.15 stays near hover; a planner
    flying to gates tilts further, and a model trained only near hover is then used outside
    its data.
    """

    def __init__(self, max_tilt: float = 0.15, hover_thrust: float = EXPLORER_THRUST) -> None:
        self.max_tilt = float(max_tilt)
        self.hover_thrust = float(hover_thrust)
        self.left, self.target = 0, np.zeros(3)

    def reset(self) -> None:
        self.left = 0

    def __call__(self, obs: np.ndarray, info: dict, rng: np.random.Generator) -> np.ndarray:
        wx, wy, wz, roll, pitch, _yaw, _vx, _vy, vz, _x, _y, z = info["state"]
        if self.left <= 0:  # new (roll, pitch, altitude) set-point
            self.target = np.array([*rng.uniform(-1, 1, 2) * self.max_tilt, rng.uniform(0.7, 2.0)])
            self.left = int(rng.integers(10, 40))
        self.left -= 1
        r_t, p_t, z_t = self.target
        rates = np.array([2.0 * (r_t - roll) - 0.3 * wx, 2.0 * (p_t - pitch) - 0.3 * wy, -0.5 * wz])
        thrust = self.hover_thrust + 0.1 * (z_t - z) - 0.1 * vz
        return np.r_[rates + rng.normal(0, 0.5, 3), thrust + rng.normal(0, 0.03)]
