"""Environment steps per second (no rendering) for every registered ``sa_envs`` ID.

Random actions; step time and reset time are reported apart, medians over repeats, so the
numbers stay comparable on a noisy shared machine.

    python examples/bench_envs.py [--steps 1000] [--repeats 3] [--ids sa_envs/UGV-Terrain-D1-v0,...]
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import numpy as np

import sa_envs


def bench(env_id: str, steps: int, seed: int) -> tuple[float, float]:
    env = gym.make(env_id)
    env.action_space.seed(seed)
    t0 = time.perf_counter()
    env.reset(seed=seed)
    reset_s, resets, step_s = time.perf_counter() - t0, 1, 0.0
    for _ in range(steps):
        a = env.action_space.sample()
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        step_s += time.perf_counter() - t0
        if term or trunc:
            t0 = time.perf_counter()
            env.reset()
            reset_s += time.perf_counter() - t0
            resets += 1
    env.close()
    return steps / step_s, reset_s / resets


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ids", default=",".join(sa_envs.ENV_IDS))
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {platform.python_version()}; random actions")
    print(f"| env | steps/s (median of {args.repeats}) | reset [s] |")
    print("|---|---|---|")
    for env_id in args.ids.split(","):
        runs = [bench(env_id, args.steps, seed) for seed in range(args.repeats)]
        sps = float(np.median([r[0] for r in runs]))
        reset = float(np.median([r[1] for r in runs]))
        print(f"| `{env_id}` | {sps:,.0f} | {reset:.2f} |")


if __name__ == "__main__":
    main()
