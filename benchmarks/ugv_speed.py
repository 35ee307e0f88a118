"""UGV env steps per second (no rendering) and reset time for every UGV environment, plus
each world's size, relief and slope statistics.

    python benchmarks/ugv_speed.py [--steps 2000] [--out ugv_speed.json]

Actions are uniform random in the action box; episodes that end are reset (that time is
excluded from the steps/s figure).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.util import write_json_atomic
from sa_envs.ugv import REGISTRATIONS
from sa_envs.ugv.worlds import WORLDS, build_world


def bench(env_id: str, steps: int, seed: int = 0) -> dict[str, float]:
    """Measure one env: mean reset seconds and env steps per second."""
    env = gym.make(env_id)
    env.reset(seed=seed)  # builds (and caches) the world
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    resets, step_time, n = [], 0.0, 0
    t = time.perf_counter()
    env.reset(seed=seed + 1)
    resets.append(time.perf_counter() - t)
    while n < steps:
        a = rng.uniform(low, high).astype(np.float32)
        t = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        step_time += time.perf_counter() - t
        n += 1
        if term or trunc:
            t = time.perf_counter()
            env.reset()
            resets.append(time.perf_counter() - t)
    env.close()
    return {"steps_per_s": n / step_time, "reset_s": float(np.mean(resets))}


def world_stats(world: str) -> dict[str, float]:
    """Map size (m), relief (m) and slope median / 90th percentile / max (deg) of a world."""
    t = build_world(world)
    s = t.slopes
    return {
        "size_m": float(2 * t.half_extent[0]),
        "relief_m": float(np.ptp(t.heights)),
        "slope_median": float(np.median(s)),
        "slope_p90": float(np.percentile(s, 90)),
        "slope_max": float(s.max()),
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="env steps timed per env")
    parser.add_argument("--out", help="also write the numbers here (JSON)")
    args = parser.parse_args(argv)
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    cols = ("size m", "relief m", "slope median", "p90", "max")
    print(f"{'world':16s} " + " ".join(f"{c:>{max(len(c), 6)}s}" for c in cols))
    worlds = {}
    for world in WORLDS:
        w = worlds[world] = world_stats(world)
        print(
            f"{world:16s} {w['size_m']:6.0f} {w['relief_m']:8.1f} {w['slope_median']:12.1f} "
            f"{w['slope_p90']:6.1f} {w['slope_max']:6.1f}"
        )
    print(f"{'env':34s} {'steps/s':>8s} {'reset s':>8s}")
    envs = {}
    for env_id, _, _ in REGISTRATIONS:
        r = envs[env_id] = bench(env_id, args.steps)
        print(f"{env_id:34s} {r['steps_per_s']:8.0f} {r['reset_s']:8.2f}")
    result = {"steps": args.steps, "worlds": worlds, "envs": envs}
    if args.out:
        print("wrote", write_json_atomic(args.out, result))
    return result


if __name__ == "__main__":
    main()
