"""How well the situation identifier finds each env's hidden condition, against info["latent"].

Drives each env with its platform's exploratory policy (``sa_envs.exploration.explorer_for``:
piecewise-constant commands for the ground robot and the boat, attitude and altitude hold
around the platform's hover thrust for the quadrotor), feeds the situation vectors through
the identifier (training mode, library growing) in the one episode loop, and scores, over
the whole stream: changepoint F1 within +-10 steps of the true switches, median detection
lag, and the normalized mutual information between situation ids and the true condition.
The same run as ``sa-compare detect`` (:func:`baselines.compare.experiments.detection_scores`:
episode ``e`` reset with seed ``1000 seed + e``), at any length and for every ID.

    python benchmarks/detect_envs.py [--steps 3000] [--ids sa_envs/QuadX-GatesWind-E3-v0,...]
        [--detectors joint,conditional,dynamics]

``joint`` and ``conditional`` are the two detectors with the paper's settings; ``dynamics`` is
the preset of ``identifier_defaults(env_id, "dynamics")`` (conditional detector on the state
entries the hidden condition acts on, residual library).
"""

from __future__ import annotations

import argparse

import sa_envs
from baselines.compare.experiments import DETECTORS, detection_scores
from sa_agents.util import write_json_atomic


def measure(env_id: str, steps: int, seed: int, detector: str = "joint") -> dict:
    """One detector on one env's exploratory stream: the table's row."""
    if detector not in DETECTORS:
        raise ValueError(f"detector must be one of {DETECTORS}, got {detector!r}")
    sc = detection_scores(env_id, detector, steps, seed)
    return {
        "env": env_id,
        "detector": detector,
        "steps": steps,
        **{k: v for k, v in sc.items() if k != "detections"},
        "detected": sc["detections"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ids", default=",".join(sa_envs.ENV_IDS))
    ap.add_argument("--detectors", default="joint,conditional,dynamics")
    ap.add_argument(
        "--out", "--json", dest="json", default=None, help="also write the rows to this JSON file"
    )
    args = ap.parse_args()
    rows = [
        measure(env_id, args.steps, args.seed, det)
        for env_id in args.ids.split(",")
        for det in args.detectors.split(",")
    ]
    print(
        "| env | detector | true switches | detected | precision | recall | F1 (+-10) | "
        "median lag | situations | NMI |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        lag = "-" if r["median_lag"] is None else f"{r['median_lag']:.0f}"
        print(
            f"| `{r['env']}` | {r['detector']} | {r['true_switches']} | {r['detected']} | "
            f"{r['precision']:.2f} | {r['recall']:.2f} | {r['f1']:.2f} | {lag} | "
            f"{r['situations']} | {r['nmi']:.2f} |"
        )
    if args.json:
        print("wrote", write_json_atomic(args.json, rows))


if __name__ == "__main__":
    main()
