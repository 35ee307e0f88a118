"""``make_situation_env(id)`` for every ``sa_envs`` ID: Gymnasium's and SB3's ``check_env``,
and re-creation from ``env.spec`` (``env.spec.make()``, ``gym.make(env.spec)``, pickled)."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sa_envs
from sa_agents import SituationObservationWrapper, make_situation_env

WARMUP = 3  # the checkers take a few steps: past the warm-up, the symbol path runs too


def _wrapper(env: gym.Env) -> SituationObservationWrapper:
    while not isinstance(env, SituationObservationWrapper):
        env = env.env
    return env


@pytest.mark.parametrize("env_id", sa_envs.ENV_IDS)
def test_wrapped_env_passes_both_checkers_and_recreates_from_its_spec(env_id):
    env = make_situation_env(env_id, preset="paper", warmup=WARMUP)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded symbol, asymmetric action boxes
        gym_check_env(env, skip_render_check=True, skip_close_check=True)  # spec: below
        sb3_check_env(env, warn=False)
    assert _wrapper(env).identifier.prior is not None  # the checkers' steps passed warm-up
    spec = env.spec
    assert spec.id == env_id and spec.additional_wrappers[-1].name == "SituationObservationWrapper"
    assert spec.additional_wrappers[-1].kwargs["warmup"] == WARMUP
    clone = gym.make(pickle.loads(pickle.dumps(spec)))
    try:
        assert clone.observation_space == env.observation_space
        assert _wrapper(clone).identifier.config == _wrapper(env).identifier.config
    finally:
        clone.close()
        env.close()


@pytest.mark.parametrize("env_id", sa_envs.ENV_IDS)
def test_default_wrapper_is_the_filter_identifier_and_passes_both_checkers(env_id):
    """``make_situation_env(id)`` with nothing named: the identifier that recovers the hidden
    condition (dynamics models, a filter over them), with a fixed observation space."""
    from sa_agents.situation.dynamics_identifier import DynamicsIdentifier

    env = make_situation_env(env_id)
    wrapper = _wrapper(env)
    assert isinstance(wrapper.identifier, DynamicsIdentifier)
    assert wrapper.identifier.metadata["preset"] == "filter"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(env, skip_render_check=True, skip_close_check=True)
        sb3_check_env(env, warn=False)
    clone = gym.make(env.spec)
    try:
        assert clone.observation_space == env.observation_space
        assert _wrapper(clone).identifier.config == wrapper.identifier.config
    finally:
        clone.close()
        env.close()


def test_spec_make_rebuilds_the_same_wrapped_env():
    env = make_situation_env("sa_envs/ASV-LakeWaves-v0", preset="paper", tau=3.0)
    clone = env.spec.make()
    try:
        assert _wrapper(clone).identifier.config.tau == 3.0
        obs, info = clone.reset(seed=1)
        ref, ref_info = env.reset(seed=1)
        np.testing.assert_array_equal(obs, ref)
        assert set(info["situation"]) == set(ref_info["situation"])
        clone.close()
        clone.close()  # closing twice is allowed (Gymnasium's close check)
    finally:
        env.close()


def test_spec_of_a_library_env_loads_the_library_again(tmp_path):
    env = make_situation_env("sa_envs/ASV-LakeWaves-v0", preset="paper", warmup=WARMUP)
    env.reset(seed=0)
    for _ in range(WARMUP + 1):
        env.step(np.zeros(2, dtype=np.float32))
    path = _wrapper(env).identifier.save(tmp_path / "lib.npz")
    test_env = make_situation_env("sa_envs/ASV-LakeWaves-v0", library=path)
    clone = test_env.spec.make()
    try:
        assert not _wrapper(clone).identifier.training  # frozen, as the original
        np.testing.assert_array_equal(
            _wrapper(clone).identifier.prior.mu, _wrapper(env).identifier.prior.mu
        )
    finally:
        for e in (env, test_env, clone):
            e.close()
