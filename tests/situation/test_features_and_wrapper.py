"""Situation vectors and the observation wrapper on a small env with hidden switching drag."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from sa_agents import SituationObservationWrapper, make_situation_env
from sa_agents.situation import SituationIdentifier, TransitionFeaturizer
from sa_envs.core import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT
from tests.situation.toy_env import HiddenDragEnv

TOY_ID = "sa_tests/HiddenDrag-v0"
if TOY_ID not in gym.registry:
    gym.register(TOY_ID, entry_point="tests.situation.toy_env:HiddenDragEnv")


def test_situation_vector_dimensions_and_content():
    ugv = TransitionFeaturizer(GROUND_STATE_LAYOUT, 2)
    quad = TransitionFeaturizer(QUADX_STATE_LAYOUT, 4)
    assert (ugv.dim, quad.dim) == (26, 28)
    s0 = np.arange(12, dtype=float)
    s1 = s0 + 0.5
    x = ugv(s0, [0.3, -0.2], s1)
    f1 = x[14:]
    assert "x" not in ugv.state_feature_names and "sin_yaw" in ugv.state_feature_names
    assert f1[ugv.state_feature_names.index("sin_roll")] == pytest.approx(np.sin(3.5))
    assert f1[ugv.state_feature_names.index("cos_yaw")] == pytest.approx(np.cos(5.5))
    assert f1[ugv.state_feature_names.index("wz")] == pytest.approx(11.5)
    np.testing.assert_allclose(x[12:14], [0.3, -0.2])
    # positions are dropped: moving the robot changes nothing
    shifted = s1.copy()
    shifted[:3] += 100.0
    np.testing.assert_array_equal(ugv(s0, [0.3, -0.2], shifted), x)
    with pytest.raises(ValueError, match="shape"):
        ugv(s0[:11], [0, 0], s1)
    with pytest.raises(ValueError, match="non-finite"):
        ugv(s0, [np.nan, 0], s1)


def _wrapped(**kw):
    kw.setdefault("tau", 5.0)
    kw.setdefault("min_support", 25)
    return SituationObservationWrapper(HiddenDragEnv(), **kw)


def test_wrapper_widens_observation_and_reports_situation():
    env = _wrapped()
    assert env.observation_space.shape == (13,)
    obs, info = env.reset(seed=0)
    assert obs.shape == (13,) and obs.dtype == np.float32 and obs[-1] == 0.0
    assert info["situation"]["id"] == -1
    rng = np.random.default_rng(0)
    ids, latents, cps = [], [], []
    for _ in range(3):
        env.reset(seed=int(rng.integers(1e6)))
        for _ in range(200):
            obs, _, term, trunc, info = env.step(rng.uniform([-1, -1.5], [1, 1.5]))
            sit = info["situation"]
            assert set(sit) >= {"id", "symbol", "changepoint", "run_length"}
            assert obs[-1] == np.float32(sit["symbol"][0])
            ids.append(sit["id"])
            latents.append(info["latent"])
            cps.append(sit["changepoint"])
    assert len(env.identifier.library) >= 2  # entries grow from the closed runs
    assert sum(cps) >= 3
    # the paper's identifier does not recover the drag here (NMI 0.04 after step 300, the
    # ids never equal the condition): the filter's test below is the one that measures it


def test_filter_identifier_through_the_wrapper_recovers_the_hidden_drag():
    """The dynamics-filter identifier in the wrapper, learning online on the toy: after its
    first refits (step 300 on) its ids carry the hidden drag (measured NMI 0.84, agreement
    0.98 up to the ids' naming)."""
    from sa_agents.situation.metrics import normalized_mutual_information as nmi

    env = SituationObservationWrapper(
        HiddenDragEnv(), kind="filter", warmup=100, refit_min=200, refit_every=200,
        n_situations=2,
    )  # fmt: skip
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    ids, latents = [], []
    for _ in range(3):
        env.reset(seed=int(rng.integers(1e6)))
        for _ in range(200):
            _, _, _, _, info = env.step(rng.uniform([-1, -1.5], [1, 1.5]))
            ids.append(info["situation"]["id"])
            latents.append(info["latent"])
    ids, latents = np.array(ids[300:]), np.array(latents[300:])
    assert nmi(ids, latents) >= 0.8
    assert max(np.mean(ids == latents), np.mean(ids == 1 - latents)) >= 0.95


def test_wrapper_passes_gymnasium_and_sb3_checks():
    gym_check_env(_wrapped(), skip_render_check=True)
    sb3_check_env(_wrapped())


def test_wrapper_works_in_sb3_vec_envs_and_pickles():
    env = _wrapped()
    env.reset(seed=1)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.observation_space == env.observation_space
    for vec_cls in (DummyVecEnv, SubprocVecEnv):
        vec = vec_cls([_wrapped, _wrapped])
        try:
            obs = vec.reset()
            assert obs.shape == (2, 13)
            for _ in range(5):
                obs, rew, done, infos = vec.step(np.zeros((2, 2), dtype=np.float32))
            assert "situation" in infos[0]
        finally:
            vec.close()


def test_one_liner_and_frozen_library(tmp_path):
    env = make_situation_env(TOY_ID, tau=5.0, min_support=25)
    rng = np.random.default_rng(2)
    for ep in range(3):
        env.reset(seed=ep)
        for _ in range(200):
            env.step(rng.uniform([-1, -1.5], [1, 1.5]))
    n = len(env.identifier.library)
    assert n >= 1
    path = env.identifier.save(tmp_path / "toy.npz")
    test_env = make_situation_env(TOY_ID, library=path)
    assert not test_env.identifier.training
    test_env.reset(seed=10)
    for _ in range(200):
        _, _, _, _, info = test_env.step(rng.uniform([-1, -1.5], [1, 1.5]))
    assert len(test_env.identifier.library) == n and info["situation"]["id"] >= 0
    with pytest.raises(TypeError, match="saved library"):
        make_situation_env(TOY_ID, library=path, tau=3.0)


def test_wrapper_rejects_what_it_cannot_handle():
    class NoLayout(HiddenDragEnv):
        state_layout = None

        def __init__(self):
            super().__init__()
            self.state_layout = None

    with pytest.raises(ValueError, match="state_layout"):
        SituationObservationWrapper(NoLayout())
    with pytest.raises(TypeError, match="not used"):
        SituationObservationWrapper(HiddenDragEnv(), identifier=SituationIdentifier(26), tau=3.0)
    env = _wrapped()
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
