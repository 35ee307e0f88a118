"""Exploratory streams for the identification study, collected once and cached on disk.

A stream is a :class:`~sa_agents.pets.buffer.TransitionDataset` of ``steps`` transitions
collected with the platform's exploratory policy from env seeds ``seed, seed + 1, ...``
(one per episode). Collection is the slow part (400-1000 env steps/s on the development
machine), so every stream is written to ``--cache`` and reused.

Seeds: *tuning* streams use seed 9 (training from env seed 9000, test from 9500), the
evaluation seeds are k = 0, 1, 2 (training from 1000 k, test from 1000 k + 500): no setting
is chosen on an evaluation stream.

    python benchmarks/identification_streams.py --env sa_envs/QuadX-GatesWind-E3-v0 --seeds 9 0 1
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only contend
import argparse
from pathlib import Path

import numpy as np

from sa_agents.util import load_npz_checked

DEFAULT_CACHE = Path("results/identification/streams")
#: Episode cap per platform: long enough for several hidden switches per episode.
MAX_EPISODE_STEPS = {"QuadX": 400, "ASV": 400, "UGV": 300}


class Stream:
    """The columns of a cached stream (what a ``TransitionDataset`` file holds)."""

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict):
        self.states = arrays["states"]
        self.actions = arrays["actions"]
        self.next_states = arrays["next_states"]
        self.latents = arrays["latents"]
        self.episodes = arrays["episodes"]
        self.meta = meta
        self.action_dim = self.actions.shape[1]

    def __len__(self) -> int:
        return len(self.states)


def _read(path: Path) -> Stream:
    header, arrays = load_npz_checked(path, "sa_agents.transition_dataset", 1)
    return Stream(arrays, header.get("meta", {}))


def explorer_for(env_id: str):
    """The project's exploratory policy (wherever the refactor has put it)."""
    try:
        from sa_envs.exploration import explorer_for as make  # type: ignore[import-not-found]
    except ImportError:
        from sa_agents.pets.exploration import explorer_for as make
    return make(env_id)


def max_steps_for(env_id: str) -> int:
    for key, n in MAX_EPISODE_STEPS.items():
        if key in env_id:
            return n
    return 400


def stream(env_id: str, steps: int, seed: int, cache: Path | None = DEFAULT_CACHE) -> Stream:
    """The cached stream of ``steps`` exploratory transitions from env seed ``seed``."""
    path = None
    if cache is not None:
        name = env_id.split("/")[-1]
        path = Path(cache) / f"{name}_s{seed}_n{steps}.npz"
        if path.exists():
            return _read(path)
    from sa_agents.pets.buffer import collect, write_dataset

    ds = collect(
        env_id,
        steps,
        policy=explorer_for(env_id),
        seed=seed,
        max_episode_steps=max_steps_for(env_id),
    )
    if path is None:
        return Stream(ds.arrays(), ds.meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_dataset(path, ds)
    return _read(path)


def train_test(
    env_id: str, seed: int, train_steps: int, test_steps: int, cache: Path | None = DEFAULT_CACHE
) -> tuple[Stream, Stream]:
    """(training stream from env seed 1000 seed, test stream from 1000 seed + 500)."""
    return (
        stream(env_id, train_steps, 1000 * seed, cache),
        stream(env_id, test_steps, 1000 * seed + 500, cache),
    )


def main() -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", nargs="+", required=True)
    ap.add_argument("--seeds", nargs="+", type=int, default=[9, 0, 1])
    ap.add_argument("--train-steps", type=int, default=6000)
    ap.add_argument("--test-steps", type=int, default=3000)
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    args = ap.parse_args()
    torch.set_num_threads(1)
    for env_id in args.env:
        for s in args.seeds:
            tr, te = train_test(env_id, s, args.train_steps, args.test_steps, args.cache)
            print(env_id, s, len(tr), len(te), "latents", np.bincount(tr.latents), flush=True)


if __name__ == "__main__":
    main()
