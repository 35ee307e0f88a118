"""The CleanRL-style PPO example trains on ``gym.make_vec`` + SituationVectorWrapper, and the
situation symbol is part of what its policy sees."""

from __future__ import annotations

import numpy as np
import torch

from tests.clients.conftest import load_example


def test_ppo_trains_on_the_wrapped_vector_env_and_sees_the_symbol():
    ppo = load_example("cleanrl_ppo")
    torch.set_num_threads(1)
    args = ppo.Args(total_steps=2048, num_steps=512, identifier={"warmup": 32})
    result = ppo.train(args)
    try:
        k = result.envs.trackers[0].symbol_dim
        env_dim = result.envs.env.single_observation_space.shape[0]
        assert result.agent.actor_mean[0].in_features == env_dim + k == result.obs.shape[-1]
        # the policy's input at every step of the last rollout ends with that step's symbol
        np.testing.assert_array_equal(result.obs[..., -k:], result.symbols.astype(np.float32))
        assert np.abs(result.symbols).sum(-1).max() > 0  # situations were identified
        x = torch.as_tensor(result.obs.reshape(-1, result.obs.shape[-1])).requires_grad_()
        result.agent.actor_mean(x).sum().backward()
        assert x.grad[:, -k:].abs().sum() > 0  # the symbol moves the action
        assert len(result.episode_returns) >= 1 and np.isfinite(result.episode_returns).all()
        torch.manual_seed(args.seed)  # the initial weights, as train() drew them
        init = ppo.Agent(env_dim + k, result.envs.single_action_space.shape[0]).state_dict()
        trained = result.agent.state_dict()
        assert not all(torch.equal(init[n], trained[n]) for n in init)  # PPO updated them
    finally:
        result.envs.close()
