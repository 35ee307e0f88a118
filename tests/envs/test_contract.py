"""The environment contract every registered ``sa_envs`` ID must keep (the wrapper relies on it)."""

import gymnasium as gym
import numpy as np
import pytest

import sa_envs
from sa_agents import SituationObservationWrapper
from sa_envs.core import StateLayout


def test_ids_are_registered():
    assert len(sa_envs.ENV_IDS) == len(set(sa_envs.ENV_IDS)) > 0
    for env_id in sa_envs.ENV_IDS:
        assert env_id.startswith("sa_envs/") and env_id in gym.registry


@pytest.mark.parametrize("env_id", sa_envs.ENV_IDS)
def test_state_latent_contract_and_wrapper(env_id):
    env = gym.make(env_id)
    try:
        layout = env.unwrapped.state_layout
        assert isinstance(layout, StateLayout) and layout.size == 12
        assert len(layout.position) == 3 and len(layout.angles) == 3
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        for _ in range(5):
            obs, _, term, trunc, info = env.step(env.action_space.sample())
            s = info["state"]
            assert isinstance(s, np.ndarray) and s.shape == (12,) and s.dtype == np.float64
            assert isinstance(info["latent"], int) and isinstance(info["latent_name"], str)
            if term or trunc:
                break
    finally:
        env.close()
    wrapped = SituationObservationWrapper(gym.make(env_id), warmup=3)
    try:
        obs, info = wrapped.reset(seed=0)
        assert obs.shape == (wrapped.env.observation_space.shape[0] + 1,)
        for _ in range(5):
            obs, _, term, trunc, info = wrapped.step(wrapped.action_space.sample())
            assert wrapped.observation_space.contains(obs)
            assert info["situation"]["run_length"] >= 1
            if term or trunc:
                break
    finally:
        wrapped.close()
