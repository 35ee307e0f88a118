"""Wrap a Stable-Baselines3 agent: PPO on observation + situation symbol.

:func:`~sa_agents.wrappers.make_situation_env` is ``gym.make`` with the situation identifier
wrapped around it: the observation gains the symbol of the situation the identifier
currently believes in, and ``info["situation"]`` says which one. Any SB3 algorithm trains on
it unchanged. After training, the grown situation library is saved and the test env loads
it frozen, so a situation id means the same thing as in training.

    python examples/sb3_situation.py [--env sa_envs/UGV-Terrain-D1-v0] [--steps 5000] \\
        [--episodes 3] [--out ppo_situation]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from stable_baselines3 import PPO

from sa_agents.wrappers import make_situation_env


def train(env_id: str, steps: int, out: Path, seed: int = 0) -> tuple[Path, Path]:
    """PPO for ``steps`` env steps; (policy .zip, situation library) saved under ``out``."""
    env = make_situation_env(env_id)  # the identifier learns while the agent trains
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, seed=seed, verbose=0)
    model.learn(total_timesteps=steps)
    out.mkdir(parents=True, exist_ok=True)
    policy, library = out / "policy.zip", out / "library.npz"
    model.save(policy)
    env.identifier.save(library)
    env.close()
    return policy, library


def evaluate(env_id: str, policy: Path, library: Path, episodes: int, max_steps: int) -> list:
    """Returns of ``episodes`` test episodes with the training library, frozen."""
    env = make_situation_env(env_id, library=library)
    model = PPO.load(policy, device="cpu")
    returns = []
    for seed in range(episodes):
        obs, info = env.reset(seed=10_000 + seed)
        total = 0.0
        for _ in range(max_steps):
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        returns.append(total)
        print(f"test episode {seed}: return {total:.2f}, last situation {info['situation']}")
    env.close()
    return returns


def main(argv: list[str] | None = None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="sa_envs/UGV-Terrain-D1-v0")
    ap.add_argument(
        "--steps",
        type=int,
        default=5000,
        help="training env steps (the identifier warms up on 300)",
    )
    ap.add_argument("--episodes", type=int, default=3, help="test episodes")
    ap.add_argument("--max-steps", type=int, default=500, help="cap per test episode")
    ap.add_argument("--out", help="folder for policy.zip and library.npz (default: a temp dir)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or tmp)
        policy, library = train(args.env, args.steps, out)
        print(f"trained PPO for {args.steps} steps; saved {policy} and {library}")
        returns = evaluate(args.env, policy, library, args.episodes, args.max_steps)
    print(f"mean test return {np.mean(returns):.2f}")
    return returns


if __name__ == "__main__":
    main()
