"""Does planning with bf16 matmuls (``MPPIConfig.matmul_dtype="bfloat16"``) change what a
trained agent does? The same trained agent drives the same start/goal pairs twice.

One method (SA-PETS or PETS) is trained on a ground-robot world exactly as ``sa-compare
navigate`` trains it (same preset, same episode seeds), then its test phase runs the
``sa-compare`` pairs (``PAIR_SEED + i``) in three modes, the planner's generator reseeded at
the start of every pair so that each mode starts each pair in the same state:

- ``float32``: the default planner. At every step the bf16 plan from the same planner state
  (warm start and random numbers) is computed on the side and thrown away: ``action_dev``
  is the largest difference of its first action from the float32 one, in normalized action
  units (the action box mapped to [-1, 1]), per step; ``plan_ms`` the thread CPU time of
  each plan in each precision, on the same states.
- ``bfloat16``: the agent drives with the bf16 planner: outcomes per pair (success, steps)
  against ``float32`` (small differences compound in closed loop, like a different seed).
- ``control``: float32 again, without the side computation, on the first ``--control``
  pairs: must repeat ``float32`` exactly (the pairs are paired; the side plan leaves no
  trace).

Writes ``results.json`` and ``README.md`` (a table) under ``--out``; one line per pair on
stdout. Usage: ``python benchmarks/bf16_closed_loop.py --env sa_envs/UGV-Terrain-D3-v0
--method SA-PETS --seed 0 --out results/bf16-closed-loop/SA-PETS-D3-s0`` (cpu preset, 20
training episodes and 20 pairs: ~25 min of one core).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import sa_envs  # noqa: F401  (registers the IDs)
from baselines.compare.experiments import PAIR_SEED, Job
from baselines.compare.experiments.common import train
from baselines.compare.presets import get_preset
from baselines.dubins import control_dt
from baselines.methods import build_method
from sa_agents.rollout import run_episode
from sa_agents.util import write_atomic, write_json_atomic

MODES = ("float32", "bfloat16")


class _SidePlan:
    """The method, whose float32 plans also compute (and discard) the bf16 plan from the
    same planner state."""

    def __init__(self, method):
        self.method = method
        self.devs: list[float] = []
        self.ms: dict[str, list[float]] = {m: [] for m in MODES}

    def __getattr__(self, name):
        return getattr(self.method, name)

    def _plan(self, dtype: str, obs, info) -> np.ndarray:
        agent = self.method.agent
        agent.config.planner = replace(agent.config.planner, matmul_dtype=dtype)
        t0 = time.thread_time()
        action = self.method.act(obs, info)
        self.ms[dtype].append(1e3 * (time.thread_time() - t0))
        return action

    def act(self, obs, info) -> np.ndarray:
        p = self.method.agent.planner
        if not self.method.agent.model.fitted:
            return self.method.act(obs, info)
        snap = (p.mean.clone(), p.past_action.clone(), p.generator.get_state())
        a16 = self._plan("bfloat16", obs, info)
        p.mean, p.past_action = snap[0], snap[1]
        p.generator.set_state(snap[2])
        a32 = self._plan("float32", obs, info)
        agent = self.method.agent
        half = (agent.action_high - agent.action_low) / 2  # the action box -> [-1, 1]
        self.devs.append(float(np.max(np.abs(a16 - a32) / half)))
        return a32


def _drive(env, policy, agent, dtype: str, pairs: int, max_steps: int, dt: float) -> list[dict]:
    out = []
    for p in range(pairs):
        agent.config.planner = replace(agent.config.planner, matmul_dtype=dtype)
        agent.planner.generator.manual_seed(PAIR_SEED + p)
        ep = run_episode(env, policy, False, PAIR_SEED + p, max_steps, dt)
        row = {"pair": p, "success": int(ep.success), "steps": ep.steps,
               "goal_distance": float(ep.final_info["distance_to_goal"]),
               "final_state": np.asarray(ep.states[-1]).tolist()}  # fmt: skip
        print(f"{dtype:8} pair {p + 1}/{pairs}: success {row['success']}, {ep.steps} steps, "
              f"{ep.wall_s:.0f} s", flush=True)  # fmt: skip
        out.append(row)
    return out


def run(env_id: str, method_name: str, seed: int, preset_name: str, train_episodes: int,
        pairs: int, control: int) -> dict:  # fmt: skip
    torch.set_num_threads(1)
    preset = replace(get_preset(preset_name), train_episodes=train_episodes, pairs=pairs)
    env = gym.make(env_id)
    dt = control_dt(env)
    method = build_method(method_name, env, env_id, seed, preset)
    t0 = time.perf_counter()
    env, _ = train(Job("navigate", method_name, env_id, seed), preset, env, method, dt)
    train_s = time.perf_counter() - t0
    agent = method.agent
    # the test phase's final fit, once, before any mode drives (start_episode(False))
    env.reset(seed=PAIR_SEED)
    method.start_episode(False)
    side = _SidePlan(method)
    runs = {"float32": _drive(env, side, agent, "float32", pairs, preset.eval_max_steps, dt)}
    runs["bfloat16"] = _drive(env, method, agent, "bfloat16", pairs, preset.eval_max_steps, dt)
    runs["control"] = _drive(env, method, agent, "float32", control, preset.eval_max_steps, dt)
    env.close()
    f32, b16 = runs["float32"], runs["bfloat16"]
    repeats = all(a == b for a, b in zip(runs["control"], f32[:control], strict=True))
    same = [
        a["success"] == b["success"] and a["steps"] == b["steps"]
        for a, b in zip(f32, b16, strict=True)
    ]
    return {
        "env": env_id, "method": method_name, "seed": seed, "preset": preset_name,
        "train_episodes": train_episodes, "pairs": pairs, "train_s": train_s,
        "torch": torch.__version__, "cpus": os.cpu_count(),
        "success": {m: statistics.mean(r["success"] for r in runs[m]) for m in MODES},
        "same_outcome_pairs": int(sum(same)),
        "control_repeats_float32": repeats,
        "action_dev": {"steps": len(side.devs), "median": statistics.median(side.devs),
                       "p99": float(np.percentile(side.devs, 99)), "max": max(side.devs)},
        "plan_ms_median": {m: statistics.median(side.ms[m]) for m in MODES},
        "runs": runs,
    }  # fmt: skip


def _readme(r: dict) -> str:
    dev, ms = r["action_dev"], r["plan_ms_median"]
    lines = [
        f"# bf16 planning in closed loop: {r['method']} on {r['env']}, seed {r['seed']}",
        "",
        f"Preset `{r['preset']}`, {r['train_episodes']} training episodes, {r['pairs']} "
        f"pairs; torch {r['torch']}, {r['cpus']} cpus. Command: `python "
        f"benchmarks/bf16_closed_loop.py --env {r['env']} --method {r['method']} --seed "
        f"{r['seed']} --preset {r['preset']} --train-episodes {r['train_episodes']} --pairs "
        f"{r['pairs']}`.",
        "",
        "| planner | success | plan (ms, median, thread CPU, same states) |",
        "|---|---|---|",
        f"| float32 | {r['success']['float32']:.2f} | {ms['float32']:.1f} |",
        f"| bfloat16 | {r['success']['bfloat16']:.2f} | {ms['bfloat16']:.1f} |",
        "",
        f"- First action, bf16 against float32 from the same planner state, over "
        f"{dev['steps']} steps (normalized units): median {dev['median']:.1e}, p99 "
        f"{dev['p99']:.1e}, max {dev['max']:.1e}.",
        f"- Pairs with the same outcome and the same number of steps: "
        f"{r['same_outcome_pairs']} of {r['pairs']}.",
        f"- The float32 control repeats the float32 run exactly: {r['control_repeats_float32']}.",
        "",
        "| pair | float32 (success, steps) | bfloat16 (success, steps) |",
        "|---|---|---|",
    ]
    for a, b in zip(r["runs"]["float32"], r["runs"]["bfloat16"], strict=True):
        lines.append(f"| {a['pair']} | {a['success']}, {a['steps']} | {b['success']}, "
                     f"{b['steps']} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--env", default="sa_envs/UGV-Terrain-D3-v0")
    ap.add_argument("--method", default="SA-PETS", choices=["SA-PETS", "PETS"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="cpu")
    ap.add_argument("--train-episodes", type=int, default=20)
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--control", type=int, default=3, help="pairs of the float32 control run")
    ap.add_argument("--out", type=Path, default=Path("results/bf16-closed-loop"))
    args = ap.parse_args()
    if min(args.train_episodes, args.pairs) < 1 or not 0 <= args.control <= args.pairs:
        ap.error("need --train-episodes, --pairs >= 1 and 0 <= --control <= --pairs")
    r = run(args.env, args.method, args.seed, args.preset, args.train_episodes, args.pairs,
            args.control)  # fmt: skip
    write_json_atomic(args.out / "results.json", r)
    text = _readme(r)
    write_atomic(args.out / "README.md", lambda f: f.write(text), binary=False)
    print(text)


if __name__ == "__main__":
    main()
