"""How the detector's data-driven prior was chosen: changepoint F1 and false alarms per setting.

For each prior setting (where E[Sigma] comes from, how many covariance pseudo-observations m,
the mean strength kappa) it runs MultivariateBOCD on seeded d = 26 piecewise-Gaussian
switching streams (F1 within 10 steps) and on iid streams (false alarms). The defaults of
``NormalWishart.from_data`` are the row ``differences, m = 2d, kappa = 0.1``.

    python benchmarks/tune_prior.py
"""

from __future__ import annotations

import itertools

import numpy as np

from sa_agents.situation import MultivariateBOCD, NormalWishart
from sa_agents.situation.metrics import changepoint_f1
from sa_agents.situation.synthetic import switching_stream

D, WARMUP = 26, 52


def main() -> None:
    streams = [
        switching_stream(d=D, seed=seed, separation=sep) for seed in range(3) for sep in (1.0, 0.5)
    ]
    iid = []
    for seed in range(3):
        rng = np.random.default_rng(seed + 5)
        mix = np.eye(D) + (seed % 2) * 0.3 * rng.normal(size=(D, D))
        iid.append(rng.normal(size=(600, D)) @ mix)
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


if __name__ == "__main__":
    main()
