"""Can the robot leave its start? Four manoeuvres from each start/goal pair's start.

A pair whose start the robot cannot leave is not a hard pair but a broken one: no planner
reaches its goal. From each pair's start (``sa-compare navigate``'s pair seeds), four
open-loop manoeuvres of ``--seconds`` each are tried in the env's own physics, each from the
same settled start (:class:`~sa_envs.core.simulator.Simulator` detours): full speed
forward, full speed back, and forward at 1 m/s while turning at +-pi/4 rad/s. The start is
*trapped* when none moves the robot ``--escape`` metres. Prints, per world, the trapped
pairs with the surface under the start and its slope, and writes JSON to ``--out``.

    python benchmarks/ugv_start_mobility.py --pairs 50 --out results/ceilings-ugv/mobility.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401
from baselines.compare.experiments import PAIR_SEED
from sa_agents.util import write_json_atomic
from sa_envs.core.simulator import simulator_of

MANOEUVRES = {"forward": (1.0, 0.0), "back": (-1.0, 0.0), "left": (1.0, np.pi / 4),
              "right": (1.0, -np.pi / 4)}  # fmt: skip


def mobility(world: str, pairs: int, seconds: float) -> list[dict]:
    env = gym.make(f"sa_envs/UGV-Terrain-{world}-v0")
    u = env.unwrapped
    out = []
    for p in range(pairs):
        _, info = env.reset(seed=PAIR_SEED + p)
        start = info["state"][:2].copy()
        sim = simulator_of(env)
        moved = {}
        for name, (v, w) in MANOEUVRES.items():
            with sim.detour():
                for _ in range(int(seconds * 10)):
                    s = sim.step(np.array([v, w]))
                moved[name] = float(np.hypot(*(s[:2] - start)))
        out.append({"pair": p, "surface": info["latent_name"],
                    "slope_deg": float(u.terrain.slope_at(start)),
                    "goal_distance": float(info["distance_to_goal"]),
                    "moved_m": moved})  # fmt: skip
    env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", default="D1,D2,D3,D4")
    ap.add_argument("--pairs", type=int, default=50)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--escape", type=float, default=0.5)
    ap.add_argument("--out", default="results/ceilings-ugv/mobility.json")
    args = ap.parse_args(argv)
    result = {"seconds": args.seconds, "escape_m": args.escape, "worlds": {}}
    for w in args.worlds.split(","):
        rows = mobility(w, args.pairs, args.seconds)
        for r in rows:
            r["trapped"] = max(r["moved_m"].values()) < args.escape
        trapped = [r for r in rows if r["trapped"]]
        result["worlds"][w] = rows
        print(f"{w}: {len(trapped)} of {len(rows)} starts trapped; the slowest:")
        for r in sorted(rows, key=lambda r: max(r["moved_m"].values()))[:5]:
            best = max(r["moved_m"].values())
            print(
                f"  pair {r['pair']}: {r['surface']}, slope {r['slope_deg']:.1f} deg, "
                f"at most {best:.2f} m in {args.seconds:g} s"
            )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(Path(args.out), result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
