"""Quickstart: stream a synthetic switching signal through the situation identifier.

A seeded 26-D stream (the ground robot's situation-vector size) visits four hidden
"situations" in random order. The identifier sees only the vectors; it detects changepoints
online, builds its library, and then, frozen, labels a second stream of the same situations.
Prints detected changes against the truth and the detection metrics. Then the dynamics
filter identifier (``DynamicsIdentifier``: dynamics models learned without labels + a
sticky-HMM filter) on a switching linear system, learned on one stream and frozen on another.

    python examples/quickstart.py [--seed 0] [--segments 16] [--filter-steps 3000]
"""

from __future__ import annotations

import argparse

import numpy as np

from sa_agents.situation import SituationIdentifier
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.metrics import (
    changepoint_f1,
    detection_lags,
    normalized_mutual_information,
)
from sa_agents.situation.stream import feed_stream
from sa_agents.situation.synthetic import switching_linear_system, switching_stream


def bocd_demo(seed: int, segments: int, tau: float) -> dict:
    """The paper's identifier (joint BOCD + library) on a switching Gaussian stream."""
    d = 26
    train = switching_stream(d=d, seed=seed, n_segments=segments)
    test = switching_stream(d=d, seed=seed, n_segments=max(2, 3 * segments // 4),
                            sequence_seed=seed + 1)  # fmt: skip
    ident = SituationIdentifier(d, tau=tau, min_support=40)
    learned = feed_stream(ident, train.X)  # training mode: the library grows
    print(f"training stream: {len(train.X)} vectors, d = {d}, 4 hidden situations")
    print(f"{'true change':>12} {'detected at':>12} {'declared at':>12}")
    for c in train.changepoints:
        hit = [(lo, de) for lo, de in zip(learned.located, learned.declared, strict=True)
               if abs(lo - c) <= 10]  # fmt: skip
        loc, dec = hit[0] if hit else ("missed", "")
        print(f"{c:>12} {loc!s:>12} {dec!s:>12}")
    false = [int(lo) for lo in learned.located if min(abs(lo - train.changepoints)) > 10]
    print(f"false alarms: {false or 'none'}")
    print(f"situations discovered: {len(ident.library)}")
    f1 = changepoint_f1(train.changepoints, learned.located, margin=10)
    lags = detection_lags(train.changepoints, learned.declared, learned.located, margin=10)

    ident.set_training(False)
    frozen = feed_stream(ident, test.X)
    test_f1 = changepoint_f1(test.changepoints, frozen.located, margin=10)
    scores = {
        "train_f1": f1["f1"],
        "train_nmi": normalized_mutual_information(train.labels, learned.ids),
        "test_f1": test_f1["f1"],
        "test_nmi": normalized_mutual_information(test.labels, frozen.ids),
    }
    print("\n| stream | changepoint F1 (±10) | median lag [steps] | NMI(ids, truth) |")
    print("|---|---|---|---|")
    print(f"| training | {scores['train_f1']:.2f} | {np.nanmedian(lags):.0f} | "
          f"{scores['train_nmi']:.2f} |")  # fmt: skip
    print(f"| test, library frozen | {scores['test_f1']:.2f} | - | {scores['test_nmi']:.2f} |")
    return scores


def filter_demo(seed: int, steps: int) -> dict:
    """The dynamics filter identifier: regimes of y = (B + D_k)^T z + c_k + e_k."""
    train = switching_linear_system(n=steps, seed=seed)
    test = switching_linear_system(n=max(steps // 2, 200), seed=seed + 1)
    d, ni = train.X.shape[1], train.n_inputs
    ident = DynamicsIdentifier(d, ni, hazard_lambda=60.0, warmup=100, refit_every=800)
    scores = {}
    for name, s in (("training", train), ("test, frozen", test)):
        ids = feed_stream(ident, s.X, s.episodes).ids
        if name == "training":
            ident.set_training(False)  # a last EM refit, then frozen
        scores[name] = normalized_mutual_information(s.labels, ids)
        print(f"dynamics filter, {name}: {len(ident)} situations, NMI {scores[name]:.2f}")
    return scores


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--segments", type=int, default=16, help="segments in the training stream")
    ap.add_argument("--tau", type=float, default=8.0, help="novelty threshold (avg Mahalanobis)")
    ap.add_argument("--filter-steps", type=int, default=3000, help="filter demo's training rows")
    args = ap.parse_args(argv)
    return {
        "bocd": bocd_demo(args.seed, args.segments, args.tau),
        "filter": filter_demo(args.seed, args.filter_steps),
    }


if __name__ == "__main__":
    main()
