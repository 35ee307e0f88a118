"""RLlib PPO on env runners that all load one frozen situation library (a local Ray cluster).

``pip install -e ".[rllib]"``. RLlib builds each env runner's envs from an env creator in
that runner's process, so a library grown inside each would mean something else in each
("situation 0" differs). Instead the library is trained once, saved, and every env runner
loads the same file frozen: ``make_situation_env(env_id, library=path)``; a situation id and
its symbol then mean the same thing on every runner, and the policy learns on them.

    python examples/rllib_frozen_library.py --env-id sa_envs/ASV-LakeWaves-v0 \\
        --library-steps 1500 --iterations 2 --env-runners 2
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents import make_situation_env

ENV_NAME = "sa_situation"


def train_library(env_id: str, steps: int, path: Path, seed: int = 0, **identifier) -> Path:
    """Grow a situation library on ``steps`` random-action steps of one env, then save it."""
    env = make_situation_env(env_id, **identifier)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    env.reset()  # closes the last run (it may become a situation)
    saved = env.identifier.save(path)
    env.close()
    return saved


def env_creator(config: dict):
    """What every env runner calls: the env with the shipped library, frozen."""
    return make_situation_env(config["env_id"], library=config["library"])


def runner_libraries(algo) -> list[tuple[int, bool]]:
    """Each env runner's (library size, training?) of the identifier its env loaded."""

    def library_of(runner):
        env = runner.env.unwrapped.envs[0]
        while not hasattr(env, "tracker"):
            env = env.env
        ident = env.identifier
        return len(ident.library), bool(ident.training)

    return algo.env_runner_group.foreach_env_runner(library_of, local_env_runner=False)


def run(env_id: str, library: Path, iterations: int, env_runners: int, batch: int) -> dict:
    """PPO for ``iterations`` on ``env_runners`` runners; the numbers the README quotes."""
    import ray
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.registry import register_env

    ray.init(num_cpus=max(2, env_runners + 1), include_dashboard=False, log_to_driver=False)
    try:
        register_env(ENV_NAME, env_creator)
        config = (
            PPOConfig()
            .environment(ENV_NAME, env_config={"env_id": env_id, "library": str(library)})
            .env_runners(num_env_runners=env_runners, rollout_fragment_length="auto")
            .training(train_batch_size_per_learner=batch, minibatch_size=batch // 4, num_epochs=2)
        )
        algo = config.build_algo()
        returns = []
        for _ in range(iterations):
            result = algo.train()
            returns.append(result["env_runners"].get("episode_return_mean", float("nan")))
        module = algo.get_module()
        out = {
            "policy_input_dim": int(np.prod(module.observation_space.shape)),
            "runner_libraries": runner_libraries(algo),
            "env_steps": int(result["env_runners"]["num_env_steps_sampled_lifetime"]),
            "episode_return_mean": returns,
        }
        algo.stop()
        return out
    finally:
        ray.shutdown()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env-id", default="sa_envs/ASV-LakeWaves-v0")
    p.add_argument("--library-steps", type=int, default=1500)
    p.add_argument("--iterations", type=int, default=2)
    p.add_argument("--env-runners", type=int, default=2)
    p.add_argument("--batch", type=int, default=512)
    p.add_argument("--library", type=Path, default=None, help="a saved library to ship")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        library = args.library or train_library(
            args.env_id, args.library_steps, Path(tmp) / "library.npz", warmup=32
        )
        env = make_situation_env(args.env_id, library=library)
        size, obs_dim = len(env.identifier.library), env.observation_space.shape[0]
        env.close()
        print(f"library: {size} situations; env observation + symbol: {obs_dim}")
        out = run(args.env_id, library, args.iterations, args.env_runners, args.batch)
    print(f"policy input: {out['policy_input_dim']} (env observation + symbol: {obs_dim})")
    print(f"env runners' libraries (size, training): {out['runner_libraries']}")
    print(f"env steps sampled: {out['env_steps']}")
    print(f"episode return mean per iteration: {out['episode_return_mean']}")


if __name__ == "__main__":
    main()
