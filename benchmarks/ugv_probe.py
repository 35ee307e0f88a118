"""Probes of the UGV physics and worlds: the physics-sanity table (forward metres and slip,
1 m/s uphill for 2 s from rest per surface and slope, on the synthetic planes of
``ugv_effects.plane``) and a straight-line pursuit driver's outcomes on D1-D4. The tests
(tests/envs/test_ugv_physics.py, test_ugv_worlds.py) use :func:`drive` and
:func:`pursuit_action`.

    python benchmarks/ugv_probe.py [--episodes 20] [--out ugv_probe.json]
"""

from __future__ import annotations

import argparse
from collections import Counter

import gymnasium as gym
import numpy as np
from ugv_effects import plane

import sa_envs  # noqa: F401  (registers the IDs for pursuit_baseline)
from sa_agents.util import write_json_atomic
from sa_envs.ugv.robot import WHEEL_RADIUS
from sa_envs.ugv.sim import UGVSim
from sa_envs.ugv.surfaces import TERRAIN_CLASSES
from sa_envs.ugv.terrain import Terrain


def drive(
    terrain: Terrain, v: float = 1.0, omega: float = 0.0, seconds: float = 2.0, yaw: float = 0.0
) -> tuple[np.ndarray, float, UGVSim]:
    """Hold one command from rest at the origin; returns (x-y displacement, wheel-rim
    distance, the still-open sim). Slip = 1 - forward displacement / rim distance."""
    sim = UGVSim(terrain)
    sim.reset(np.zeros(2), yaw)
    start = sim.state()
    rim = 0.0
    for _ in range(int(round(seconds / sim.dt))):
        sim.step(v, omega)
        speeds = [sim.client.getJointState(sim.robot.body, j)[1] for j in sim.robot.wheels]
        rim += float(np.mean(np.abs(speeds))) * WHEEL_RADIUS * sim.dt
    return sim.state()[:2] - start[:2], rim, sim


def pursuit_action(state: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Head for ``target``: turn on the spot-ish when off heading, else drive at 0.8 m/s."""
    d = np.asarray(target)[:2] - state[:2]
    err = (np.arctan2(d[1], d[0]) - state[5] + np.pi) % (2 * np.pi) - np.pi
    v = 0.8 if abs(err) < 0.3 else 0.2
    return np.array([v, np.clip(2.5 * err, -1.5, 1.5)], dtype=np.float32)


def sanity_table(seconds: float = 2.0) -> list[tuple[float, str, float, float]]:
    """(slope deg, surface, forward metres, slip) for 1 m/s uphill from rest."""
    rows = []
    for slope in (0, 10, 20, 30):
        for surface in TERRAIN_CLASSES.names:
            moved, rim, sim = drive(plane(slope, surface), seconds=seconds)
            sim.close()
            rows.append((slope, surface, float(moved[0]), 1.0 - float(moved[0]) / rim))
    return rows


def pursuit_baseline(env_id: str, episodes: int = 20) -> Counter:
    """Outcomes of driving straight at the goal on ``episodes`` seeded start/goal pairs."""
    env = gym.make(env_id)
    out: Counter = Counter()
    for seed in range(episodes):
        _, info = env.reset(seed=seed)
        while True:
            _, _, term, trunc, info = env.step(pursuit_action(info["state"], info["goal"]))
            if term or trunc:
                break
        ended = [k for k in ("success", "flipped", "out_of_bounds") if info[k]]
        out[ended[0] if ended else "timeout"] += 1
    env.close()
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="pursuit pairs per world")
    parser.add_argument("--seconds", type=float, default=2.0, help="sanity drive length")
    parser.add_argument("--out", help="also write the numbers here (JSON)")
    args = parser.parse_args(argv)
    print(f"1 m/s uphill for {args.seconds:g} s from rest: forward metres (slip)")
    rows = sanity_table(args.seconds)
    for slope in sorted({r[0] for r in rows}):
        cells = [f"{r[1]} {r[2]:5.2f} ({r[3]:.2f})" for r in rows if r[0] == slope]
        print(f"  {slope:2.0f} deg: " + ", ".join(cells))
    pursuit = {}
    for d in ("D1", "D2", "D3", "D4"):
        pursuit[d] = dict(pursuit_baseline(f"sa_envs/UGV-Terrain-{d}-v0", args.episodes))
        print(f"pursuit baseline {d}: {pursuit[d]}")
    result = {
        "sanity": [
            dict(zip(("slope_deg", "surface", "forward_m", "slip"), r, strict=True)) for r in rows
        ],
        "pursuit": pursuit,
    }
    if args.out:
        print("wrote", write_json_atomic(args.out, result))
    return result


if __name__ == "__main__":
    main()
