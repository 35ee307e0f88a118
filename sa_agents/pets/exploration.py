"""Exploratory data-collection policies for :func:`~sa_agents.pets.buffer.collect`.

Uniform random actions are a poor way to see a platform's dynamics: they crash the
quadrotor within ~60 steps and make the ground robot jitter in place. These hold
piecewise-constant commands instead, so held-out streams cover the states a planner visits.
Each is ``policy(obs, info, rng) -> action`` with a ``reset()`` called at episode start.
"""

from __future__ import annotations

import numpy as np

from sa_envs.quadx.measure import HOVER_THRUST


class QuadExplorer:
    """Attitude + altitude hold around hover with random, piecewise-constant set-points.

    ``max_tilt`` (rad) bounds the roll / pitch set-points: 0.15 stays near hover; a planner
    flying to gates tilts further, and a model trained only near hover is then used outside
    its data.
    """

    def __init__(self, max_tilt: float = 0.15) -> None:
        self.max_tilt = float(max_tilt)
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
        thrust = HOVER_THRUST + 0.1 * (z_t - z) - 0.1 * vz
        return np.r_[rates + rng.normal(0, 0.5, 3), thrust + rng.normal(0, 0.03)]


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


def explorer_for(env_id: str) -> QuadExplorer | GroundExplorer:
    """The exploratory policy for an ``sa_envs`` ID (quadrotor or ground/boat)."""
    return QuadExplorer() if "QuadX" in env_id else GroundExplorer()
