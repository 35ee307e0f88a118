"""NMI of the situation ids a saved agent's identifier gives held-out gate-flight data
against the true wind condition (the dataset's ``latents``): the data fed in order, frozen,
exactly as ``gates_openloop.py`` labels it.

    python benchmarks/gates_identification.py --env E1 --data HELDOUT.npz AGENT.npz ... \\
        [--out nmi.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from gates_agent import gates_env

from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.buffer import TransitionDataset, annotate_situations, read_dataset
from sa_agents.situation.metrics import normalized_mutual_information
from sa_agents.util import write_json_atomic


def frozen_annotation(agent: SAPETSAgent, ds: TransitionDataset) -> TransitionDataset:
    """``ds`` with the ids and symbols ``agent``'s identifier gives its rows in order, frozen
    (id -1: none yet)."""
    agent.identifier.set_training(False)
    ann, _ = annotate_situations(ds, agent.layout, agent.identifier, agent.tracker.featurizer)
    return ann


def identification(agent: SAPETSAgent, ds: TransitionDataset) -> dict:
    """NMI against ``ds.latents`` over the rows with an id, that share, and the id counts."""
    ids = np.asarray(frozen_annotation(agent, ds).situation_ids)
    known = ids >= 0
    values, counts = np.unique(ids, return_counts=True)
    return {
        "nmi": float(normalized_mutual_information(ds.latents[known], ids[known])),
        "rows_with_id": float(known.mean()),
        "ids": dict(zip(values.tolist(), counts.tolist(), strict=True)),
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="E1", help="gates scenario: E1, E2 or E3")
    parser.add_argument("--data", required=True, help="held-out gate-flight dataset (.npz)")
    parser.add_argument("agents", nargs="+", help="saved agents (.npz)")
    parser.add_argument("--out", help="also write the numbers here (JSON)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    env, ds = gates_env(args.env), read_dataset(args.data)
    result = {}
    for path in args.agents:
        r = result[Path(path).name] = identification(SAPETSAgent.load(path, env), ds)
        print(
            f"{Path(path).name}: NMI {r['nmi']:.3f} over {r['rows_with_id']:.1%} of rows "
            f"| ids {r['ids']}"
        )
    env.close()
    if args.out:
        print("wrote", write_json_atomic(args.out, result))
    return result


if __name__ == "__main__":
    main()
