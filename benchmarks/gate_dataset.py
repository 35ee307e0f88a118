"""Write gate-flight datasets for passive training (:mod:`baselines.gate_flight`).

One ``.npz`` per env and budget (a ``TransitionDataset``: versioned JSON header, columns
``states``, ``actions``, ``next_states``, ``symbols`` (0-D), ``situation_ids``, ``latents``,
``episodes``; read it with ``sa_agents.pets.buffer.read_dataset``), plus ``summary.json``
with the generation time, episodes, gates per episode, crashes and the state coverage
(speed and tilt percentiles).

    python benchmarks/gate_dataset.py --envs E1 --steps 20000 100000 --out results/gate-data
    sa-compare quadx --set quad_data=gates --set quad_budget=100000 ...   # the same data

The harness draws the same data itself (``quad_data=gates``: seed ``1000 seed + 1``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from baselines.gate_flight import collect_gate_flight
from sa_agents.pets.buffer import TransitionDataset, write_dataset
from sa_agents.util import write_json_atomic


def coverage(ds: TransitionDataset) -> dict:
    """Speed (m/s) and tilt (rad) percentiles of the recorded states."""
    s = ds.states
    speed = np.linalg.norm(s[:, 6:9], axis=1)
    tilt = np.hypot(s[:, 3], s[:, 4])
    q = [50, 95, 99]
    return {
        "speed_p50_p95_p99": np.percentile(speed, q).round(3).tolist(),
        "tilt_p50_p95_p99": np.percentile(tilt, q).round(3).tolist(),
        "tilt_max": float(tilt.max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--envs", nargs="+", default=["E1"], choices=["E1", "E2", "E3"])
    ap.add_argument("--steps", nargs="+", type=int, default=[20_000, 100_000])
    ap.add_argument("--seed", type=int, default=1, help="the harness uses 1000 seed + 1")
    ap.add_argument("--out", type=Path, default=Path("results/gate-data"))
    args = ap.parse_args()
    if min(args.steps) < 1:
        ap.error("--steps must be >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"command": " ".join(["python", *sys.argv]), "datasets": []}
    for env in args.envs:
        env_id = f"sa_envs/QuadX-GatesWind-{env}-v0"
        for n in args.steps:
            t0 = time.perf_counter()
            ds = collect_gate_flight(env_id, n, seed=args.seed)
            wall = time.perf_counter() - t0
            path = write_dataset(args.out / f"gate_flight_{env}_{n}.npz", ds)
            gates = ds.meta["gates"]
            row = {"env_id": env_id, "steps": len(ds), "file": str(path),
                   "mb": round(path.stat().st_size / 2**20, 1), "wall_s": round(wall, 1),
                   "episodes": len(gates), "gates_mean": float(np.mean(gates)),
                   "crash_rate": float(np.mean(ds.meta["crashed"])),
                   "latent_counts": np.bincount(ds.latents).tolist(), **coverage(ds)}  # fmt: skip
            summary["datasets"].append(row)
            print(json.dumps(row), flush=True)
    write_json_atomic(args.out / "summary.json", summary)


if __name__ == "__main__":
    main()
