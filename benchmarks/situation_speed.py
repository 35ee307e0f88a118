"""Per-step cost of the situation core, every comparison in one process (ratios meaningful
on a noisy shared machine).

1. The multivariate BOCD against a plain batched-numpy O(R d^3) version (the reference
   keeps each hypothesis' scale T and evaluates the Student-t predictive with a batched
   Cholesky factorisation every step, what a direct implementation does).
2. ``--identifiers``: one identifier step at d = 28 (the quadrotor's vectors): the paper's
   :class:`SituationIdentifier` (joint BOCD, 300 run lengths) against the
   :class:`DynamicsIdentifier` with 10 situations, frozen (test phase: the filter only) and
   training (the pruned conditional BOCD as well; EM refits not included).

    python benchmarks/situation_speed.py [--steps 600] [--repeats 5] [--identifiers]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only contend

import argparse
import platform
import time

import numpy as np
from printed import tee_stdout
from scipy.special import gammaln

from sa_agents.situation import MultivariateBOCD, NormalWishart, SituationIdentifier
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.stream import feed_stream
from sa_agents.situation.synthetic import switching_linear_system, switching_stream


class NaiveBOCD:
    """Same model and recursion, O(R d^3) per step: batched Cholesky of every predictive shape."""

    def __init__(self, prior: NormalWishart, hazard_lambda: float, max_run_length: int):
        self.p, self.h, self.R = prior, 1.0 / hazard_lambda, max_run_length
        d = prior.dim
        self.mu = prior.mu[None].copy()
        self.T = prior.scale[None].copy()
        self.k = np.array([prior.kappa])
        self.nu = np.array([prior.nu])
        self.logp = np.array([0.0])
        self.d = d

    def update(self, x: np.ndarray) -> np.ndarray:
        d = self.d
        df = self.nu - d + 1
        shape = self.T * ((self.k + 1) / (self.k * df))[:, None, None]
        L = np.linalg.cholesky(shape)
        z = np.linalg.solve(L, (x - self.mu)[:, :, None])[:, :, 0]
        logdet = 2 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1)
        lp = (
            gammaln((df + d) / 2)
            - gammaln(df / 2)
            - 0.5 * d * np.log(df * np.pi)
            - 0.5 * logdet
            - 0.5 * (df + d) * np.log1p((z * z).sum(1) / df)
        )
        j = self.logp + lp
        m = j.max()
        ev = m + np.log(np.exp(j - m).sum())
        D = x - self.mu
        T = self.T + (self.k / (self.k + 1))[:, None, None] * D[:, :, None] * D[:, None, :]
        mu = self.mu + D / (self.k + 1)[:, None]
        logp = np.concatenate([[np.log(self.h)], j + np.log1p(-self.h) - ev])
        self.mu = np.concatenate([self.p.mu[None], mu])
        self.T = np.concatenate([self.p.scale[None], T])
        self.k = np.concatenate([[self.p.kappa], self.k + 1])
        self.nu = np.concatenate([[self.p.nu], self.nu + 1])
        if len(logp) > self.R + 1:
            logp[-2] = np.logaddexp(logp[-2], logp[-1])
            logp, self.mu, self.T = logp[:-1], self.mu[:-1], self.T[:-1]
            self.k, self.nu = self.k[:-1], self.nu[:-1]
        self.logp = logp
        return np.exp(logp)


def time_per_step(det, X: np.ndarray, burn_in: int) -> float:
    for x in X[:burn_in]:
        det.update(x)
    t0 = time.perf_counter()
    for x in X[burn_in:]:
        det.update(x)
    return (time.perf_counter() - t0) / (len(X) - burn_in)


def time_identifier(ident, X: np.ndarray) -> float:
    t0 = time.perf_counter()
    for x in X:
        ident.step(x)
    return (time.perf_counter() - t0) / len(X)


def bench_identifiers(steps: int, repeats: int) -> None:
    """Paper identifier vs dynamics identifier (10 situations), d = 28, same stream."""
    sysm = switching_linear_system(n=4000 + steps, n_inputs=16, q=12, n_regimes=10, seed=0)
    X = sysm.X
    select = list(range(16)) + [25, 26, 27]  # the regressors and three targets
    dyn = DynamicsIdentifier(
        28, 16, select=select, n_situations=10, max_situations=10, refit_every=2000,
        refit_min=2000, em_restarts=0,
    )  # fmt: skip
    feed_stream(dyn, X[:4000], sysm.episodes[:4000])
    dyn.set_training(False)
    paper = SituationIdentifier(28)
    for x in X[:4000]:
        paper.step(x)
    rows = {"paper (SituationIdentifier)": [], "dynamics, frozen": [], "dynamics, training": []}
    test = X[4000:]
    for _ in range(repeats):
        rows["paper (SituationIdentifier)"].append(time_identifier(paper, test))
        dyn.set_training(False)
        rows["dynamics, frozen"].append(time_identifier(dyn, test))
        dyn.training = True  # timing only: no refit is triggered within the stream
        dyn.library.unfreeze()
        rows["dynamics, training"].append(time_identifier(dyn, test))
        dyn.training = False
    print(f"identifier step, d = 28, {len(dyn)} situations in the dynamics library:")
    base = np.median(rows["paper (SituationIdentifier)"])
    for name, v in rows.items():
        m = np.median(v)
        print(f"  {name:<30} {m * 1e3:7.3f} ms/step  ({m / base:.2f} x the paper's)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600, help="timed steps per run")
    ap.add_argument("--repeats", type=int, default=5, help="runs per setting (median reported)")
    ap.add_argument("--identifiers", action="store_true", help="only the identifier comparison")
    ap.add_argument("--out", help="also write the printed tables here (text)")
    args = ap.parse_args()
    with tee_stdout(args.out):
        print(f"machine: {platform.processor() or platform.machine()}, numpy {np.__version__}")
        if args.identifiers:
            bench_identifiers(args.steps, args.repeats)
            return
        print(f"{'d':>3} {'R':>4} {'ours ms/step':>13} {'naive ms/step':>14} {'ratio':>6}")
        for d in (26, 28):
            for R in (100, 300):
                stream = switching_stream(d=d, n_segments=40, seed=0).X
                X = stream[: R + args.steps]
                prior = NormalWishart.from_data(stream[: 2 * d])
                ours, naive = [], []
                for _ in range(args.repeats):
                    ours.append(time_per_step(MultivariateBOCD(prior, 60.0, R), X, R))
                    naive.append(time_per_step(NaiveBOCD(prior, 60.0, R), X, R))
                o, n = np.median(ours) * 1e3, np.median(naive) * 1e3
                print(f"{d:>3} {R:>4} {o:>13.3f} {n:>14.3f} {o / n:>6.2f}")


if __name__ == "__main__":
    main()
