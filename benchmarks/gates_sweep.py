"""Planner / cost variants on one saved agent (``gates_train.py``) on a gates course, with
each episode's end: collision with which body and where, out of bounds, the wind condition
(:func:`gates_agent.episode_end`). Test seeds from 200000 (the harness's), 400-step cap.

    python benchmarks/gates_sweep.py --env E2 --agent AGENT.npz --episodes 3 \\
        --variant '{"cost+": {"tilt_limit": 0.5}, "sigma": 0.3}' --variant '{"horizon": 30}' \\
        [--out sweep.json]

One line per variant (no ``--variant``: the saved planner and cost as they are); see
:mod:`gates_agent` for what a variant's keys do.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from gates_agent import (
    MAX_STEPS,
    TEST_SEED,
    apply_variant,
    episode_end,
    gates_env,
    parse_variant,
)

from sa_agents.pets.agent import AgentPolicy, SAPETSAgent
from sa_agents.rollout import run_episode
from sa_agents.util import write_json_atomic


def sweep_variant(env, agent: SAPETSAgent, base: tuple, variant: dict, episodes: int) -> dict:
    """Fly ``episodes`` test episodes with ``variant`` applied to the saved planner / cost."""
    cost = apply_variant(agent, *base, variant)
    policy = AgentPolicy(agent)
    rows = []
    t0 = time.perf_counter()
    for i in range(episodes):
        ep = run_episode(env, policy, False, TEST_SEED + i, MAX_STEPS, predict=False)
        rows.append(
            {
                "reward": float(ep.ret),
                "gates": int(ep.final_info["targets_reached"]),
                "steps": int(ep.steps),
                "end": episode_end(env, ep),
            }
        )
    return {"variant": variant, "cost": cost, "episodes": rows, "s": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="E1", help="gates scenario: E1, E2 or E3")
    parser.add_argument("--agent", required=True, help="a saved agent (.npz)")
    parser.add_argument("--episodes", type=int, default=3, help="test episodes per variant")
    parser.add_argument(
        "--variant", type=parse_variant, action="append", help="JSON object (repeatable)"
    )
    parser.add_argument("--out", help="also write every episode here (JSON)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    env = gates_env(args.env)
    agent = SAPETSAgent.load(args.agent, env)
    base = (agent.config.planner, agent.config.cost.to_dict())
    results = []
    for variant in args.variant or [{}]:
        r = sweep_variant(env, agent, base, variant, args.episodes)
        eps = r["episodes"]
        print(
            json.dumps({"variant": variant, "cost": r["cost"]}),
            f"| reward {np.mean([e['reward'] for e in eps]):.1f} "
            f"gates {np.mean([e['gates'] for e in eps]):.2f} "
            f"| R {[round(e['reward'], 1) for e in eps]} G {[e['gates'] for e in eps]} "
            f"steps {[e['steps'] for e in eps]} end {[e['end'] for e in eps]} | {r['s']:.0f} s",
            flush=True,
        )
        results.append(r)
    env.close()
    if args.out:
        print("wrote", write_json_atomic(args.out, results))
    return results


if __name__ == "__main__":
    main()
