"""Does the identifier recover the hidden condition? Held-out NMI, changepoint F1 and the oracle.

For each env and evaluation seed k: the unsupervised :class:`DynamicsIdentifier` learns online
(training mode) on an exploratory training stream (env seeds from 1000 k), is saved,
reloaded frozen and run on a held-out test stream (env seeds from 1000 k + 500; streams from
``benchmarks/identification_streams.py``, cached). Scored on the test stream against
``info["latent"]``: NMI of the filtered ids (every row), changepoint precision / recall / F1
within 10 steps and the median lag (true switches inside episodes; resets are not
switches). Beside it, the oracle (the same entries fitted on the training labels, the same
filter; :func:`~sa_agents.situation.oracle.ceiling_report`) and the pooled / filtered / true
one-step MSE.

Settings: the platform's ``filter`` identifier preset (``env.unwrapped.platform``), chosen on
the tuning seed 9, never on the evaluation seeds 0-2: 3 vs 4 situations (quadrotor E3 / E2
NMI 0.55 / 0.56 at 3, 0.60 / 0.61 at 4; boat 0.37 at 3, 0.33 at 4) and the filter's
``confirm`` (5 on the quadrotor, the longest with a median lag <= 5: F1 0.73 / 0.77, lag 4;
10 on the boat, whose switches cross-fade over ~20 steps). Then (issue 12, E2's false
changepoints; tuning seed 9 only): ``merge_below=2.0`` (regimes the filter separates by
fewer nats per step are merged: E2 NMI 0.61 -> 0.69, F1 0.78 -> 0.85 with 3 entries; E3 and
the boat unchanged, nothing merges) and, on the quadrotor, ``confirm_prob=0.9`` (a change
needs the new MAP's posterior >= 0.9: E3 F1 0.75 -> 0.79, lag 4; on the boat 0.33 -> 0.31,
so not there). ``--set`` overrides them.

    python benchmarks/identify_hidden.py --env sa_envs/QuadX-GatesWind-E3-v0 --seeds 0 1 2 \\
        --out results/identification
    python benchmarks/identify_hidden.py --seeds 9 --set '{"n_situations": 3}'   # tuning
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only contend
import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from identification_streams import train_test  # noqa: E402

from sa_agents.situation.dynamics_identifier import DynamicsIdentifier  # noqa: E402
from sa_agents.situation.features import TransitionFeaturizer  # noqa: E402
from sa_agents.situation.metrics import (  # noqa: E402
    changepoint_f1,
    detection_lags,
    normalized_mutual_information,
)
from sa_agents.situation.oracle import ceiling_report  # noqa: E402
from sa_agents.situation.stream import feed_stream  # noqa: E402
from sa_agents.util import write_atomic, write_json_atomic
from sa_agents.wrappers import identifier_defaults  # noqa: E402

DEFAULT_ENVS = (
    "sa_envs/QuadX-GatesWind-E3-v0",
    "sa_envs/QuadX-GatesWind-E2-v0",
    "sa_envs/ASV-LakeWaves-v0",
)


def vectors(stream, featurizer: TransitionFeaturizer) -> np.ndarray:
    rows = zip(stream.states, stream.actions, stream.next_states, strict=True)
    return np.array([featurizer(s, a, s2) for s, a, s2 in rows])


def run(ident: DynamicsIdentifier, X: np.ndarray, episodes: np.ndarray) -> dict:
    """Feed a stream; ids after each row, and declared / located changepoints."""
    out = feed_stream(ident, X, episodes)
    return {"ids": out.ids, "declared": out.declared, "located": out.located}


def true_switches(latents: np.ndarray, episodes: np.ndarray) -> np.ndarray:
    same = episodes[1:] == episodes[:-1]
    return np.flatnonzero((latents[1:] != latents[:-1]) & same) + 1


def evaluate(env_id: str, seed: int, args, overrides: dict) -> dict:
    import sa_envs

    train, test = train_test(env_id, seed, args.train_steps, args.test_steps)
    platform = sa_envs.platform_for(env_id)
    config = identifier_defaults(env_id, "filter").replace(seed=seed, **overrides)
    feat = config.featurizer(platform, train.action_dim)
    config = config.resolve(config.featurizer(platform), feat)
    Xtr, Xte = vectors(train, feat), vectors(test, feat)
    ident = DynamicsIdentifier(
        feat.dim, config=config,
        metadata={"platform": platform.name, "featurizer_dim": feat.dim,
                  "state_layout": list(platform.state_layout.names)},
    )  # fmt: skip
    sel, ni = list(ident.config.select), ident.n_inputs
    # for each target, its previous value among the selected regressors (MSE of the change)
    # (None where the regressors do not hold them, as for inverse dynamics: MSE of the value)
    prev_cols = [c - feat.input_dim for c in sel[ni:]]
    prev = [sel.index(c) for c in prev_cols] if set(prev_cols) <= set(sel[:ni]) else None
    t0 = time.time()
    tr = run(ident, Xtr, train.episodes)
    ident.set_training(False)  # the last refit, then frozen
    t_train = time.time() - t0
    with tempfile.TemporaryDirectory() as d:
        path = ident.save(Path(d) / "library.npz")
        frozen = DynamicsIdentifier.load(path, training=False, platform=platform.name)
    t0 = time.time()
    te = run(frozen, Xte, test.episodes)
    t_test = time.time() - t0
    cps = true_switches(test.latents, test.episodes)
    f1 = changepoint_f1(cps, te["located"], margin=10)
    lags = detection_lags(cps, te["declared"], te["located"], margin=10)
    oracle = ceiling_report(
        Xtr[:, sel], train.latents, Xte[:, sel], test.latents, ni,
        train_episodes=train.episodes, test_episodes=test.episodes, target_previous=prev,
    )  # fmt: skip
    return {
        "env": env_id,
        "seed": seed,
        "situations": len(frozen),
        "nmi_train": normalized_mutual_information(tr["ids"], train.latents),
        "nmi_test": normalized_mutual_information(te["ids"], test.latents),
        "true_switches": int(len(cps)),
        "detections": int(len(te["located"])),
        "precision": f1["precision"],
        "recall": f1["recall"],
        "f1": f1["f1"],
        "median_lag": float(np.nanmedian(lags)) if np.isfinite(lags).any() else None,
        "oracle_nmi": oracle["nmi"],
        "oracle_accuracy": oracle["accuracy"],
        "oracle_steps_to_identify": oracle["steps_to_identify"],
        "mse_pooled": oracle["mse_pooled"],
        "mse_filtered_oracle": oracle["mse_filtered"],
        "mse_true": oracle["mse_true"],
        "train_ms_per_step": 1000 * t_train / len(Xtr),
        "test_ms_per_step": 1000 * t_test / len(Xte),
        "settings": {
            k: v for k, v in ident.config.own_settings().items() if k not in ("select", "n_inputs")
        },
        "targets": [feat.names[c] for c in sel[ni:]],
    }


def table(rows: list[dict]) -> str:
    keys = ("nmi_test", "oracle_nmi", "f1", "precision", "recall", "median_lag", "situations")
    lines = [
        "| env | seeds | NMI (unsupervised) | NMI (oracle) | changepoint F1 (±10) | precision "
        "| recall | median lag | situations |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for env in dict.fromkeys(r["env"] for r in rows):
        rs = [r for r in rows if r["env"] == env]
        cells = []
        for k in keys:
            v = np.array([np.nan if r[k] is None else r[k] for r in rs], dtype=float)
            cells.append(
                f"{np.nanmean(v):.2f} ± {np.nanstd(v):.2f}" if len(v) > 1 else f"{v[0]:.2f}"
            )
        seeds = ",".join(str(r["seed"]) for r in rs)
        lines.append(f"| {env.split('/')[-1]} | {seeds} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", nargs="+", default=list(DEFAULT_ENVS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--train-steps", type=int, default=6000)
    ap.add_argument("--test-steps", type=int, default=3000)
    ap.add_argument("--set", type=json.loads, default={}, help="JSON settings overrides")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    rows = []
    for env_id in args.env:
        for s in args.seeds:
            r = evaluate(env_id, s, args, args.set)
            rows.append(r)
            print(
                f"{env_id} seed {s}: NMI {r['nmi_test']:.3f} (train {r['nmi_train']:.3f}, "
                f"oracle {r['oracle_nmi']:.3f}), F1 {r['f1']:.2f} (P {r['precision']:.2f} "
                f"R {r['recall']:.2f}), lag {r['median_lag']}, {r['situations']} situations, "
                f"{r['train_ms_per_step']:.2f} / {r['test_ms_per_step']:.2f} ms/step",
                flush=True,
            )
    print(table(rows))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        cmd = "python " + " ".join(sys.argv)
        write_json_atomic(args.out / "results.json", {"command": cmd, "rows": rows})
        text = f"Command: `{cmd}`\n\n{table(rows)}\n"
        write_atomic(args.out / "table.md", lambda f: f.write(text), binary=False)


if __name__ == "__main__":
    main()
