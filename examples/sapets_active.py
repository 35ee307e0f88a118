"""Train SA-PETS (paper Algorithm 1) on one env, episode by episode, then test it frozen.

Every training episode replays the same start and goal (reset seed ``--seed``), so returns
are comparable across episodes: episode 0 explores at random (empty buffer), every later one
retrains the ensemble on the whole buffer first, then plans with MPPI. The test episode
freezes the situation library and does not retrain. ``--save`` writes the trained agent
(model, library, buffer) to one ``.npz`` that ``SAPETSAgent.load(path, env)`` reads back.

    python examples/sapets_active.py [--env sa_envs/UGV-Terrain-D1-v0] [--episodes 7] \\
        [--max-steps 250] [--seed 0] [--planner cpu] [--csv metrics.csv] [--save agent.npz]
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.pets.agent import AgentConfig, SAPETSAgent

COLUMNS = ("episode", "phase", "return", "success", "steps", "situations", "val_loss",
           "plan_ms", "wall_s")  # fmt: skip


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="sa_envs/UGV-Terrain-D1-v0")
    ap.add_argument("--episodes", type=int, default=7, help="training episodes")
    ap.add_argument("--max-steps", type=int, default=250, help="cap per episode")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planner", default="cpu", choices=["cpu", "paper"])
    ap.add_argument("--csv", default=None, help="append per-episode metrics here")
    ap.add_argument("--save", default=None, help="save the trained agent here (.npz)")
    args = ap.parse_args(argv)

    env = gym.make(args.env)
    config = AgentConfig(planner=args.planner, seed=args.seed)
    agent = SAPETSAgent(env, config, metrics_csv=args.csv)
    rows = [agent.run_episode(True, args.seed, args.max_steps) for _ in range(args.episodes)]
    rows += agent.evaluate(1, seed=args.seed, max_steps=args.max_steps)
    print(" ".join(f"{c:>10}" for c in COLUMNS))
    for r in rows:
        cells = [f"{r[c]:.2f}" if isinstance(r[c], float) else str(r[c]) for c in COLUMNS]
        print(" ".join(f"{c:>10}" for c in cells))
    if args.save:
        print("saved", agent.save(args.save))
    env.close()
    return rows


if __name__ == "__main__":
    main()
