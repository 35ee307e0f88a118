"""Per-step cost of the situation wrapper's own work (``SituationTracker.step``: featurizer,
action check, bookkeeping) with the identifier replaced by a constant answer: best of
``--repeats`` x ``--steps`` steps on random states, per platform.

    python benchmarks/tracker_overhead.py [--steps 1000] [--repeats 7] [--out F]
"""

from __future__ import annotations

import argparse
import timeit

import gymnasium as gym
import numpy as np

import sa_envs
from sa_agents.situation import TransitionFeaturizer
from sa_agents.situation.tracker import SituationTracker, no_situation
from sa_agents.util import write_json_atomic

ENV_IDS = ("sa_envs/UGV-Terrain-D1-v0", "sa_envs/QuadX-GatesWind-E3-v0", "sa_envs/ASV-LakeWaves-v0")


class ConstantIdentifier:
    """Answers every step with the same "no situation" (the identifier's cost left out)."""

    symbol_dim = 1

    def __init__(self, dim: int):
        self.dim = dim
        self.answer = no_situation(np.zeros(1))

    def step(self, x):
        return self.answer

    def end_run(self):
        return None

    def symbol_of(self, i):
        return np.zeros(1)


def tracker_step_seconds(env_id: str, steps: int, repeats: int) -> float:
    """Best-of-``repeats`` seconds per ``SituationTracker.step`` on ``env_id``'s layout."""
    platform = sa_envs.platform_for(env_id)
    env = gym.make(env_id)
    space = env.action_space
    env.close()
    feat = TransitionFeaturizer(platform.state_layout, platform.action_dim)
    tracker = SituationTracker(feat, ConstantIdentifier(feat.dim), action_space=space)
    rng = np.random.default_rng(0)
    states = rng.normal(size=(steps, platform.state_layout.size))
    actions = [space.sample() for _ in range(steps)]
    tracker.reset(states[0])

    def run():
        for i in range(1, steps):
            tracker.step(actions[i], states[i])

    return min(timeit.repeat(run, number=1, repeat=repeats)) / (steps - 1)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", help="also write the numbers here (JSON, seconds per step)")
    args = parser.parse_args(argv)
    if args.steps < 2:
        raise ValueError(f"--steps must be >= 2, got {args.steps}")
    result = {e: tracker_step_seconds(e, args.steps, args.repeats) for e in ENV_IDS}
    print("; ".join(f"{e.split('/')[1]} {1e6 * s:.1f} us" for e, s in result.items()))
    if args.out:
        print("wrote", write_json_atomic(args.out, result))
    return result


if __name__ == "__main__":
    main()
