"""Benchmark validity: does each env's hidden condition matter, and can it be identified?

For every env ID (default: all nine) the platform's exploratory policy drives a training
stream (env seeds from ``1000 * seed``) and a held-out stream (env seeds from
``1000 * seed + 500``: other episodes, switch times and start poses). On them:

- **feel test**: the segment-level permutation test of :mod:`baselines.validity` on the
  held-out stream; per-step features are the change of the state features
  ``f(s_t) - f(s_{t-1})`` (positions dropped, angles as sine and cosine: what the situation
  vector holds) and the residual of ``f(s_t)`` from one least-squares model on
  ``[f(s_{t-1}), a_t]`` fitted to the whole stream without labels (it removes what the
  commands explain, so what is left is what the condition adds); segments are summarised by
  mean and spread;
- **oracle ceiling** (:func:`sa_agents.situation.oracle.ceiling_report`, the one
  implementation shared with the identification study): one conditional dynamics model per
  true condition fitted on the training stream's labels, a sticky-HMM forward filter over
  them on the held-out stream: online accuracy, NMI and median steps to identify a switch;
- **one-step MSE** of the targets given the regressors, each target's error divided by the
  variance of its one-step change (or of its value, where the regressors do not hold its
  previous value) and averaged: one pooled model, the condition models mixed by the
  filter's causal belief, and the true condition's model.

Oracle models and MSE use the columns of the platform's ``filter`` identifier preset (the
entries the hidden condition acts on, regressed on ``[f(s_{t-1}), a]`` or, for the ground
robot, its motor efforts on the inverse-dynamics regressors of :mod:`sa_envs.ugv.regressors`):
the entries the identifier itself models.

Writes ``<out>/validity.json`` (rows, the command, versions) and ``<out>/table.md``.

    python benchmarks/validity_report.py                                   # all nine IDs
    python benchmarks/validity_report.py --ids sa_envs/UGV-Terrain-D1-v0 --train-steps 2000
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

import sa_envs
from baselines.validity import permutation_test
from sa_agents.pets.buffer import TransitionDataset, collect
from sa_agents.situation.oracle import ceiling_report
from sa_agents.util import write_atomic, write_json_atomic
from sa_agents.wrappers import identifier_defaults
from sa_envs.exploration import explorer_for

#: Steps per episode of the streams: several hidden switches per episode for the quadrotor
#: and the boat. The ground robot under exploratory driving stays ~100-200 steps on one
#: surface patch, so its episodes are shorter (each start is a new place, a new segment)
#: and its streams longer, for as many segments as the others.
EPISODE_CAP = {"QuadX": 400, "ASV": 400, "UGV": 150}
#: (training, held-out) transitions per platform.
STREAM_STEPS = {"QuadX": (3000, 1500), "ASV": (3000, 1500), "UGV": (6000, 6000)}


def episode_cap(env_id: str) -> int:
    return next(n for key, n in EPISODE_CAP.items() if key in env_id)


def stream_steps(env_id: str) -> tuple[int, int]:
    return next(n for key, n in STREAM_STEPS.items() if key in env_id)


def stream(env_id: str, steps: int, seed: int) -> TransitionDataset:
    """Exploratory transitions from env seeds ``seed, seed + 1, ...`` (one per episode)."""
    return collect(
        env_id,
        steps,
        policy=explorer_for(env_id),
        seed=seed,
        max_episode_steps=episode_cap(env_id),
    )


def featurizer_for(env_id: str, action_dim: int):
    """The featurizer the platform's ``filter`` identifier preset selects its columns from."""
    return identifier_defaults(env_id, "filter").featurizer(
        sa_envs.platform_for(env_id), action_dim
    )


def situation_vectors(ds: TransitionDataset, feat) -> np.ndarray:
    """``[f(s_{t-1}); a; f(s_t)]`` of every row."""
    rows = zip(ds.states, ds.actions, ds.next_states, strict=True)
    return np.array([feat(s, a, s2) for s, a, s2 in rows])


def felt_features(X: np.ndarray, feat) -> np.ndarray:
    """Per-step ``[f(s_t) - f(s_{t-1}), residual of f(s_t) from a pooled linear model]`` on
    ``[f(s_{t-1}), a]`` (never on a platform's extra regressors: the test asks what the
    state feels, whatever model the identifier uses)."""
    extra = getattr(feat, "regressor_columns", [])
    X = np.delete(X, extra, axis=1)
    feat = getattr(feat, "base", feat)
    n, ni = feat.state_feature_dim, feat.input_dim
    Z = np.hstack([X[:, :ni], np.ones((len(X), 1))])
    now = X[:, ni:]
    coef, *_ = np.linalg.lstsq(Z, now, rcond=None)
    return np.hstack([now - X[:, :n], now - Z @ coef])


def oracle_columns(env_id: str, feat) -> tuple[list[int], int, list[int] | None, tuple]:
    """(columns of x the oracle models, how many of them are regressors, the position among
    them of each target's previous value or None where they do not hold it, target names):
    the columns of the platform's ``filter`` identifier preset, the ones the identifier
    models."""
    cfg = identifier_defaults(env_id, "filter")
    sel = list(cfg.select or range(feat.dim))
    ni = cfg.n_inputs or feat.input_dim
    targets = tuple(feat.names[c] for c in sel[ni:])
    try:
        previous = [sel[:ni].index(c) for c in feat.previous_columns(targets)]
    except ValueError:  # e.g. inverse dynamics: the regressors hold no previous target
        previous = None
    return sel, ni, previous, targets


def env_row(env_id: str, train_steps: int, test_steps: int, seed: int, permutations: int) -> dict:
    """Feel test, oracle ceiling and one-step MSE for one env."""
    t0 = time.perf_counter()
    train = stream(env_id, train_steps, 1000 * seed)
    test = stream(env_id, test_steps, 1000 * seed + 500)
    feat = featurizer_for(env_id, train.action_dim)
    X_train, X_test = situation_vectors(train, feat), situation_vectors(test, feat)
    collect_s = time.perf_counter() - t0
    feel = permutation_test(
        felt_features(X_test, feat),
        test.latents,
        test.episodes,
        permutations=permutations,
        seed=seed,
    )
    names = feat.state_feature_names
    columns = [f"mean d{n}" for n in names] + [f"mean residual {n}" for n in names]
    columns += [f"std {c[5:]}" for c in columns]
    sel, n_inputs, previous, targets = oracle_columns(env_id, feat)
    ceiling = ceiling_report(
        X_train[:, sel],
        train.latents,
        X_test[:, sel],
        test.latents,
        n_inputs,
        train_episodes=train.episodes,
        test_episodes=test.episodes,
        target_previous=previous,
    )
    return {
        "env": env_id,
        "seed": seed,
        "train_steps": len(train),
        "test_steps": len(test),
        "conditions_seen": sorted(int(v) for v in np.unique(test.latents)),
        "permutation_p": feel.p_value,
        "permutation_statistic": feel.statistic,
        "permutation_column": columns[feel.column],
        "segments": feel.segments,
        "state_features": list(names),
        "oracle_targets": list(targets),
        "oracle_inputs": [feat.names[c] for c in sel[:n_inputs]],
        "mse_of": "change" if previous is not None else "value",
        **{f"oracle_{k}": v for k, v in ceiling.items()},
        "collect_s": collect_s,
        "total_s": time.perf_counter() - t0,
    }


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "-"
    return f"{v:.{digits}g}" if isinstance(v, float) else str(v)


def table(rows: list[dict]) -> str:
    head = (
        "| env | permutation p (column) | oracle accuracy | oracle NMI | steps to identify "
        "(identified) | MSE pooled | MSE filtered | MSE true | true vs pooled |"
    )
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        gain = 1.0 - r["oracle_mse_true"] / r["oracle_mse_pooled"]
        lines.append(
            f"| {r['env'].removeprefix('sa_envs/')} | {r['permutation_p']:.3f} "
            f"({r['permutation_column']}) | {r['oracle_accuracy']:.2f} | {r['oracle_nmi']:.2f} | "
            f"{_fmt(r['oracle_steps_to_identify'])} ({_fmt(r['oracle_identified'], 2)}) | "
            f"{r['oracle_mse_pooled']:.3f} | {r['oracle_mse_filtered']:.3f} | "
            f"{r['oracle_mse_true']:.3f} | {-100 * gain:+.0f}% |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ids", default=",".join(sa_envs.ENV_IDS))
    p.add_argument("--train-steps", type=int, help="default: per platform, STREAM_STEPS")
    p.add_argument("--test-steps", type=int, help="default: per platform, STREAM_STEPS")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--permutations", type=int, default=999)
    p.add_argument("--out", default="results/validity")
    args = p.parse_args(argv)
    rows = []
    for env_id in args.ids.split(","):
        n_train, n_test = stream_steps(env_id)
        row = env_row(
            env_id,
            args.train_steps or n_train,
            args.test_steps or n_test,
            args.seed,
            args.permutations,
        )
        print(
            f"{env_id}: p {row['permutation_p']:.3f} ({row['permutation_column']}), "
            f"oracle NMI {row['oracle_nmi']:.2f}, MSE pooled/filtered/true "
            f"{row['oracle_mse_pooled']:.3f}/{row['oracle_mse_filtered']:.3f}/"
            f"{row['oracle_mse_true']:.3f} [{row['total_s']:.0f} s]",
            flush=True,
        )
        rows.append(row)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import torch

    doc = {
        "command": " ".join(["python", *sys.argv]),
        "machine": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "rows": rows,
    }
    write_json_atomic(out / "validity.json", doc)
    md = table(rows)
    write_atomic(out / "table.md", lambda f: f.write(md), binary=False)
    print(table(rows))


if __name__ == "__main__":
    main()
