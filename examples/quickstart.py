"""Quickstart: stream a synthetic switching signal through the situation identifier.

A seeded 26-D stream (the ground robot's situation-vector size) visits four hidden
"situations" in random order. The identifier sees only the vectors; it detects changepoints
online, builds its library, and then, frozen, labels a second stream of the same situations.
Prints detected changes against the truth and the detection metrics. Then the dynamics
filter identifier (``DynamicsIdentifier``: dynamics models learned without labels + a
sticky-HMM filter) on a switching linear system, learned on one stream and frozen on another.

    python examples/quickstart.py [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np
from tqdm import tqdm

from sa_agents.situation import SituationIdentifier
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.metrics import (
    changepoint_f1,
    detection_lags,
    normalized_mutual_information,
)
from sa_agents.situation.stream import feed_stream
from sa_agents.situation.synthetic import switching_linear_system, switching_stream


def run(ident: SituationIdentifier, X: np.ndarray, desc: str):
    ids, declared, located = [], [], []
    for t, x in enumerate(tqdm(X, desc=desc, unit="step", leave=False)):
        out = ident.step(x)
        ids.append(out.id)
        if out.changepoint:
            declared.append(t)
            located.append(out.changepoint_at)
    return np.array(ids), declared, located


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tau", type=float, default=8.0, help="novelty threshold (avg Mahalanobis)")
    args = ap.parse_args()

    d = 26
    train = switching_stream(d=d, seed=args.seed, n_segments=16)
    test = switching_stream(d=d, seed=args.seed, n_segments=12, sequence_seed=args.seed + 1)
    ident = SituationIdentifier(d, tau=args.tau, min_support=40)

    ids, declared, located = run(ident, train.X, "training")
    ident.end_run()
    print(f"training stream: {len(train.X)} vectors, d = {d}, 4 hidden situations")
    print(f"{'true change':>12} {'detected at':>12} {'declared at':>12}")
    for c in train.changepoints:
        hit = [(loc, dec) for loc, dec in zip(located, declared, strict=True) if abs(loc - c) <= 10]
        loc, dec = hit[0] if hit else ("missed", "")
        print(f"{c:>12} {loc!s:>12} {dec!s:>12}")
    false = [loc for loc in located if min(abs(loc - train.changepoints)) > 10]
    print(f"false alarms: {false or 'none'}")
    f1 = changepoint_f1(train.changepoints, located, margin=10)
    lags = detection_lags(train.changepoints, declared, located, margin=10)
    print(f"situations discovered: {len(ident.library)}")

    ident.set_training(False)
    test_ids, _, test_located = run(ident, test.X, "test (frozen)")
    test_f1 = changepoint_f1(test.changepoints, test_located, margin=10)
    print()
    print("| stream | changepoint F1 (±10) | median lag [steps] | NMI(ids, truth) |")
    print("|---|---|---|---|")
    print(
        f"| training | {f1['f1']:.2f} | {np.nanmedian(lags):.0f} | "
        f"{normalized_mutual_information(train.labels, ids):.2f} |"
    )
    print(
        f"| test, library frozen | {test_f1['f1']:.2f} | - | "
        f"{normalized_mutual_information(test.labels, test_ids):.2f} |"
    )

    filter_demo(args.seed)


def filter_demo(seed: int) -> None:
    """The dynamics filter identifier: regimes of y = (B + D_k)^T z + c_k + e_k."""
    train = switching_linear_system(n=3000, seed=seed)
    test = switching_linear_system(n=1500, seed=seed + 1)
    d, ni = train.X.shape[1], train.n_inputs
    ident = DynamicsIdentifier(d, ni, hazard_lambda=60.0, warmup=100, refit_every=800)
    for name, s in (("training", train), ("test, frozen", test)):
        ids = feed_stream(ident, s.X, s.episodes).ids
        if name == "training":
            ident.set_training(False)  # a last EM refit, then frozen
        nmi = normalized_mutual_information(s.labels, np.array(ids))
        print(f"dynamics filter, {name}: {len(ident)} situations, NMI {nmi:.2f}")


if __name__ == "__main__":
    main()
