"""Soak test of the BOCD detector: 10^6 steps of heavy-tailed data with gross outliers.

Student-t (1.5 dof, infinite variance) noise in 2-D, with a level shift every 5,000 steps
and, at 0.2 % of the steps, a gross outlier of magnitude 1e4-1e12. The detector must never
produce a non-finite run-length posterior; gross outliers are reported (``outlier=True``)
and left out. ``tests/situation/test_bocd_robust_segment.py`` runs an 8,000-step version.

    python benchmarks/soak_bocd.py              # 10^6 steps, a few minutes on one core
    python benchmarks/soak_bocd.py --steps 100000
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from printed import tee_stdout

from sa_agents.situation import MultivariateBOCD, NormalWishart


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="also write the printed tables here (text)")
    args = ap.parse_args()
    with tee_stdout(args.out):
        torch.set_num_threads(1)
        rng = np.random.default_rng(args.seed)
        prior = NormalWishart(np.zeros(2), kappa=0.5, nu=5.0, scale=np.eye(2) * 3.0)
        det = MultivariateBOCD(prior, hazard_lambda=200.0, max_run_length=100, prune_mass=1e-8)
        t0, outliers, changes, chunk = time.time(), 0, 0, 10_000
        for start in range(0, args.steps, chunk):
            X = rng.standard_t(1.5, size=(chunk, 2)) + 5.0 * ((start // 5000) % 2)
            gross = rng.random(chunk) < 0.002
            mag = 10.0 ** rng.uniform(4, 12, size=(int(gross.sum()), 1))
            X[gross] = rng.choice([-1.0, 1.0], size=(int(gross.sum()), 2)) * mag
            for x in X:
                step = det.update(x)
                outliers += step.outlier
                changes += step.changepoint
            if not np.all(np.isfinite(det.run_length_posterior)):
                raise SystemExit(f"non-finite posterior after {start + chunk} steps")
        print(
            f"{args.steps} steps in {time.time() - t0:.0f} s: posterior finite throughout, "
            f"{outliers} gross outliers left out, {changes} changes declared"
        )


if __name__ == "__main__":
    main()
