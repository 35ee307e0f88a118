"""Train agents on one gate-flight dataset (``gate_dataset.py``) and save each, for
``gates_sweep.py``, ``gates_trace.py``, ``gates_openloop.py`` and ``gates_identification.py``:
the harness's methods as ``sa-compare quadx`` builds them (cpu preset, seed 0), and
``SA-PETS-oracle``: SA-PETS whose identifier's entries are fitted on the dataset's own true
labels (``latents``), frozen.

    python benchmarks/gates_train.py --env E2 --data results/gate-data/gate_flight_E2_100000.npz \\
        --out AGENTS_DIR [--methods PETS SA-PETS SA-PETS-oracle] [--preset cpu]

Writes ``AGENTS_DIR/<method>_<env>.npz`` (atomic, :meth:`SAPETSAgent.save`).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch
from gates_agent import gates_env

from baselines.compare.presets import get_preset
from baselines.methods import build_method
from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.buffer import TransitionDataset, read_dataset
from sa_agents.situation.oracle import oracle_identifier_for

METHODS = ("PETS", "SA-PETS", "SA-PETS-oracle")


def train(method: str, name: str, ds: TransitionDataset, preset_name: str) -> SAPETSAgent:
    """``method`` (one of :data:`METHODS`) trained passively on ``ds``."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")
    env = gates_env(name)
    env_id, preset = env.spec.id, get_preset(preset_name)
    if method == "SA-PETS-oracle":
        config = build_method("SA-PETS", env, env_id, 0, preset).agent.config
        agent = SAPETSAgent(env, config, identifier=oracle_identifier_for(env_id, ds))
    else:
        agent = build_method(method, env, env_id, 0, preset).agent
    agent.train_passive(ds)
    return agent


def main(argv: list[str] | None = None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="E1", help="gates scenario: E1, E2 or E3")
    parser.add_argument("--data", required=True, help="gate-flight dataset (.npz)")
    parser.add_argument("--out", required=True, help="folder for the saved agents")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--preset", default="cpu", help="sa-compare preset (default cpu)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    ds, saved = read_dataset(args.data), []
    for method in args.methods:
        t0 = time.perf_counter()
        agent = train(method, args.env, ds, args.preset)
        path = agent.save(Path(args.out) / f"{method}_{args.env}.npz")
        history = agent.history[-1] if getattr(agent, "history", None) else ""
        print(
            method, args.env, f"fit {time.perf_counter() - t0:.0f} s",
            "situations", len(agent.identifier.library), history, path, flush=True,
        )  # fmt: skip
        saved.append(path)
    return saved


if __name__ == "__main__":
    main()
