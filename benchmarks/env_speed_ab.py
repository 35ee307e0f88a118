"""Env steps per second before / after a change: ``env_speed.py``'s ``bench`` run in two
source trees (e.g. two ``git worktree`` checkouts), interleaved per env and repeat so that
load changes hit both alike. Each run is a fresh process with ``PYTHONPATH`` set to its tree
and one BLAS thread, and must import that tree's packages.

    python benchmarks/env_speed_ab.py --before /tmp/w/B --after /tmp/w/A \\
        --ids sa_envs/UGV-Terrain-D1-v0,sa_envs/ASV-LakeWaves-v0 --steps 1000 --repeats 3 \\
        [--out before-after-raw.json]

Prints, per env and tree, the raw env's steps/s and per identifier preset the wrapped
step's overhead over the inner env's step (same steps; in brackets the identifier's part).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from sa_agents.util import write_json_atomic

PRESETS = ("paper", "filter")
SCRIPT = ("benchmarks/env_speed.py", "examples/bench_envs.py")  # before the move: examples/


def bench_in_tree(tree: str, env_id: str, steps: int, seed: int) -> dict:
    """``bench`` of ``tree``'s own env-speed script, raw and per preset (this process)."""
    import sa_agents

    if not Path(sa_agents.__file__).resolve().is_relative_to(Path(tree).resolve()):
        raise RuntimeError(f"imported {sa_agents.__file__}, not the tree {tree}")
    path = next((Path(tree) / s for s in SCRIPT if (Path(tree) / s).exists()), None)
    if path is None:
        raise ValueError(f"{tree} has none of {SCRIPT}")
    spec = importlib.util.spec_from_file_location("env_speed_in_tree", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return {str(p): mod.bench(env_id, steps, seed, p) for p in (None, *PRESETS)}


def run_tree(tree: str, env_id: str, steps: int, seed: int) -> dict:
    """:func:`bench_in_tree` in a fresh process importing ``tree``'s packages."""
    env = dict(os.environ, PYTHONPATH=tree)
    env.update({v: "1" for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")})
    cmd = [
        sys.executable,
        str(Path(__file__).resolve()),
        "--one",
        tree,
        env_id,
        str(steps),
        str(seed),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tree)
    if done.returncode:
        raise RuntimeError(f"{tree} {env_id}: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def row(env_id: str, runs: dict[str, list[dict]]) -> str:
    """One markdown row: per tree, raw steps/s and each preset's same-steps overhead."""
    cells = [f"`{env_id}`"]
    for tree_runs in runs.values():
        cells.append(f"{np.median([1.0 / r['None']['step'] for r in tree_runs]):,.0f}")
        for p in PRESETS:
            same = np.median([r[p]["step"] / r[p]["inner"] - 1.0 for r in tree_runs])
            ident = np.median([r[p]["ident"] / r[p]["inner"] for r in tree_runs])
            cells.append(f"{same:+.0%} ({ident:+.0%})")
    return "| " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> dict:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["--one"]:  # the child process of run_tree
        tree, env_id, steps, seed = argv[1:5]
        print(json.dumps(bench_in_tree(tree, env_id, int(steps), int(seed))))
        return {}
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", required=True, help="source tree before the change")
    parser.add_argument("--after", required=True, help="source tree after the change")
    parser.add_argument("--ids", required=True, help="comma-separated env IDs")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", help="also write every run here (JSON)")
    args = parser.parse_args(argv)
    trees = {"before": args.before, "after": args.after}
    heads = [f"{t}: {c}" for t in trees for c in ("raw steps/s", *PRESETS)]
    print("| env | " + " | ".join(heads) + " |")
    print("|---" * (1 + len(heads)) + "|")
    result: dict = {}
    for env_id in args.ids.split(","):
        runs = result[env_id] = {t: [] for t in trees}
        for seed in range(args.repeats):
            for name, tree in trees.items():
                runs[name].append(run_tree(tree, env_id, args.steps, seed))
        print(row(env_id, runs), flush=True)
        if args.out:
            write_json_atomic(args.out, result)  # after every env: a stopped run keeps them
    return result


if __name__ == "__main__":
    main()
