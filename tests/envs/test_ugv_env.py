"""The UGV environments' contract: registration, checkers, determinism, info, options, errors."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sa_envs
from sa_envs.core.state import GROUND_STATE_LAYOUT, UGV_STATE_LAYOUT
from sa_envs.ugv.surfaces import TERRAIN_CLASSES

UGV_IDS = [
    "sa_envs/UGV-InspectionWorld-v0",
    "sa_envs/UGV-Terrain-D1-v0",
    "sa_envs/UGV-Terrain-D2-v0",
    "sa_envs/UGV-Terrain-D3-v0",
    "sa_envs/UGV-Terrain-D4-v0",
]
INFO_KEYS = {
    "state",
    "latent",
    "latent_name",
    "wheel_latents",
    "success",
    "flipped",
    "out_of_bounds",
    "timeout",
    "distance_to_goal",
    "goal",
    "sim_time",
}


@pytest.fixture(scope="module")
def d1():
    env = gym.make("sa_envs/UGV-Terrain-D1-v0")
    yield env
    env.close()


def rollout(env, seed, actions, options=None):
    obs, _ = env.reset(seed=seed, options=options)
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    return np.array(out)


def test_ids_are_registered():
    assert [i for i in sa_envs.ENV_IDS if i.startswith("sa_envs/UGV")] == UGV_IDS


@pytest.mark.parametrize("env_id", UGV_IDS)
def test_gymnasium_and_sb3_checkers_pass(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper's action box is not [-1, 1]^2: a warning
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
    assert env.unwrapped.state_layout is UGV_STATE_LAYOUT
    env.close()


def test_spaces(d1):
    assert d1.action_space.dtype == np.float32
    np.testing.assert_allclose(d1.action_space.low, [-1, -np.pi / 2], rtol=1e-6)
    np.testing.assert_allclose(d1.action_space.high, [1, np.pi / 2], rtol=1e-6)
    assert d1.observation_space.shape == (19,) and d1.observation_space.dtype == np.float32


def test_same_seed_same_actions_same_observations(d1):
    actions = np.random.default_rng(0).uniform([-1, -1.5], [1, 1.5], (40, 2)).astype(np.float32)
    first = rollout(d1, 7, actions)
    rollout(d1, 8, actions[:10])  # an episode in between must not leak into the next one
    again = rollout(d1, 7, actions)
    fresh = gym.make("sa_envs/UGV-Terrain-D1-v0")
    other_env = rollout(fresh, 7, actions)
    fresh.close()
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, other_env)
    assert not np.array_equal(first[0], rollout(d1, 8, [])[0])


def test_info_has_state_latent_and_evaluation_keys(d1):
    obs, info = d1.reset(seed=3)
    for _ in range(3):
        assert INFO_KEYS <= set(info)
        s = info["state"]
        assert s.dtype == np.float64 and s.shape == (16,)
        np.testing.assert_allclose(obs[:16], s.astype(np.float32))
        assert 0 <= info["latent"] < len(TERRAIN_CLASSES)
        assert info["latent_name"] == TERRAIN_CLASSES[info["latent"]].name
        assert info["latent"] == d1.unwrapped.terrain.patch_at(s[:2])
        assert info["distance_to_goal"] == pytest.approx(np.linalg.norm(info["goal"] - s[:2]))
        obs, _, _, _, info = d1.step(np.array([0.5, 0.0], dtype=np.float32))
    assert info["sim_time"] == pytest.approx(0.3)


def test_latent_never_enters_the_observation(d1):
    _, info = d1.reset(seed=3)
    assert d1.observation_space.shape[0] == UGV_STATE_LAYOUT.size + 3


def test_start_and_goal_options(d1):
    start, goal = [3.0, -4.0, 0.5], [10.0, 2.0]
    obs, info = d1.reset(seed=0, options={"start": start, "goal": goal})
    s = info["state"]
    np.testing.assert_allclose(s[:2], start[:2], atol=0.15)
    assert s[5] == pytest.approx(start[2], abs=0.1)
    np.testing.assert_allclose(info["goal"], goal)
    # goal relative to the robot, in its yaw-aligned frame
    dx, dy = np.subtract(goal, s[:2])
    c, sn = np.cos(s[5]), np.sin(s[5])
    np.testing.assert_allclose(obs[16:18], [c * dx + sn * dy, -sn * dx + c * dy], atol=1e-4)
    # the same options replay the same episode start whatever the seed
    obs2, _ = d1.reset(seed=99, options={"start": start, "goal": goal})
    np.testing.assert_array_equal(obs, obs2)


def test_drawn_goals_are_in_the_distance_band(d1):
    lo, hi = d1.unwrapped.task.distance_band
    for seed in range(5):
        _, info = d1.reset(seed=seed)
        assert lo - 0.3 <= info["distance_to_goal"] <= hi + 0.3


def test_dense_reward_is_progress(d1):
    _, info = d1.reset(seed=0, options={"start": [0.0, 0.0, 0.0], "goal": [12.0, 0.0]})
    total, d0 = 0.0, info["distance_to_goal"]
    for _ in range(20):
        _, r, term, trunc, info = d1.step(np.array([1.0, 0.0], dtype=np.float32))
        total += r
    assert total == pytest.approx(d0 - info["distance_to_goal"], abs=1e-9)
    assert total > 0.5


def test_reaching_the_goal_is_success(d1):
    _, info = d1.reset(seed=0, options={"start": [0.0, 0.0, 0.0], "goal": [2.0, 0.0]})
    for _ in range(40):
        _, r, term, trunc, info = d1.step(np.array([1.0, 0.0], dtype=np.float32))
        if term:
            break
    assert term and info["success"] and not info["flipped"]
    assert r > 5.0  # the success bonus


def test_timeout_truncates():
    env = gym.make("sa_envs/UGV-Terrain-D1-v0", max_episode_s=1.0)
    env.reset(seed=0)
    ends = [env.step(np.zeros(2, dtype=np.float32))[2:] for _ in range(10)]
    assert not any(term or trunc for term, trunc, _ in ends[:-1])
    term, trunc, info = ends[-1]
    assert trunc and not term and info["timeout"]
    env.close()


def test_flip_terminates(d1):
    d1.reset(seed=0)
    sim = d1.unwrapped.sim
    pos, _ = sim.client.getBasePositionAndOrientation(sim.robot.body)
    upside_down = sim.client.getQuaternionFromEuler([np.pi, 0.0, 0.0])
    sim.client.resetBasePositionAndOrientation(
        sim.robot.body, [pos[0], pos[1], pos[2] + 0.3], upside_down
    )
    _, r, term, trunc, info = d1.step(np.zeros(2, dtype=np.float32))
    assert term and info["flipped"] and not info["success"]
    assert r < -5.0


def test_out_of_box_actions_are_clipped(d1):
    big = rollout(d1, 1, [np.array([5.0, -9.0], dtype=np.float32)] * 5)
    edge = rollout(d1, 1, [np.array([1.0, -np.pi / 2], dtype=np.float32)] * 5)
    np.testing.assert_array_equal(big, edge)


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf]])
def test_non_finite_action_raises(d1, bad):
    d1.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        d1.step(np.array(bad, dtype=np.float32))


def test_wrong_action_shape_raises(d1):
    d1.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        d1.step(np.zeros(3, dtype=np.float32))


def test_unknown_reset_option_raises_naming_it(d1):
    with pytest.raises(ValueError, match="wheather"):
        d1.reset(seed=0, options={"wheather": 1})


def test_bad_start_raises(d1):
    with pytest.raises(ValueError, match="outside the map"):
        d1.reset(seed=0, options={"start": [500.0, 0.0]})
    with pytest.raises(ValueError, match="start"):
        d1.reset(seed=0, options={"start": [1.0, 2.0, 3.0, 4.0]})


def test_unknown_constructor_kwarg_raises_type_error():
    with pytest.raises(TypeError, match="frobnicate"):
        gym.make("sa_envs/UGV-Terrain-D1-v0", frobnicate=3)


def test_unknown_world_raises():
    from sa_envs.ugv.env import UGVEnv

    with pytest.raises(ValueError, match="unknown world"):
        UGVEnv("D9")


def test_step_before_reset_raises():
    from sa_envs.ugv.env import UGVEnv

    env = UGVEnv("D2")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))
    env.close()


def test_rgb_array_render_is_headless():
    env = gym.make("sa_envs/UGV-Terrain-D2-v0", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8 and img.std() > 5
    env.close()
    plain = gym.make("sa_envs/UGV-Terrain-D2-v0")
    plain.reset(seed=0)
    assert plain.render() is None  # no render_mode, no image
    plain.close()


def test_obstacles_are_off_by_default_and_exposed_when_on(d1):
    d1.reset(seed=0)
    assert d1.unwrapped.obstacles.shape == (0, 3)
    env = gym.make("sa_envs/UGV-Terrain-D3-v0", n_obstacles=4)
    _, info = env.reset(seed=2)
    obst = env.unwrapped.obstacles
    assert obst.shape == (4, 3)
    for x, y, r in obst:
        assert np.hypot(*(info["goal"] - [x, y])) > r + 2.0
        assert np.hypot(*(info["state"][:2] - [x, y])) > r + 1.5
    env.close()


def test_state_layout_adds_the_motor_readings_after_the_papers_entries():
    assert UGV_STATE_LAYOUT.names[:12] == GROUND_STATE_LAYOUT.names
    assert UGV_STATE_LAYOUT.names[12:] == (
        "wheel_speed_left", "wheel_speed_right", "torque_left", "torque_right",
    )  # fmt: skip
    assert UGV_STATE_LAYOUT.position == (0, 1, 2) and UGV_STATE_LAYOUT.angles == (3, 4, 5)


def test_paper_preset_sees_the_papers_26_d_situation_vector():
    from sa_agents.situation import TransitionFeaturizer
    from sa_agents.wrappers import identifier_defaults

    full = TransitionFeaturizer(UGV_STATE_LAYOUT, 2)
    paper = TransitionFeaturizer(GROUND_STATE_LAYOUT, 2)
    sel = identifier_defaults("sa_envs/UGV-Terrain-D1-v0", "paper").select
    assert full.dim == 34 and paper.dim == 26
    assert [full.names[i] for i in sel] == list(paper.names)
    dyn = identifier_defaults("sa_envs/UGV-Terrain-D1-v0", "dynamics")
    assert [full.names[i] for i in dyn.select[dyn.n_inputs :]] == [
        "vx", "wz", "torque_left", "torque_right",
    ]  # fmt: skip
    assert dyn.n_inputs == full.input_dim
