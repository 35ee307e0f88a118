"""skrl's PPO on ``gym.make_vec`` + the situation symbol, through skrl's own Gymnasium adapter.

``pip install -e ".[skrl]"``. :class:`~sa_agents.SituationVectorWrapper` is a Gymnasium
vector env, so skrl's ``wrap_env(..., wrapper="gymnasium")`` takes it as it takes any
other; the policy and value models see the observation + symbol.

    python examples/skrl_ppo.py --env-id sa_envs/ASV-LakeWaves-v0 --num-envs 4 --steps 50000
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import torch
from skrl.agents.torch.ppo import PPO, PPO_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
from skrl.trainers.torch import SequentialTrainer
from torch import nn

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents import SituationVectorWrapper


def mlp(n_in: int, n_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(),
                         nn.Linear(64, n_out))  # fmt: skip


class Policy(GaussianMixin, Model):
    def __init__(self, observation_space, action_space, device=None):
        Model.__init__(
            self, observation_space=observation_space, action_space=action_space, device=device
        )
        GaussianMixin.__init__(self, clip_actions=True)
        self.net = mlp(self.num_observations, self.num_actions)
        self.log_std = nn.Parameter(torch.zeros(self.num_actions))

    def compute(self, inputs, role=""):
        return self.net(inputs["observations"]), {"log_std": self.log_std}


class Value(DeterministicMixin, Model):
    def __init__(self, observation_space, action_space, device=None):
        Model.__init__(
            self, observation_space=observation_space, action_space=action_space, device=device
        )
        DeterministicMixin.__init__(self)
        self.net = mlp(self.num_observations, 1)

    def compute(self, inputs, role=""):
        return self.net(inputs["observations"]), {}


def make_env(env_id: str, num_envs: int, mode: str = "sync", **identifier) -> gym.vector.VectorEnv:
    """The vector env with the situation symbol, one library for all sub-envs."""
    return SituationVectorWrapper(gym.make_vec(env_id, num_envs, vectorization_mode=mode),
                                  **identifier)  # fmt: skip


def train(envs: gym.vector.VectorEnv, steps: int, rollouts: int = 128, policy_cls=Policy) -> PPO:
    """skrl PPO for ``steps`` vector steps on ``envs`` (a Gymnasium vector env)."""
    env = wrap_env(envs, wrapper="gymnasium")
    obs_space, act_space = env.observation_space, env.action_space
    models = {
        "policy": policy_cls(obs_space, act_space, env.device),
        "value": Value(obs_space, act_space, env.device),
    }
    cfg = PPO_CFG(rollouts=rollouts, learning_epochs=4, mini_batches=4, learning_rate=3e-4)
    cfg.experiment.write_interval = 0  # no TensorBoard files
    cfg.experiment.checkpoint_interval = 0
    agent = PPO(
        models=models,
        memory=RandomMemory(memory_size=rollouts, num_envs=env.num_envs, device=env.device),
        observation_space=obs_space,
        action_space=act_space,
        device=env.device,
        cfg=cfg,
    )
    trainer_cfg = {
        "timesteps": steps,
        "headless": True,
        "disable_progressbar": True,
        "close_environment_at_exit": False,
    }  # the caller closes its env
    trainer = SequentialTrainer(env=env, agents=agent, cfg=trainer_cfg)
    trainer.train()
    return agent


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env-id", default="sa_envs/ASV-LakeWaves-v0")
    p.add_argument("--num-envs", type=int, default=2)
    p.add_argument("--steps", type=int, default=2048)
    p.add_argument("--library", default=None, help="save the learned situation library here")
    args = p.parse_args()
    envs = make_env(args.env_id, args.num_envs)
    train(envs, args.steps)
    if args.library:
        envs.identifier.save(args.library)
    envs.close()


if __name__ == "__main__":
    main()
