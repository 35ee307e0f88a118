"""Environment steps per second (no rendering) for every registered ``sa_envs`` ID, raw and
wrapped by the situation identifier (the paper's preset and the filter preset).

Random actions, medians over repeats. Times are the thread's CPU time by default
(``--clock cpu``: the env, pybullet included, and the identifier run on this one thread, so
another job taking the core does not count; ``--clock wall`` for the wall clock). The
wrapper's overhead is measured two ways:

- *same steps* (robust on a loaded machine): inside each wrapped step, the time of the
  inner env's ``step`` and of the identifier's ``step`` are taken apart, so the overhead
  ``wrapped / inner - 1`` and its identifier part come from the very same steps;
- *raw vs wrapped*: a raw env and the wrapped envs timed one after the other (each repeat
  times all three), which also sees the machine's load changing between them.

The identifiers learn (training mode, as ``make_situation_env`` builds them). The filter's
EM refits run when an episode ends, inside ``reset``, so the filter also gets the overhead
of steps *and* resets together ("with refits"; it needs ``--steps`` of at least its
``refit_min``, 1000, for one refit to happen). "frozen": the same filter after that run,
switched to the test phase (``set_training(False)``), timed the same-steps way on
``--steps`` fresh steps.

    python benchmarks/env_speed.py [--steps 1000] [--repeats 3] \\
        [--ids sa_envs/UGV-Terrain-D1-v0,...]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections import defaultdict

import gymnasium as gym
import numpy as np
from printed import tee_stdout

import sa_envs
from sa_agents import make_situation_env

PRESETS = (None, "paper", "filter")
CLOCKS = {"cpu": time.thread_time, "wall": time.perf_counter}
now = CLOCKS["cpu"]


def _time_calls(obj, name: str, acc: dict, key: str) -> None:
    """Replace ``obj.name`` by a timed call adding its seconds to ``acc[key]`` (an instance
    attribute: the class and other objects are untouched)."""
    call = getattr(obj, name)

    def timed(*args, **kwargs):
        t0 = now()
        out = call(*args, **kwargs)
        acc[key] += now() - t0
        return out

    setattr(obj, name, timed)


def _run(env, steps: int, acc: dict, phase: str) -> None:
    """``steps`` random steps (resets when an episode ends), timed into ``acc``."""
    for _ in range(steps):
        a = env.action_space.sample()
        t0 = now()
        _, _, term, trunc, _ = env.step(a)
        acc[f"{phase}step"] += now() - t0
        if term or trunc:
            t0 = now()
            env.reset()
            acc[f"{phase}reset"] += now() - t0
            acc[f"{phase}resets"] += 1


def bench(
    env_id: str, steps: int, seed: int, preset: str | None = None, frozen: bool = False
) -> dict[str, float]:
    """Seconds per step of the whole step (``step``), of the inner env's step (``inner``)
    and of the identifier's (``ident``); ``total`` / ``inner_total``: steps and resets
    together, per step; ``frozen_*``: the same after ``set_training(False)`` (``frozen``).
    ``preset`` None: the raw env (``inner`` = ``step``)."""
    env = gym.make(env_id) if preset is None else make_situation_env(env_id, preset=preset)
    acc: dict = defaultdict(float)
    if preset is not None:
        _time_calls(env.identifier, "step", acc, "ident")
        _time_calls(env.env, "step", acc, "inner")
        _time_calls(env.env, "reset", acc, "inner_reset")
    env.action_space.seed(seed)
    env.reset(seed=seed)
    _run(env, steps, acc, "")
    out = {
        "step": acc["step"] / steps,
        "inner": (acc["inner"] if preset else acc["step"]) / steps,
        "ident": acc["ident"] / steps,
        "total": (acc["step"] + acc["reset"]) / steps,
        "inner_total": (
            (acc["inner"] + acc["inner_reset"]) if preset else (acc["step"] + acc["reset"])
        )
        / steps,
    }
    if frozen:
        env.identifier.set_training(False)  # the last refit, then the test phase
        env.reset()
        acc.clear()
        _run(env, steps, acc, "")
        out["frozen_step"] = acc["step"] / steps
        out["frozen_inner"] = acc["inner"] / steps
    env.close()
    return out


def _medians(runs: dict):
    """``med(preset, f)``: the median of ``f`` over that preset's repeats."""
    return lambda p, f: float(np.median([f(r) for r in runs[p]]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ids", default=",".join(sa_envs.ENV_IDS))
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="cpu")
    ap.add_argument("--out", help="also write the printed tables here (text)")
    args = ap.parse_args()
    with tee_stdout(args.out):
        global now
        now = CLOCKS[args.clock]
        print(f"machine: {platform.machine()}, {platform.python_version()}; random actions; "
              f"load average {os.getloadavg()[0]:.1f} at start; {args.clock} clock")  # fmt: skip
        print(f"medians of {args.repeats} x {args.steps} steps. Overheads, same steps: wrapped "
              "step / inner env step - 1 (in brackets the identifier's part); raw vs wrapped: "
              "separate runs. 'with refits': steps and resets together.")  # fmt: skip
        print("| env | raw steps/s | paper: same steps | paper: raw vs wrapped | filter: same "
              "steps | filter: raw vs wrapped | filter with refits | filter frozen |")  # fmt: skip
        print("|---|---|---|---|---|---|---|---|")
        for env_id in args.ids.split(","):
            runs = {p: [] for p in PRESETS}
            for seed in range(args.repeats):  # interleaved: each repeat times all three
                for p in PRESETS:
                    runs[p].append(bench(env_id, args.steps, seed, p, frozen=p == "filter"))
            med = _medians(runs)
            raw = med(None, lambda r: r["step"])
            cells = [f"{1.0 / raw:,.0f}"]
            for p in PRESETS[1:]:
                same = med(p, lambda r: r["step"] / r["inner"] - 1.0)
                ident = med(p, lambda r: r["ident"] / r["inner"])
                cells += [
                    f"{same:+.0%} ({ident:+.0%})",
                    f"{med(p, lambda r: r['step']) / raw - 1:+.0%}",
                ]
            refits = med("filter", lambda r: r["total"] / r["inner_total"] - 1.0)
            frozen = med("filter", lambda r: r["frozen_step"] / r["frozen_inner"] - 1.0)
            cells += [f"{refits:+.0%}", f"{frozen:+.0%}"]
            print(f"| `{env_id}` | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
