"""How well a constant thrust holds the quadrotor's altitude, and the thrust that does.

The env's start is not at rest (the drone leaves its settle steps falling at ~0.8 m/s,
under 1 m up), so a constant thrust from there measures the fall, not the hover. Here a
vertical-velocity loop around the thrust first stops the fall (``settle`` steps), then the
thrust is held alone (``hold`` steps) and the change of altitude and vertical velocity
over the hold is what it does to a drone at rest. Calm air (the ``"nominal"`` condition,
no switches); PyFlyt's motors carry 2 % seeded noise, so a few seeds are averaged.

:data:`~sa_envs.quadx.explorer.HOVER_THRUST` is :func:`bisect_hover_thrust`'s result::

    python benchmarks/hover_thrust.py --out results/hover-thrust
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.util import write_json_atomic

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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--iterations", type=int, default=12)
    ap.add_argument("--low", type=float, default=0.28)
    ap.add_argument("--high", type=float, default=0.32)
    ap.add_argument("--out", type=Path, help="folder for hover.json (default: print only)")
    args = ap.parse_args(argv)
    env = calm_env("E1")
    try:
        thrust = bisect_hover_thrust(env, args.low, args.high, args.iterations, args.seeds)
        drifts = {t: [hover_drift(env, t, s)._asdict() for s in args.seeds]
                  for t in (round(thrust, 4), 0.31)}  # fmt: skip
    finally:
        env.close()
    print(f"hover thrust {thrust:.5f} (seeds {args.seeds})")
    for t, rows in drifts.items():
        print(f"  {t}: mean dz {np.mean([r['dz'] for r in rows]):+.3f} m over the hold, "
              f"mean dvz {np.mean([r['dvz'] for r in rows]):+.4f} m/s")  # fmt: skip
    if args.out is not None:
        out = {
            "thrust": thrust,
            "seeds": args.seeds,
            "drifts": {str(k): v for k, v in drifts.items()},
        }
        write_json_atomic(Path(args.out) / "hover.json", out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
