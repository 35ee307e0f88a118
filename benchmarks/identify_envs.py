"""How the ``dynamics`` identifier preset was chosen: detection F1 and identification NMI
against ``info["latent"]`` for a grid of settings, on tuning streams that no evaluation uses.

The streams are those of ``benchmarks/symbol_nll.py`` (same explorers) with ``--seed 9``:
training stream from env seed 9000, test stream from 9500; ``symbol_nll.py`` reports seeds
0-2 (env seeds 0-2500), ``detect_envs.py`` seed 1. For every setting: the identifier runs in
training mode over the training stream, then frozen over the test stream; printed are the
number of situations, NMI(ids, latent) on both streams (ids causal: row t gets the id from
before transition t), changepoint F1 (+-10 steps) on both and the fraction of test rows
without a situation.

    python benchmarks/identify_envs.py                                  # the preset itself
    python benchmarks/identify_envs.py --env sa_envs/QuadX-GatesWind-E3-v0 \\
        --grid '{"tau": [1.5, 2, 3], "library_floor": [0.3, 1]}'
    python benchmarks/identify_envs.py --preset paper --grid '{"tau": [2, 8, 200]}'
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import torch
from printed import tee_stdout

sys.path.insert(0, str(Path(__file__).resolve().parent))
from symbol_nll import ENVS, gather, platform  # noqa: E402

from sa_agents.pets.buffer import TransitionDataset  # noqa: E402
from sa_agents.situation import SituationIdentifier, TransitionFeaturizer  # noqa: E402
from sa_agents.situation.metrics import (  # noqa: E402
    changepoint_f1,
    normalized_mutual_information,
)
from sa_agents.situation.stream import feed_stream  # noqa: E402
from sa_agents.wrappers import identifier_defaults  # noqa: E402


def vectors(ds: TransitionDataset, layout) -> np.ndarray:
    """The situation vectors of every row."""
    f = TransitionFeaturizer(layout, ds.action_dim)
    rows = zip(ds.states, ds.actions, ds.next_states, strict=True)
    return np.array([f(s, a, s2) for s, a, s2 in rows])


def run_stream(ident: SituationIdentifier, X: np.ndarray, ds: TransitionDataset) -> tuple:
    """Causal ids (the id before each transition) and changepoint F1 over one stream."""
    out = feed_stream(ident, X, ds.episodes)
    ep, lat = ds.episodes, ds.latents
    true = np.flatnonzero((ep[1:] == ep[:-1]) & (lat[1:] != lat[:-1])) + 1
    return out.prior_ids, changepoint_f1(true, out.located, margin=10)["f1"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", nargs="+", default=list(ENVS))
    ap.add_argument("--seed", type=int, default=9, help="tuning seed (env seeds 1000 * seed)")
    ap.add_argument("--preset", default="dynamics", choices=["paper", "dynamics"])
    ap.add_argument("--grid", type=json.loads, default={}, help="JSON: setting -> values")
    ap.add_argument("--out", help="also write the printed tables here (text)")
    args = ap.parse_args()
    with tee_stdout(args.out):
        torch.set_num_threads(1)
        margs = argparse.Namespace(quad_arch="mlp", quad_hidden=200, ground_spec="ground_sa")
        for env_id in args.env:
            layout, explorer, _, max_steps = platform(env_id, margs)
            train = gather(env_id, 3000, 1000 * args.seed, explorer, max_steps)
            test = gather(env_id, 1000, 1000 * args.seed + 500, explorer, max_steps)
            Xtr, Xte = vectors(train, layout), vectors(test, layout)
            print(f"{env_id} (tuning seed {args.seed})")
            keys = list(args.grid)
            for values in itertools.product(*args.grid.values()):
                setting = dict(zip(keys, values, strict=True))
                config = identifier_defaults(env_id, args.preset).replace(**setting)
                ident = SituationIdentifier(Xtr.shape[1], config=config)
                ids_tr, f1_tr = run_stream(ident, Xtr, train)
                ident.set_training(False)
                ids_te, f1_te = run_stream(ident, Xte, test)
                print(
                    f"  {json.dumps(setting)}: {len(ident.library)} situations, NMI train "
                    f"{normalized_mutual_information(ids_tr, train.latents):.2f} / test "
                    f"{normalized_mutual_information(ids_te, test.latents):.2f}, F1 train "
                    f"{f1_tr:.2f} / test {f1_te:.2f}, no situation {np.mean(ids_te < 0):.2f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
