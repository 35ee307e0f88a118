"""SA-PETS-filter's held-out prediction under the passive-training labellings (the numbers
of results/identification/passive-labels/table.md): the ``predict`` job of ``sa-compare``
with :meth:`SAPETSAgent.train_passive`'s ``labels`` / ``symbols`` set per row.

    python benchmarks/predict_labels.py --env sa_envs/QuadX-GatesWind-E3-v0 --seeds 0 1 2 \\
        [--preset cpu] [--out passive-labels.json]

``sa-compare`` has no option for the labelling, so this sets it by wrapping
``SAPETSAgent.train_passive`` for each row (restored afterwards).
"""

from __future__ import annotations

import argparse
import functools
import time

import torch

from baselines.compare.experiments import Job, predict
from baselines.compare.presets import get_preset
from sa_agents.pets.agent import SAPETSAgent
from sa_agents.util import write_json_atomic

MODES = (("segment", "segment"), ("online", "online"), ("segment", "online"))
"""(labels, symbols) per row."""
KEYS = ("nll", "mse", "mse_normalized", "test_nmi", "situations")


def predict_with_labels(env_id: str, seed: int, labels: str, symbols: str, preset) -> dict:
    """The predict job's scores with passive training under ``labels`` / ``symbols``."""
    original = SAPETSAgent.train_passive
    SAPETSAgent.train_passive = functools.partialmethod(original, labels=labels, symbols=symbols)
    try:
        rows = predict(Job("predict", "SA-PETS-filter", env_id, seed), preset)
    finally:
        SAPETSAgent.train_passive = original
    r = {row["metric"]: row["value"] for row in rows}
    return {k: round(r[k], 5) for k in KEYS}


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", required=True, help="env ID")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--preset", default="cpu", help="sa-compare preset")
    parser.add_argument("--out", help="also write the rows here (JSON)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    preset, out = get_preset(args.preset), []
    for seed in args.seeds:
        for labels, symbols in MODES:
            t0 = time.perf_counter()
            scores = predict_with_labels(args.env, seed, labels, symbols, preset)
            mode = f"labels={labels} symbols={symbols}"
            print(args.env, seed, mode, scores, f"{time.perf_counter() - t0:.0f}s", flush=True)
            out.append(
                {"env": args.env, "seed": seed, "labels": labels, "symbols": symbols, **scores}
            )
            if args.out:
                write_json_atomic(args.out, out)
    return out


if __name__ == "__main__":
    main()
