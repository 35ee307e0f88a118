"""How well does the classical cascade (``baselines.pid``) fly the gates, calm and windy?

For each env it flies ``--episodes`` test episodes with the harness's test seeds
(``QUAD_EVAL_SEED + i``, as ``sa-compare quadx`` does) and prints gates per episode, reward,
success and crash rates. ``calm-E1`` is E1 with the wind held at ``nominal`` (first condition
``nominal``, no switch within an episode); the others are the registered envs as they are
(switching winds). ``--seed-base`` picks other seeds (held-out from the tuning seeds).

Workaround, applied here only: ``QuadXGatesWindEnv.compute_term_trunc_reward`` colours "the
next gate" after the *last* gate is passed and raises ``IndexError`` (an empty gate list),
so a run that completes the course would crash. :func:`guard_last_gate` makes that colouring
a no-op when no gate is left; the env itself should skip it (see the report of issue 13).

    python benchmarks/pid_gates.py [--episodes 10] [--envs calm-E1 E1 E2 E3] [--out DIR]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from baselines.pid import PIDMethod
from sa_agents.rollout import run_episode
from sa_agents.util import write_json_atomic
from sa_envs.quadx.env import QuadXGatesWindEnv

QUAD_EVAL_SEED = 200_000  # baselines.compare.experiments.QUAD_EVAL_SEED
#: E1 with the wind off: starts in "nominal" and never switches within an episode.
CALM = {"initial_condition": "nominal", "switch_interval": (1_000_000, 1_000_001)}
ENVS = {
    "calm-E1": ("sa_envs/QuadX-GatesWind-E1-v0", CALM),
    "E1": ("sa_envs/QuadX-GatesWind-E1-v0", {}),
    "E2": ("sa_envs/QuadX-GatesWind-E2-v0", {}),
    "E3": ("sa_envs/QuadX-GatesWind-E3-v0", {}),
}


def guard_last_gate() -> None:
    """Skip the env's "colour the next gate" when no gate is left (see the module doc)."""
    if getattr(QuadXGatesWindEnv.colour_first_gate, "_guarded", False):
        return
    original = QuadXGatesWindEnv.colour_first_gate

    def colour_first_gate(self: QuadXGatesWindEnv) -> None:
        if self.gates:
            original(self)

    colour_first_gate._guarded = True  # type: ignore[attr-defined]
    QuadXGatesWindEnv.colour_first_gate = colour_first_gate  # type: ignore[method-assign]


def fly(name: str, episodes: int, seed_base: int) -> dict:
    """``episodes`` PID episodes on env ``name`` of :data:`ENVS`; per-episode rows + summary."""
    env_id, kwargs = ENVS[name]
    env = gym.make(env_id, **kwargs)
    method = PIDMethod(env)
    rows = []
    t0 = time.perf_counter()
    for i in range(episodes):
        ep = run_episode(env, method, False, seed_base + i)
        info = ep.final_info
        rows.append({"seed": seed_base + i, "gates": int(info["targets_reached"]),
                     "reward": ep.ret, "success": bool(info["success"]),
                     "crashed": bool(info["crashed"]), "steps": ep.steps,
                     "conditions": sorted(set(ep.latents.tolist()))})  # fmt: skip
    env.close()
    gates = [r["gates"] for r in rows]
    return {
        "env": name,
        "env_id": env_id,
        "env_kwargs": {k: list(v) if isinstance(v, tuple) else v for k, v in kwargs.items()},
        "episodes": rows,
        "gates_mean": float(np.mean(gates)),
        "gates_median": float(statistics.median(gates)),
        "reward_mean": float(np.mean([r["reward"] for r in rows])),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "crash_rate": float(np.mean([r["crashed"] for r in rows])),
        "wall_s": time.perf_counter() - t0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    ap.add_argument("--seed-base", type=int, default=QUAD_EVAL_SEED)
    ap.add_argument("--out", type=Path, default=None, help="write results.json here")
    args = ap.parse_args()
    if args.episodes < 1:
        ap.error("--episodes must be >= 1")
    guard_last_gate()
    results = []
    print(f"{'env':8} {'gates/ep':>8} {'median':>6} {'reward':>8} {'success':>7} {'crash':>6}")
    for name in args.envs:
        r = fly(name, args.episodes, args.seed_base)
        results.append(r)
        print(f"{name:8} {r['gates_mean']:8.2f} {r['gates_median']:6.1f} {r['reward_mean']:8.1f} "
              f"{r['success_rate']:7.2f} {r['crash_rate']:6.2f}   "
              f"{[e['gates'] for e in r['episodes']]}", flush=True)  # fmt: skip
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        cmd = " ".join(["python", *sys.argv])
        write_json_atomic(args.out / "results.json", {"command": cmd, "results": results})
        print(f"wrote {args.out / 'results.json'}")


if __name__ == "__main__":
    main()
