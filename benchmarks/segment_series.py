"""Changepoints on series shaped like real logs: offline MAP segmentation and the online rule.

For each series of :func:`sa_agents.situation.synthetic.realistic_series` (level shifts with
heavy-tailed noise, spikes and gaps; a Nile-shaped record; trend changes with AR noise and
missing values) and seeds 0-4, three ways of finding the changes, each scored by F1 within
5 steps and by segmentation covering:

- ``segment``: the detector's offline MAP segmentation of the whole series;
- ``online``: the detector's online change criterion (changes located at ``changepoint_at``);
- ``map-drop``: the plain online rule "the MAP run length dropped" (located at its new start).

Missing values are skipped online (the online API takes finite vectors only) and by
``segment``. Every series uses the Normal-Wishart run model, on ``y`` (levels, Nile) or on
its increments ``y_t - y_t-1`` (trend: a slope change is a change of the mean increment).

    python benchmarks/segment_series.py [--seeds 5] [--out results/identification]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sa_agents.situation import MultivariateBOCD, NormalWishart
from sa_agents.situation.metrics import changepoint_f1, covering
from sa_agents.situation.synthetic import realistic_series
from sa_agents.util import write_atomic, write_json_atomic

HAZARD = {"levels": 100.0, "nile": 50.0, "trend": 100.0}
#: offline segments shorter than this are glitches, not situations (spikes, gap edges)
MIN_LENGTH = 3


def detector_for(kind: str, y: np.ndarray):
    """(detector, rows): the run model for a series kind and its rows (NaN kept)."""
    ok = np.isfinite(y)
    if kind == "trend":
        # a change of slope is a change of the mean increment: segment y_t - y_t-1
        X = np.r_[np.nan, np.diff(y)][:, None]
    else:
        X = y[:, None]
    ok = np.isfinite(X[:, 0])
    prior = NormalWishart.from_data(X[ok])
    return MultivariateBOCD(prior, HAZARD[kind], max_run_length=None, prune_mass=1e-8), X


def online(det, X: np.ndarray) -> tuple[list[int], list[int]]:
    """(criterion changes, MAP-drop changes) as row indices of X, missing rows skipped."""
    rows = np.flatnonzero(np.isfinite(X).all(axis=1))
    crit, drop, prev = [], [], 0
    for j, i in enumerate(rows):
        out = det.update(X[i])
        if out.outlier:
            continue
        if out.changepoint:
            crit.append(int(rows[out.changepoint_at]))
        r = out.map_run_length
        if r < prev and j - r + 1 > 0:
            drop.append(int(rows[j - r + 1]))
        prev = r
    return crit, drop


def evaluate(kind: str, seed: int) -> list[dict]:
    s = realistic_series(kind, seed)
    det, X = detector_for(kind, s.y)
    found = {"segment": det.segment(X, min_length=MIN_LENGTH)}
    found["online"], found["map-drop"] = online(det, X)
    out = []
    for method, cps in found.items():
        f1 = changepoint_f1(np.array(s.changepoints), np.array(cps), margin=5)
        out.append({
            "series": kind, "seed": seed, "method": method, "f1": f1["f1"],
            "covering": covering(s.changepoints, cps, len(s.y)), "found": len(cps),
            "true": len(s.changepoints),
        })  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    rows = [r for kind in HAZARD for s in range(args.seeds) for r in evaluate(kind, s)]
    lines = [
        "| series | method | F1 (±5) | covering | changes found / true |",
        "|---|---|---|---|---|",
    ]
    for kind in HAZARD:
        for m in ("segment", "online", "map-drop"):
            rs = [r for r in rows if r["series"] == kind and r["method"] == m]
            f1 = np.mean([r["f1"] for r in rs])
            cov = np.mean([r["covering"] for r in rs])
            found = np.mean([r["found"] for r in rs])
            lines.append(f"| {kind} | {m} | {f1:.2f} | {cov:.2f} | {found:.1f} / {rs[0]['true']} |")
    table = "\n".join(lines)
    print(table)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        cmd = f"python benchmarks/segment_series.py --seeds {args.seeds} --out {args.out}"
        write_json_atomic(args.out / "series.json", {"command": cmd, "rows": rows})
        text = f"Command: `{cmd}`\n\n{table}\n"
        write_atomic(args.out / "series.md", lambda f: f.write(text), binary=False)


if __name__ == "__main__":
    main()
