"""Environment steps per second (no rendering) for every registered ``sa_envs`` ID, raw and
wrapped by the situation identifier (the paper's preset and the filter preset).

Random actions; step time and reset time are reported apart, medians over repeats, and the
raw and wrapped envs are timed interleaved in the same run, so the wrapper's overhead is a
ratio on the same (noisy, shared) machine state. For a wrapped env the time inside the
identifier's ``step`` is also measured, so each overhead splits into the identifier's part
and the rest (featurizer, action check, observation and info building: the wrapper's own).

The identifiers learn (training mode, as ``make_situation_env`` builds them). The filter's
EM refits run when an episode ends, inside ``reset``, so the filter also gets the overhead
of steps *and* resets together ("with refits"; it needs ``--steps`` of at least its
``refit_min``, 1000, for one refit to happen). "frozen": the same filter after that run,
switched to the test phase (``set_training(False)``) and timed on fresh steps.

    python examples/bench_envs.py [--steps 1000] [--repeats 3] [--ids sa_envs/UGV-Terrain-D1-v0,...]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import sa_envs
from sa_agents import make_situation_env

PRESETS = (None, "paper", "filter")


def bench(
    env_id: str, steps: int, seed: int, preset: str | None = None, frozen: bool = False
) -> tuple[float, float, float, float, float]:
    """(steps/s, mean reset seconds, mean identifier seconds per step, seconds of steps and
    resets together per step, frozen steps/s); ``preset``: wrapped by ``make_situation_env``
    (identifier time 0 for the raw env). ``frozen``: afterwards the identifier is switched to
    the test phase and ``steps`` more steps are timed (NaN otherwise)."""
    env = gym.make(env_id) if preset is None else make_situation_env(env_id, preset=preset)
    ident_s = [0.0]
    if preset is not None:
        ident = env.identifier
        step = ident.step

        def timed(x):
            t0 = time.perf_counter()
            out = step(x)
            ident_s[0] += time.perf_counter() - t0
            return out

        ident.step = timed  # an instance attribute: the class and other envs are untouched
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
    frozen_sps = float("nan")
    if frozen:
        env.identifier.set_training(False)  # the last refit, then the test phase
        env.reset()
        t_frozen = 0.0
        for _ in range(steps):
            a = env.action_space.sample()
            t0 = time.perf_counter()
            _, _, term, trunc, _ = env.step(a)
            t_frozen += time.perf_counter() - t0
            if term or trunc:
                env.reset()
        frozen_sps = steps / t_frozen
    env.close()
    return (
        steps / step_s,
        reset_s / resets,
        ident_s[0] / steps,
        (step_s + reset_s) / steps,
        frozen_sps,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ids", default=",".join(sa_envs.ENV_IDS))
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {platform.python_version()}; random actions; "
          f"load average {os.getloadavg()[0]:.1f} at start")  # fmt: skip
    print(f"steps/s, median of {args.repeats} x {args.steps} steps; overhead: raw/wrapped - 1 "
          "(in brackets: the part outside the identifier's step); 'with refits': steps and "
          "resets together")  # fmt: skip
    print("| env | raw | reset [s] | paper preset | overhead | filter preset | overhead "
          "| filter with refits | filter frozen |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for env_id in args.ids.split(","):
        runs = {p: [] for p in PRESETS}
        for seed in range(args.repeats):  # interleaved: each repeat times all three
            for p in PRESETS:
                runs[p].append(bench(env_id, args.steps, seed, p, frozen=p == "filter"))
        sps = {p: float(np.median([r[0] for r in runs[p]])) for p in PRESETS}
        reset = float(np.median([r[1] for r in runs[None]]))
        cells = [f"{sps[None]:,.0f}", f"{reset:.2f}"]
        for p in PRESETS[1:]:
            # the wrapper's own part: wrapped step time minus identifier time, over raw
            own = float(np.median([1.0 / r[0] - r[2] for r in runs[p]])) * sps[None] - 1.0
            cells += [f"{sps[p]:,.0f}", f"{sps[None] / sps[p] - 1:+.0%} ({own:+.0%})"]
        total = {p: float(np.median([r[3] for r in runs[p]])) for p in (None, "filter")}
        frozen = float(np.median([r[4] for r in runs["filter"]]))
        cells += [f"{total['filter'] / total[None] - 1:+.0%}", f"{sps[None] / frozen - 1:+.0%}"]
        print(f"| `{env_id}` | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
