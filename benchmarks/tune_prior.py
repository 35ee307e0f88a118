"""How the detector's data-driven prior was chosen: changepoint F1 and false alarms per setting.

For each prior setting (where E[Sigma] comes from, how many covariance pseudo-observations m,
the mean strength kappa) it runs MultivariateBOCD on seeded d = 26 piecewise-Gaussian
switching streams (F1 within 10 steps) and on iid streams (false alarms). The defaults of
``NormalWishart.from_data`` are the row ``differences, m = 2d, kappa = 0.1``.

    python benchmarks/tune_prior.py [--seeds 3] [--iid-steps 600] [--out tune_prior.json]
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from sa_agents.situation import MultivariateBOCD, NormalWishart
from sa_agents.situation.metrics import changepoint_f1
from sa_agents.situation.synthetic import switching_stream
from sa_agents.util import write_json_atomic

D, WARMUP = 26, 52


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="streams of each kind: seeds 0..N-1")
    parser.add_argument("--iid-steps", type=int, default=600, help="length of each iid stream")
    parser.add_argument("--out", help="also write the rows here (JSON)")
    args = parser.parse_args(argv)
    streams = [
        switching_stream(d=D, seed=seed, separation=sep)
        for seed in range(args.seeds)
        for sep in (1.0, 0.5)
    ]
    iid = []
    for seed in range(args.seeds):
        rng = np.random.default_rng(seed + 5)
        mix = np.eye(D) + (seed % 2) * 0.3 * rng.normal(size=(D, D))
        iid.append(rng.normal(size=(args.iid_steps, D)) @ mix)
    rows = []
    print(f"{'E[Sigma] from':>13} {'m':>3} {'kappa':>5} {'mean F1':>7} {'min F1':>6} {'alarms':>6}")
    settings = itertools.product(("differences", "sample"), (1, 13, 52), (0.1, 1.0))
    for scale_from, m, kappa in settings:
        cfg = {"kappa": kappa, "nu": D + 1 + m, "scale_from": scale_from}
        f1 = []
        for s in streams:
            det = MultivariateBOCD(NormalWishart.from_data(s.X[:WARMUP], **cfg), 60.0)
            found = [st.changepoint_at for st in map(det.update, s.X) if st.changepoint]
            f1.append(changepoint_f1(s.changepoints, found, margin=10)["f1"])
        alarms = 0
        for X in iid:
            det = MultivariateBOCD(NormalWishart.from_data(X[:WARMUP], **cfg), 60.0)
            alarms += sum(st.changepoint for st in map(det.update, X))
        print(f"{scale_from:>13} {m:>3} {kappa:>5} {np.mean(f1):>7.2f} {min(f1):>6.2f} {alarms:>6}")
        rows.append(
            {"scale_from": scale_from, "m": m, "kappa": kappa, "mean_f1": float(np.mean(f1)),
             "min_f1": float(min(f1)), "false_alarms": int(alarms)}
        )  # fmt: skip
    if args.out:
        print("wrote", write_json_atomic(args.out, rows))
    return rows


if __name__ == "__main__":
    main()
