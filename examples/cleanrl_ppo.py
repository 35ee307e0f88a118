"""CleanRL-style single-file PPO (continuous actions) on ``gym.make_vec`` + the situation symbol.

:class:`~sa_agents.SituationVectorWrapper` wraps Gymnasium's vector env in the main
process: one situation library for every sub-env, the symbol appended to each observation.
The policy needs nothing else. Gymnasium 1.x autoresets on the step after an episode ends
(that step's action is ignored), so those steps are masked out of the loss.

    python examples/cleanrl_ppo.py --env-id sa_envs/ASV-LakeWaves-v0 --num-envs 4 \\
        --total-steps 200000 --library asv_library.npz
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions import Normal

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents import SituationVectorWrapper


@dataclass
class Args:
    env_id: str = "sa_envs/ASV-LakeWaves-v0"
    num_envs: int = 2
    vectorization_mode: str = "sync"
    total_steps: int = 4096  # vector steps x sub-envs
    num_steps: int = 256  # vector steps per rollout
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    update_epochs: int = 4
    num_minibatches: int = 4
    clip_coef: float = 0.2
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    seed: int = 0
    identifier: dict = field(default_factory=dict)  # e.g. {"warmup": 32}
    library: str | None = None  # save the learned library here


def layer(i: int, o: int, std: float = np.sqrt(2)) -> nn.Linear:
    lin = nn.Linear(i, o)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    """Gaussian policy and value function on the observation + symbol."""

    def __init__(self, obs_dim: int, act_dim: int):
        super().__init__()
        self.critic = nn.Sequential(
            layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, 1, 1.0)
        )
        self.actor_mean = nn.Sequential(
            layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, act_dim, 0.01)
        )
        self.actor_logstd = nn.Parameter(torch.zeros(1, act_dim))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x).squeeze(-1)

    def act(self, x: torch.Tensor, action: torch.Tensor | None = None):
        mean = self.actor_mean(x)
        dist = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(-1), dist.entropy().sum(-1), self.value(x)


@dataclass
class Result:
    agent: Agent
    envs: SituationVectorWrapper
    obs: np.ndarray  # the last rollout's policy inputs, (num_steps, num_envs, obs + symbol)
    symbols: np.ndarray  # infos["situation"]["symbol"] at those steps
    episode_returns: list[float]


def advantages(rewards, values, dones, next_value, next_done, gamma, lam) -> torch.Tensor:
    """GAE; ``dones[t]``: the episode ended with step ``t``."""
    adv, last = torch.zeros_like(rewards), 0.0
    for t in reversed(range(len(rewards))):
        nonterminal = 1.0 - (next_done if t == len(rewards) - 1 else dones[t])
        next_v = next_value if t == len(rewards) - 1 else values[t + 1]
        delta = rewards[t] + gamma * next_v * nonterminal - values[t]
        adv[t] = last = delta + gamma * lam * nonterminal * last
    return adv


def update(agent, optimizer, batch, args: Args) -> None:
    """PPO's clipped surrogate on the valid steps of one rollout."""
    obs, actions, logprobs, adv, returns = batch
    n = len(obs)
    size = max(1, n // args.num_minibatches)
    for _ in range(args.update_epochs):
        for idx in torch.randperm(n).split(size):
            _, logp, _, value = agent.act(obs[idx], actions[idx])
            ratio = (logp - logprobs[idx]).exp()
            a = adv[idx]
            a = (a - a.mean()) / (a.std() + 1e-8) if len(a) > 1 else a
            pg = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef))
            loss = pg.mean() + args.vf_coef * 0.5 * ((value - returns[idx]) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
            optimizer.step()


def train(args: Args) -> Result:
    torch.manual_seed(args.seed)
    envs = SituationVectorWrapper(
        gym.make_vec(args.env_id, args.num_envs, vectorization_mode=args.vectorization_mode),
        **args.identifier,
    )
    obs_dim = envs.single_observation_space.shape[0]
    act_dim = envs.single_action_space.shape[0]
    agent = Agent(obs_dim, act_dim)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    T, N = args.num_steps, args.num_envs
    next_obs, infos = envs.reset(seed=args.seed)
    next_done = np.zeros(N, dtype=bool)
    returns_now, finished = np.zeros(N), []
    for _ in range(max(1, args.total_steps // (T * N))):
        obs = np.zeros((T, N, obs_dim), np.float32)
        symbols = np.zeros((T, N, envs.trackers[0].symbol_dim))
        actions, logprobs = torch.zeros(T, N, act_dim), torch.zeros(T, N)
        rewards, values, dones = torch.zeros(T, N), torch.zeros(T, N), torch.zeros(T, N)
        valid = np.ones((T, N), dtype=bool)
        for t in range(T):
            obs[t], symbols[t], valid[t] = next_obs, infos["situation"]["symbol"], ~next_done
            with torch.no_grad():
                action, logp, _, value = agent.act(torch.as_tensor(next_obs))
            actions[t], logprobs[t], values[t] = action, logp, value
            next_obs, reward, term, trunc, infos = envs.step(action.numpy())
            next_done = np.logical_or(term, trunc)
            rewards[t], dones[t] = (
                torch.as_tensor(reward, dtype=torch.float32),
                torch.as_tensor(next_done, dtype=torch.float32),
            )
            returns_now += np.where(valid[t], reward, 0.0)
            finished += returns_now[next_done].tolist()
            returns_now[next_done] = 0.0
        with torch.no_grad():
            next_value = agent.value(torch.as_tensor(next_obs))
        adv = advantages(
            rewards, values, dones, next_value, torch.as_tensor(next_done, dtype=torch.float32),
            args.gamma, args.gae_lambda,
        )  # fmt: skip
        keep = torch.as_tensor(valid.reshape(-1))
        flat = (
            torch.as_tensor(obs).reshape(T * N, -1), actions.reshape(T * N, -1),
            logprobs.reshape(-1), adv.reshape(-1), (adv + values).reshape(-1),
        )  # fmt: skip
        update(agent, optimizer, [x[keep] for x in flat], args)
    if args.library:
        envs.identifier.save(args.library)
    return Result(agent, envs, obs, symbols, finished)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, default in vars(Args()).items():
        if name == "identifier":
            continue
        kind = str if default is None else type(default)
        p.add_argument(f"--{name.replace('_', '-')}", type=kind, default=default)
    args = Args(**vars(p.parse_args()))
    result = train(args)
    result.envs.close()
    r = result.episode_returns
    print(f"{len(r)} episodes, mean return of the last 10: {np.mean(r[-10:]) if r else 'none'}")


if __name__ == "__main__":
    main()
