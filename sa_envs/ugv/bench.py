"""Benchmark: env steps per second (no rendering) and reset time for every UGV environment,
plus each world's size, relief and slope statistics.

Run ``python examples/bench_ugv.py [--steps N]``. Actions are uniform random in the action box;
episodes that end are reset (that time is excluded from the steps/s figure).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from sa_envs.ugv.worlds import build_world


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
