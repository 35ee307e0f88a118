"""Markdown table of ``sa-compare quadx`` runs from their per-job JSON: per env and method,
mean ± std over seeds of reward, gates per episode, success and episode steps, and the
per-seed reward and gates (the tables of results/quadx-wind/README.md).

    python benchmarks/gates_summary.py results/quadx-wind/part2-E2 results/quadx-wind/part2-E3 \\
        [--out table.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from baselines.compare.runner import finished_jobs
from sa_agents.util import write_atomic

ORDER = {"SA-PETS": 0, "PETS": 1, "PID": 2}
"""Row order of the methods within an env (others after, by name)."""


def seed_metrics(run_dirs: list[str]) -> dict[tuple[str, str], list[tuple[int, dict]]]:
    """(env, method) -> [(seed, {metric: job-level value})] of every finished job."""
    out: dict[tuple[str, str], list[tuple[int, dict]]] = {}
    for run in run_dirs:
        if not (Path(run) / "jobs").is_dir():
            raise ValueError(f"{run!r} has no jobs/ folder (not an sa-compare --out)")
        for job in finished_jobs(Path(run)):
            metrics = {r["metric"]: r["value"] for r in job["rows"] if "episode" not in r}
            key = (job["job"]["env"], job["job"]["method"])
            out.setdefault(key, []).append((int(job["job"]["seed"]), metrics))
    return out


def table(run_dirs: list[str]) -> str:
    """The markdown table."""
    lines = [
        "| env | method | seeds | reward | gates / episode | success | steps "
        "| per-seed reward | per-seed gates |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    runs = seed_metrics(run_dirs)
    for (env, method), seeds in sorted(
        runs.items(), key=lambda kv: (kv[0][0], ORDER.get(kv[0][1], 9), kv[0][1])
    ):
        r, g, s, st = (
            np.array([m[k] for _, m in seeds])
            for k in ("reward", "gates_reached", "success_rate", "episode_steps")
        )
        lines.append(
            f"| {env.split('-')[-2]} | {method} | {len(seeds)} | {r.mean():.1f} ± {r.std():.1f} "
            f"| {g.mean():.1f} ± {g.std():.1f} | {s.mean():.2f} | {st.mean():.1f} ± {st.std():.1f} "
            f"| {' / '.join(f'{x:.0f}' for x in r)} | {' / '.join(f'{x:.1f}' for x in g)} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="sa-compare --out folders")
    parser.add_argument("--out", help="also write the table here (markdown)")
    args = parser.parse_args(argv)
    text = table(args.runs)
    print(text, end="")
    if args.out:
        print("wrote", write_atomic(args.out, lambda f: f.write(text), binary=False))
    return text


if __name__ == "__main__":
    main()
