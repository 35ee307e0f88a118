"""Measure how much each wind condition changes the quadrotor's transitions.

The statistic is the per-step world-frame acceleration of the drone under one fixed,
hover-ish action (zero body rates, near-hover thrust), with the condition held for the whole
episode. From the same seeds, the motor noise and gates are identical across conditions, so
the difference of the mean acceleration to the nominal condition is the wind's effect; it is
compared with the step-to-step spread of the nominal acceleration (the noise a detector has
to see through). ``examples/measure_quadx_wind.py`` prints this for every scenario.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sa_envs.quadx.env import QuadXGatesWindEnv
from sa_envs.quadx.explorer import HOVER_THRUST


@dataclass(frozen=True)
class ConditionEffect:
    """Mean per-step acceleration under one condition and its distance to nominal."""

    scenario: str
    drag_scale: float
    condition: str
    mean_acc: np.ndarray  # (3,) world frame [m/s^2]
    delta_norm: float  # |mean_acc - nominal mean_acc| [m/s^2]
    noise: float  # RMS step-to-step std of the nominal acceleration [m/s^2]

    @property
    def separation(self) -> float:
        """``delta_norm / noise``: how many noise-widths the condition moves the mean."""
        return self.delta_norm / self.noise if self.noise > 0 else float("inf")


def step_accelerations(
    env: QuadXGatesWindEnv, condition: int, seed: int, steps: int, thrust: float = HOVER_THRUST
) -> np.ndarray:
    """World-frame accelerations ``(steps - 1, 3)`` from second differences of position."""
    _, info = env.reset(seed=seed, options={"condition": condition})
    action = np.array([0.0, 0.0, 0.0, thrust], dtype=np.float32)
    positions = [info["state"][9:12]]
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(action)
        positions.append(info["state"][9:12])
        if terminated or truncated:
            break
    dt = env.env_step_ratio / 120.0  # PyFlyt runs its control loop at 120 Hz
    vel = np.diff(np.asarray(positions), axis=0) / dt
    return np.diff(vel, axis=0) / dt


def measure_scenario(
    scenario: str,
    drag_scale: float,
    seeds: range | list[int] = range(5),
    steps: int = 40,
    thrust: float = HOVER_THRUST,
) -> list[ConditionEffect]:
    """Hold each condition for ``steps`` agent steps from each seed; one row per condition."""
    env = QuadXGatesWindEnv(scenario, drag_scale=drag_scale, switch_interval=(10**6, 10**6))
    try:
        accs = [
            np.concatenate([step_accelerations(env, c, s, steps, thrust) for s in seeds])
            for c in range(len(env.conditions))
        ]
    finally:
        env.close()
    nominal = accs[0]
    noise = float(np.sqrt(np.mean(nominal.var(axis=0))))
    rows = []
    for name, acc in zip(env.conditions.names, accs, strict=True):
        mean = acc.mean(axis=0)
        delta = float(np.linalg.norm(mean - nominal.mean(axis=0)))
        rows.append(ConditionEffect(scenario, drag_scale, name, mean, delta, noise))
    return rows
