"""Does the active loop (paper Algorithm 1) learn? SA-PETS on one env, episode by episode.

Every training episode replays the same start and goal (reset seed ``--seed``), so returns are
comparable across episodes: episode 0 explores at random (empty buffer), every later one
retrains the ensemble on the whole buffer first, then plans with MPPI. A final test episode
freezes the library and does not retrain. As a reference, the same MPPI planner is run once
on the analytic unicycle (:class:`~sa_agents.pets.dynamics.DubinsDynamics`, ground envs only).

Usage: ``python examples/sapets_active.py [--env sa_envs/UGV-Terrain-D1-v0] [--episodes 7]
[--max-steps 250] [--seed 0] [--planner cpu] [--csv metrics.csv]``.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.pets.costs import task_cost
from sa_agents.pets.dynamics import DubinsDynamics
from sa_agents.pets.mppi import MPPI, preset
from sa_envs.core.platform import platform_of


def dubins_reference(env: gym.Env, planner: str, seed: int, max_steps: int) -> dict:
    """The same planner on the analytic unicycle: what a perfect-ish kinematic model gets."""
    low, high = env.action_space.low, env.action_space.high
    p = MPPI(low, high, preset(planner, platform_of(env)), seed=seed)
    dyn = DubinsDynamics(dt=platform_of(env).control_dt)
    _, info = env.reset(seed=seed)
    ret, steps, t0 = 0.0, 0, time.perf_counter()
    while steps < max_steps:
        a = p.plan(info["state"], dyn, task_cost(env, info))
        _, r, terminated, truncated, info = env.step(a.astype(np.float32))
        ret, steps = ret + r, steps + 1
        if terminated or truncated:
            break
    return {"return": ret, "success": int(info["success"]), "steps": steps,
            "wall_s": time.perf_counter() - t0}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--env", default="sa_envs/UGV-Terrain-D1-v0")
    ap.add_argument("--episodes", type=int, default=7)
    ap.add_argument("--max-steps", type=int, default=250)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planner", default="cpu", choices=["cpu", "paper"])
    ap.add_argument("--csv", default=None, help="append per-episode metrics here")
    args = ap.parse_args()

    env = gym.make(args.env)
    fmt = "{:>8} {:>6} {:>8} {:>4} {:>6} {:>5} {:>9} {:>8} {:>7}"
    print(fmt.format("episode", "phase", "return", "ok", "steps", "sit", "val_loss", "plan_ms",
                     "wall_s"))  # fmt: skip
    if platform_of(env).action_names == ("v", "omega"):
        ref = dubins_reference(env, args.planner, args.seed, args.max_steps)
        print(fmt.format("dubins", "ref", f"{ref['return']:.2f}", ref["success"], ref["steps"],
                         "-", "-", "-", f"{ref['wall_s']:.1f}"))  # fmt: skip
    agent = SAPETSAgent(env, AgentConfig(planner=args.planner, seed=args.seed),
                        metrics_csv=args.csv)  # fmt: skip
    rows = [agent.run_episode(True, args.seed, args.max_steps) for _ in range(args.episodes)]
    rows += agent.evaluate(1, seed=args.seed, max_steps=args.max_steps)
    for r in rows:
        print(fmt.format(r["episode"], r["phase"], f"{r['return']:.2f}", r["success"], r["steps"],
                         r["situations"], f"{r['val_loss']:.2f}", f"{r['plan_ms']:.0f}",
                         f"{r['wall_s']:.1f}"))  # fmt: skip
    env.close()


if __name__ == "__main__":
    main()
