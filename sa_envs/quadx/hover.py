"""How well a constant thrust holds the quadrotor's altitude, and the thrust that does.

The env's start is not at rest (the drone leaves its settle steps falling at ~0.8 m/s,
under 1 m up), so a constant thrust from there measures the fall, not the hover. Here a
vertical-velocity loop around the thrust first stops the fall (``settle`` steps), then the
thrust is held alone (``hold`` steps) and the change of altitude and vertical velocity
over the hold is what it does to a drone at rest. Calm air (the ``"nominal"`` condition,
no switches); PyFlyt's motors carry 2 % seeded noise, so a few seeds are averaged.

:data:`~sa_envs.quadx.explorer.HOVER_THRUST` is :func:`bisect_hover_thrust`'s result.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import gymnasium as gym
import numpy as np

_I_VZ, _I_Z = 8, 11  # QUADX_STATE_LAYOUT's vz and z
_SETTLE_GAIN = 0.05  # thrust per m/s of vertical velocity while settling (~0.3 s)


class Drift(NamedTuple):
    """Over the hold: the change of altitude (m) and of vertical velocity (m/s), the
    largest distance from the hold's starting altitude (m), and whether it ended early
    (down on the floor or out of the course)."""

    dz: float
    dvz: float
    max_dev: float
    ended: bool


def calm_env(scenario: str = "E1") -> gym.Env:
    """A gates env whose wind never switches (reset it with the nominal condition)."""
    return gym.make(f"sa_envs/QuadX-GatesWind-{scenario}-v0", switch_interval=(10**6, 10**6))


def hover_drift(env: gym.Env, thrust: float, seed: int, settle: int = 80, hold: int = 120) -> Drift:
    """Stop the start's fall, then hold ``thrust`` (rates 0) for ``hold`` steps."""
    _, info = env.reset(seed=seed, options={"condition": "nominal"})
    z0 = v0 = 0.0
    zs: list[float] = []
    for k in range(settle + hold):
        vz, z = float(info["state"][_I_VZ]), float(info["state"][_I_Z])
        if k == settle:
            z0, v0 = z, vz
        if k >= settle:
            zs.append(z)
        command = thrust - _SETTLE_GAIN * vz if k < settle else thrust
        _, _, terminated, truncated, info = env.step(np.array([0.0, 0.0, 0.0, command]))
        if terminated or truncated:  # the floor, or out of the course: which way it went
            way = np.inf if float(info["state"][_I_Z]) > max(z0, 0.5) else -np.inf
            return Drift(way, way, np.inf, True)
    zs.append(float(info["state"][_I_Z]))
    dev = float(np.max(np.abs(np.asarray(zs) - z0)))
    return Drift(zs[-1] - z0, float(info["state"][_I_VZ]) - v0, dev, False)


def bisect_hover_thrust(
    env: gym.Env,
    low: float = 0.28,
    high: float = 0.32,
    iterations: int = 12,
    seeds: Sequence[int] = (0, 1, 2, 3),
) -> float:
    """The thrust whose hold leaves the vertical velocity unchanged, on average over
    ``seeds`` (bisection on the mean ``dvz``; an early end counts as the way it went)."""
    if not 0.0 < low < high:
        raise ValueError(f"need 0 < low < high, got {low}, {high}")
    for _ in range(int(iterations)):
        mid = 0.5 * (low + high)
        if np.mean([hover_drift(env, mid, s).dvz for s in seeds]) > 0.0:
            high = mid
        else:
            low = mid
    return 0.5 * (low + high)
