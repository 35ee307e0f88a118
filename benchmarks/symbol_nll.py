"""Does the situation symbol make the dynamics model better? Held-out one-step NLL and MSE.

For each env whose hidden condition switches (default: ``sa_envs/QuadX-GatesWind-E3-v0`` and
``sa_envs/UGV-Terrain-D4-v0``) and each seed:

1. collect a training stream (env seeds from ``1000 * seed``) and a held-out test stream (a
   different range of env seeds, so different episodes, switch times and terrain) with an
   exploratory policy: for the quadrotor an attitude/altitude hold around hover thrust with
   piecewise-constant random attitude set-points and noise (uniform random rates crash the
   drone within ~60 steps); for the ground robot piecewise-constant random (v, omega);
2. annotate both streams in order with the situation identifier (``--preset paper``: the
   paper's settings for the platform; ``--preset dynamics``: segmentation and library on the
   dynamics, ``identifier_defaults(env_id, "dynamics")``; ``--identifier`` JSON on top):
   training mode on the training stream, then frozen (test phase) on the test stream; row t
   gets the symbol the identifier had before transition t (causal). The training rows are
   also labelled a second time by the final, frozen library ("relabelled"): during training
   Algorithm 2 labels a situation's first visits with the closest *older* entry, so those
   labels mean something else than the same symbol at test time;
3. train the same ensemble on the same training rows with these input sets:
   - ``no symbol`` (PETS; PE-RPY for the ground robot), unweighted;
   - ``SA symbol`` (the identifier's symbol, paper: 1-D log-MGF; situation-weighted loss:
     SA-PETS);
   - ``SA symbol, unweighted`` (isolates the symbol from the weighting);
   - ``SA symbol, relabelled`` (weighted, training rows labelled by the frozen library);
   - ``oracle`` (one-hot of the true ``info["latent"]``), weighted by it and unweighted:
     an upper bound showing how much the identifier leaves on the table;
4. score on the test stream: Gaussian NLL of the ensemble mixture per target dim (physical
   units; lower is better) and MSE of the ensemble mean normalized by each target's
   training variance (1.0 = predicting the training mean).

Prints a markdown table (mean +- std over seeds) and writes JSON rows
``{method, env, seed, metric, value}`` plus the table to ``--out``.

    python benchmarks/symbol_nll.py                 # CPU default: 480-560 s on 2 cores
    python benchmarks/symbol_nll.py --preset dynamics   # the dynamics identifier preset
    python benchmarks/symbol_nll.py --seeds 0 --train-steps 1500 --test-steps 600   # quick look
    python benchmarks/symbol_nll.py --from-json results/symbol_nll.json            # re-print

Default model: the 3x200 "mlp" ensemble for both platforms (``--quad-arch resmlp
--quad-hidden 1024`` is the paper's quadrotor network; GPU-sized).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import sa_envs
from sa_agents.pets.buffer import TransitionDataset, annotate_situations, collect
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.spec import PRESETS, ModelSpec
from sa_agents.situation import SituationIdentifier, TransitionFeaturizer
from sa_agents.situation.metrics import normalized_mutual_information
from sa_agents.util import write_json_atomic
from sa_agents.wrappers import identifier_defaults

ENVS = ("sa_envs/QuadX-GatesWind-E3-v0", "sa_envs/UGV-Terrain-D4-v0")
METHODS = (
    "no symbol",
    "SA symbol",
    "SA symbol, unweighted",
    "SA symbol, relabelled",
    "oracle (true latent)",
    "oracle, unweighted",
)


def platform(env_id: str, args: argparse.Namespace):
    """(layout, explorer, base spec, max episode steps) for an env id."""
    p = sa_envs.platform_for(env_id)
    if p.name == "quadx":  # this study's own model choices for the quadrotor
        spec = ModelSpec.quadx_sa(arch=args.quad_arch, hidden=args.quad_hidden)
    else:
        spec = PRESETS[args.ground_spec]().with_symbol()
    return p.state_layout, p.explorer, spec, p.episode_cap


def gather(env_id: str, steps: int, seed: int, explorer, max_steps: int) -> TransitionDataset:
    """One stream of episodes (env seeds ``seed``, ``seed + 1``, ...) under a fresh explorer."""
    return collect(env_id, steps, policy=explorer(), seed=seed, max_episode_steps=max_steps)


def one_hot(latents: np.ndarray, k: int) -> np.ndarray:
    out = np.zeros((len(latents), k))
    out[np.arange(len(latents)), latents] = 1.0
    return out


def run_env_seed(env_id: str, seed: int, args: argparse.Namespace) -> tuple[list[dict], dict]:
    layout, explorer, base, max_steps = platform(env_id, args)
    t0 = time.time()
    train = gather(env_id, args.train_steps, 1000 * seed, explorer, max_steps)
    test = gather(env_id, args.test_steps, 1000 * seed + 500, explorer, max_steps)
    t_collect = time.time() - t0
    feat = TransitionFeaturizer(layout, train.action_dim)
    config = identifier_defaults(env_id, args.preset).replace(**args.identifier)
    ident = SituationIdentifier(feat.dim, config=config)
    raw_train = train
    train, ident = annotate_situations(train, layout, ident)
    ident.set_training(False)
    test, _ = annotate_situations(test, layout, ident)
    # the same training rows labelled again by the final, frozen library: the labels the
    # model is trained on then mean what they will mean at test time
    relab, _ = annotate_situations(raw_train, layout, ident)
    k_lat = int(max(train.latents.max(), test.latents.max())) + 1
    info = {
        "env": env_id,
        "seed": seed,
        "train_rows": len(train),
        "test_rows": len(test),
        "train_episodes": int(train.episodes.max()) + 1,
        "situations": len(ident.library),
        "nmi_train": normalized_mutual_information(train.situation_ids, train.latents),
        "nmi_test": normalized_mutual_information(test.situation_ids, test.latents),
        "nmi_train_relabelled": normalized_mutual_information(relab.situation_ids, train.latents),
        "no_situation_fraction_test": float(np.mean(test.situation_ids < 0)),
        "latent_counts_train": np.bincount(train.latents, minlength=k_lat).tolist(),
        "collect_s": round(t_collect, 1),
    }
    print(
        f"  {env_id} seed {seed}: {len(train)}+{len(test)} rows in {t_collect:.0f}s, "
        f"{info['situations']} situations, NMI(ids, latent) train {info['nmi_train']:.2f} "
        f"(relabelled {info['nmi_train_relabelled']:.2f}) / test {info['nmi_test']:.2f}, "
        f"latent counts {info['latent_counts_train']}",
        flush=True,
    )
    common = {"max_epochs": args.max_epochs, "patience": args.patience}
    oh_tr, oh_te = one_hot(train.latents, k_lat), one_hot(test.latents, k_lat)
    k_sym = ident.symbol_dim
    variants = {
        "no symbol": (base.without_symbol(), None, None, None, None, False),
        "SA symbol": (base, train.symbols, train.situation_ids, test.symbols, k_sym, True),
        "SA symbol, unweighted": (
            base,
            train.symbols,
            train.situation_ids,
            test.symbols,
            k_sym,
            False,
        ),
        "SA symbol, relabelled": (
            base,
            relab.symbols,
            relab.situation_ids,
            test.symbols,
            k_sym,
            True,
        ),
        "oracle (true latent)": (base, oh_tr, train.latents, oh_te, k_lat, True),
        "oracle, unweighted": (base, oh_tr, train.latents, oh_te, k_lat, False),
    }
    rows = []
    for method, (spec, sym_tr, ids, sym_te, k, weighted) in variants.items():
        if method not in args.methods:
            continue
        spec = spec.__class__(**{**spec.to_dict(), **common, "weight_by_situation": weighted})
        model = DynamicsModel(
            spec, layout, train.action_dim, symbol_dim=k or 1, seed=seed, device=args.device
        )
        t0 = time.time()
        hist = model.fit(
            train.states,
            train.actions,
            train.next_states,
            sym_tr,
            ids,
            episodes=train.episodes if args.val_by_episode else None,
        )
        res = model.evaluate(test.states, test.actions, test.next_states, sym_te)
        dt = time.time() - t0
        print(
            f"    {method:24s} NLL {res['nll']:8.3f}  MSE/var {res['mse_normalized']:.4f}  "
            f"({hist['epochs']} epochs, best {hist['best_epoch']}, {dt:.0f}s)",
            flush=True,
        )
        per_dim = {f"nll[{k}]": v for k, v in res["nll_per_dim"].items()}
        per_dim.update({f"mse[{k}]": v for k, v in res["mse_per_dim"].items()})
        for metric, value in {**res, **per_dim}.items():
            if isinstance(value, dict) or metric == "n":
                continue
            rows.append(
                {
                    "method": method,
                    "env": env_id,
                    "seed": seed,
                    "metric": metric,
                    "value": value,
                }
            )
        rows.append(
            {
                "method": method,
                "env": env_id,
                "seed": seed,
                "metric": "epochs",
                "value": hist["epochs"],
            }
        )
    return rows, info


def _values(rows: list[dict], env: str, method: str, metric: str) -> dict[int, float]:
    return {
        r["seed"]: r["value"]
        for r in rows
        if r["env"] == env and r["method"] == method and r["metric"] == metric
    }


def table(rows: list[dict], envs: list[str], methods: list[str]) -> str:
    """Markdown: mean +- std over seeds, and the paired (same data, same seed) difference
    to the "no symbol" model, which removes the between-dataset spread."""
    lines = [
        "| env | model | test NLL/dim | Δ NLL (paired) | test MSE/var | Δ MSE/var (paired) |",
        "|---|---|---|---|---|---|",
    ]
    for env in envs:
        for m in methods:
            cells = []
            for metric, f in (("nll", "{:.3f} ± {:.3f}"), ("mse_normalized", "{:.4f} ± {:.4f}")):
                v = _values(rows, env, m, metric)
                base = _values(rows, env, "no symbol", metric)
                cells.append(f.format(np.mean(list(v.values())), np.std(list(v.values()))))
                paired = [v[k] - base[k] for k in v if k in base]
                no_diff = m == "no symbol" or not paired
                cells.append("-" if no_diff else f.format(np.mean(paired), np.std(paired)))
            lines.append(f"| `{env.split('/')[-1]}` | {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--envs", nargs="+", default=list(ENVS))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--train-steps", type=int, default=3000)
    p.add_argument("--test-steps", type=int, default=1000)
    p.add_argument("--max-epochs", type=int, default=120)
    p.add_argument("--patience", type=int, default=16)
    p.add_argument(
        "--ground-spec",
        default="ground_sa",
        choices=["ground_sa", "pe_y", "pe_rpy_vw", "full"],
        help="ground robot input set (plus the symbol); ground_sa is the paper's",
    )
    p.add_argument("--quad-arch", default="mlp", choices=["mlp", "resmlp"])
    p.add_argument("--quad-hidden", type=int, default=200)
    p.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    p.add_argument(
        "--val-by-episode",
        action="store_true",
        help="early-stop on held-out whole training episodes instead of random rows",
    )
    p.add_argument(
        "--preset",
        default="paper",
        choices=["paper", "dynamics"],
        help="identifier settings (sa_agents.wrappers.identifier_defaults)",
    )
    p.add_argument("--tau", type=float, help="override the paper's tau for both platforms")
    p.add_argument(
        "--identifier",
        type=json.loads,
        default={},
        help="JSON of SituationIdentifier settings over the defaults, e.g. '{\"tau\": 10}'",
    )
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", default="results/symbol_nll.json")
    p.add_argument("--from-json", help="only re-print the table of a saved run")
    args = p.parse_args()
    if args.from_json:
        saved = json.loads(Path(args.from_json).read_text())
        a = saved["args"]
        print(table(saved["rows"], a["envs"], a["methods"]))
        return
    if args.tau is not None:
        args.identifier = {**args.identifier, "tau": args.tau}
    t0 = time.time()
    rows, infos = [], []
    for env_id in args.envs:
        for seed in args.seeds:
            r, info = run_env_seed(env_id, seed, args)
            rows += r
            infos.append(info)
    md = table(rows, args.envs, args.methods)
    print()
    print(md)
    print(f"\n{len(args.seeds)} seeds, {time.time() - t0:.0f}s total")
    out = write_json_atomic(
        args.out, {"args": vars(args), "rows": rows, "data": infos, "table": md}
    )
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
