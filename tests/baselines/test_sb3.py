"""SB3 baselines: env checks, short trainings, seeding, the controller interface, save/load."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from baselines.sb3 import (
    ALGOS,
    SB3Controller,
    default_algo_kwargs,
    load_sb3,
    make_env_fn,
    make_vec_env,
    save_situation_library,
    train_sb3,
)
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.vec_wrapper import SituationVecEnvWrapper

UGV = "sa_envs/UGV-Terrain-D1-v0"
QUADX = "sa_envs/QuadX-GatesWind-E1-v0"


def _obs_batch(env_id: str, situation: bool, n: int = 20) -> np.ndarray:
    """Observations from a short random walk: a fixed probe set for comparing policies."""
    env = make_env_fn(env_id, situation, seed=123)()
    obs, _ = env.reset()
    out = [obs]
    for _ in range(n - 1):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            obs, _ = env.reset()
        out.append(obs)
    env.close()
    return np.asarray(out, dtype=np.float32)


@pytest.mark.parametrize("env_id", [UGV, QUADX])
@pytest.mark.parametrize("situation", [False, True])
def test_check_env_passes(env_id, situation):
    env = make_env_fn(env_id, situation, seed=0)()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*symmetric and normalized Box action.*")
        check_env(env, warn=True)
    env.close()


def test_situation_obs_is_plain_plus_symbol():
    plain = make_env_fn(UGV, False, seed=0)()
    sit = make_env_fn(UGV, True, seed=0)()
    k = sit.get_wrapper_attr("identifier").symbol_dim
    assert k >= 1
    assert sit.observation_space.shape == (plain.observation_space.shape[0] + k,)
    o_plain, _ = plain.reset()
    o_sit, info = sit.reset()
    # same seed: the first part is the plain observation, the tail the (still empty) symbol
    np.testing.assert_allclose(o_sit[:-k], o_plain)
    assert info["situation"]["id"] == -1
    plain.close()
    sit.close()


def test_make_env_fn_seeds_first_reset():
    a, b = make_env_fn(UGV, False, seed=5)(), make_env_fn(UGV, False, seed=5)()
    np.testing.assert_array_equal(a.reset()[0], b.reset()[0])
    np.testing.assert_array_equal(a.action_space.sample(), b.action_space.sample())
    c = make_env_fn(UGV, False, seed=6)()
    assert not np.array_equal(make_env_fn(UGV, False, seed=5)().reset()[0], c.reset()[0])


def test_make_vec_env_seeds_each_sub_env():
    venv = make_vec_env(UGV, n_envs=2, seed=3)
    assert isinstance(venv, DummyVecEnv) and venv.num_envs == 2
    obs = venv.reset()
    ref0, _ = make_env_fn(UGV, False, seed=3)().reset()
    ref1, _ = make_env_fn(UGV, False, seed=4)().reset()
    np.testing.assert_allclose(obs[0], ref0)
    np.testing.assert_allclose(obs[1], ref1)
    venv.close()


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_each_algo_trains_and_acts_in_space(algo):
    model = train_sb3(algo, UGV, situation=True, timesteps=200, seed=0)
    assert model.num_timesteps >= 200
    ctrl = SB3Controller(model)
    env = make_env_fn(UGV, True, seed=1)()
    obs, info = env.reset()
    ctrl.reset()
    for _ in range(10):
        a = ctrl.act(obs, info)
        assert a.shape == env.action_space.shape
        assert env.action_space.contains(a.astype(env.action_space.dtype))
        obs2, _, term, trunc, info = env.step(a)
        assert ctrl.predict_next(obs, a) is None
        ctrl.observe(obs, a, obs2, info)
        obs = obs2
        if term or trunc:
            obs, info = env.reset()
    with pytest.raises(ValueError, match="trained on"):
        ctrl.act(obs[:-1], info)  # a plain observation for a situation-trained policy
    env.close()
    model.get_env().close()


def test_ppo_seeded_training_is_deterministic():
    probe = _obs_batch(UGV, False)
    acts = []
    for seed in (7, 7, 8):
        model = train_sb3("PPO", UGV, situation=False, timesteps=128, seed=seed)
        acts.append(model.predict(probe, deterministic=True)[0])
        model.get_env().close()
    np.testing.assert_array_equal(acts[0], acts[1])
    assert not np.allclose(acts[0], acts[2])  # the seed matters, so the check has teeth


def test_small_budget_defaults():
    for algo in ("SAC", "TD3"):
        kw = default_algo_kwargs(algo, timesteps=40, n_envs=1, action_dim=2)
        assert kw["learning_starts"] <= 40
    assert default_algo_kwargs("TD3", 1000, 1, 2)["action_noise"] is not None
    ppo = default_algo_kwargs("PPO", timesteps=300, n_envs=2, action_dim=2)
    assert ppo["n_steps"] * 2 <= 300 and (ppo["n_steps"] * 2) % ppo["batch_size"] == 0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"algo": "DQN"}, "unknown algorithm"),
        ({"timesteps": 0}, "timesteps"),
        ({"timesteps": 1.5}, "timesteps"),
        ({"vec": "gym"}, "vec must be"),
        ({"n_envs": 0}, "n_envs"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    args = {"algo": "PPO", "env_id": UGV, "situation": False, "timesteps": 64} | kwargs
    with pytest.raises(ValueError, match=match):
        train_sb3(**args)


def test_subproc_save_load_and_frozen_library(tmp_path):
    # the default identifier (the filter preset's), its warm-up shortened to fit 128 steps
    model = train_sb3(
        "PPO", UGV, situation=True, timesteps=128, seed=0, n_envs=2, vec="subproc",
        identifier_kwargs={"warmup": 40},
    )  # fmt: skip
    venv = model.get_env()  # one identifier, in this process, for both workers
    assert isinstance(venv, SituationVecEnvWrapper) and isinstance(venv.venv, SubprocVecEnv)
    assert isinstance(venv.identifier, DynamicsIdentifier)
    assert venv.identifier.prior is not None  # 128 steps: past the warm-up
    lib = save_situation_library(model, tmp_path / "lib.npz")
    saved = DynamicsIdentifier.load(lib)
    np.testing.assert_array_equal(saved.prior.M, venv.identifier.prior.M)
    assert len(saved.library) == len(venv.identifier.library)
    model.save(tmp_path / "ppo.zip")
    model.get_env().close()
    loaded = load_sb3(tmp_path / "ppo.zip", "ppo")
    probe = _obs_batch(UGV, True)
    np.testing.assert_array_equal(
        loaded.predict(probe, deterministic=True)[0], model.predict(probe, deterministic=True)[0]
    )
    env = make_env_fn(UGV, True, seed=0, library=lib)()
    assert not env.get_wrapper_attr("identifier").training
    obs, info = env.reset()
    assert SB3Controller(loaded).act(obs, info).shape == (2,)
    env.close()
    with pytest.raises(ValueError, match="situation=True"):
        make_env_fn(UGV, False, seed=0, library=lib)


def test_env_fn_returns_a_single_gym_env():
    # the thunk returns a plain gym.Env (SB3 rejects gymnasium's VectorEnv)
    env = make_env_fn(UGV, False, seed=0)()
    assert isinstance(env, gym.Env) and not isinstance(env, gym.vector.VectorEnv)
    env.close()
