"""Environment steps per second (no rendering) for every registered ``sa_envs`` ID, raw and
wrapped by the situation identifier (the paper's preset and the filter preset).

Random actions; step time and reset time are reported apart, medians over repeats, and the
raw and wrapped envs are timed interleaved in the same run, so the wrapper's overhead is a
ratio on the same (noisy, shared) machine state.

    python examples/bench_envs.py [--steps 1000] [--repeats 3] [--ids sa_envs/UGV-Terrain-D1-v0,...]
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import numpy as np

import sa_envs
from sa_agents import make_situation_env

PRESETS = (None, "paper", "filter")


def bench(env_id: str, steps: int, seed: int, preset: str | None = None) -> tuple[float, float]:
    """(steps/s, mean reset seconds); ``preset``: wrapped by ``make_situation_env``."""
    env = gym.make(env_id) if preset is None else make_situation_env(env_id, preset=preset)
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
    print(f"steps/s, median of {args.repeats} x {args.steps} steps; overhead: raw/wrapped - 1")
    print("| env | raw | reset [s] | paper preset | overhead | filter preset | overhead |")
    print("|---|---|---|---|---|---|---|")
    for env_id in args.ids.split(","):
        runs = {p: [] for p in PRESETS}
        for seed in range(args.repeats):  # interleaved: each repeat times all three
            for p in PRESETS:
                runs[p].append(bench(env_id, args.steps, seed, p))
        sps = {p: float(np.median([r[0] for r in runs[p]])) for p in PRESETS}
        reset = float(np.median([r[1] for r in runs[None]]))
        cells = [f"{sps[None]:,.0f}", f"{reset:.2f}"]
        for p in PRESETS[1:]:
            cells += [f"{sps[p]:,.0f}", f"{sps[None] / sps[p] - 1:+.0%}"]
        print(f"| `{env_id}` | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
