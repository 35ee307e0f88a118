"""``sa_envs/ASV-LakeWaves-v0``: env checkers, the state/latent contract, seeded determinism,
switching inside the stated interval, bad input, rendering, and that each sea state changes
the dynamics measurably."""

import gymnasium as gym
import numpy as np
import pytest
from asv_physics import motion_table
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sa_envs
from sa_envs.asv.env import SEA_STATES, LakeWavesEnv
from sa_envs.core.state import GROUND_STATE_LAYOUT

ENV_ID = "sa_envs/ASV-LakeWaves-v0"
NO_SWITCH = (10_000, 10_000)


def test_asv_registered_and_checkers_pass():
    assert ENV_ID in sa_envs.ENV_IDS
    env = gym.make(ENV_ID)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    env.close()
    env = gym.make(ENV_ID, render_mode="rgb_array")
    gym_check_env(env.unwrapped, skip_render_check=True)  # its render check also makes "human"
    env.close()


def test_asv_contract_state_latent_and_obs():
    env = LakeWavesEnv()
    obs, info = env.reset(seed=3)
    env.action_space.seed(3)
    assert env.state_layout is GROUND_STATE_LAYOUT
    assert env.action_space.dtype == np.float32 and env.observation_space.dtype == np.float32
    for _ in range(3):
        assert obs.shape == (15,) and obs.dtype == np.float32
        assert info["state"].shape == (12,) and info["state"].dtype == np.float64
        np.testing.assert_allclose(obs[:12], info["state"].astype(np.float32))
        assert info["latent_name"] == SEA_STATES.names[info["latent"]]
        # Target in the body frame: rotating it back gives target - position.
        yaw = info["state"][5]
        rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        np.testing.assert_allclose(
            rot @ obs[12:14], info["goal"] - info["state"][:2], atol=1e-4, rtol=1e-5
        )
        assert obs[14] == pytest.approx(-info["state"][2], abs=1e-6)
        obs, _, _, _, info = env.step(env.action_space.sample())
    keys = ("success", "distance_to_goal", "targets_reached", "out_of_bounds", "capsized")
    for key in (*keys, "flipped", "timeout", "sim_time", "switched"):
        assert key in info
    env.close()


def _rollout(seed: int, n: int, actions: np.ndarray, **kwargs):
    env = LakeWavesEnv(**kwargs)
    obs, info = env.reset(seed=seed)
    out, lat = [obs], [info["latent"]]
    for a in actions[:n]:
        obs, _, term, trunc, info = env.step(a)
        out.append(obs)
        lat.append(info["latent"])
        if term or trunc:
            break
    env.close()
    return np.array(out), np.array(lat)


def test_asv_seeded_determinism_including_switches_and_waves():
    actions = np.random.default_rng(0).uniform(-1, 1, (240, 2)).astype(np.float32)
    o1, l1 = _rollout(11, 240, actions, switch_interval=(20, 40))
    o2, l2 = _rollout(11, 240, actions, switch_interval=(20, 40))
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(l1, l2)
    assert len(np.unique(l1)) > 1  # the comparison did cover switches
    o3, l3 = _rollout(12, 240, actions, switch_interval=(20, 40))
    assert not np.array_equal(o1[:, :3], o3[:, :3]) and not np.array_equal(l1, l3)


def test_asv_switches_inside_the_stated_interval():
    env = LakeWavesEnv(max_episode_steps=100_000)  # default interval 50-150 steps
    low, high = env.schedule.interval
    assert (low, high) == (50, 150)
    for seed in (0, 1):
        _, info = env.reset(seed=seed, options={"start": (0.0, 0.0), "goal": (15.0, 15.0)})
        lat, switched = [info["latent"]], [info["switched"]]
        for _ in range(900):
            _, _, term, _, info = env.step(np.zeros(2, dtype=np.float32))
            assert not term
            lat.append(info["latent"])
            switched.append(info["switched"])
        lat = np.array(lat)
        starts = np.flatnonzero(np.diff(lat)) + 1  # first step under a new sea state
        assert len(starts) >= 900 // high
        np.testing.assert_array_equal(np.flatnonzero(switched), starts)
        lengths = np.diff(np.concatenate([[1], starts]))  # steps 1.. are under the initial state
        assert np.all((lengths >= low) & (lengths <= high)), lengths
        assert np.all(lat[starts] != lat[starts - 1])
    env.close()


def test_asv_each_sea_state_changes_the_dynamics_measurably():
    """Same action, same seeds: vertical acceleration, heave and roll-rate spread rank
    calm < ripples < high_waves with clear gaps (numbers: ``python benchmarks/asv_physics.py``)."""
    calm, rip, high = motion_table(seeds=(0, 1), steps=150)
    assert (calm.name, rip.name, high.name) == SEA_STATES.names
    assert calm.acc_z_std < 1e-3 and calm.heave_std < 1e-4 and calm.roll_rate_std < 1e-3
    assert rip.acc_z_std > 0.3 and rip.roll_rate_std > 0.08 and rip.pitch_rate_std > 0.1
    assert high.acc_z_std > 1.4 * rip.acc_z_std
    assert high.heave_std > 3.0 * rip.heave_std
    assert high.roll_rate_std > 1.5 * rip.roll_rate_std
    assert high.roll_std_deg > 2.0 * rip.roll_std_deg
    assert calm.sway_std < 1e-3 < rip.sway_std and high.sway_std > 2.0 * rip.sway_std


def test_asv_bad_input():
    env = LakeWavesEnv()
    with pytest.raises(RuntimeError):
        env.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError):
        env.step(np.array([0.0, np.inf], dtype=np.float32))
    with pytest.raises(ValueError):
        env.step(np.zeros(3, dtype=np.float32))
    bad_options = (
        {"wind": 1},
        {"sea_state": "storm"},
        {"sea_state": 7},
        {"start": (0.0,)},
        {"start": (25.0, 0.0)},
        {"goal": (0.0, np.nan)},
        {"targets": [(1.0, 1.0), (0.0, 30.0)]},
    )
    for bad in bad_options:
        with pytest.raises(ValueError):
            env.reset(seed=0, options=bad)
    with pytest.raises(TypeError):
        LakeWavesEnv(wave_height=2.0)
    with pytest.raises(TypeError):
        gym.make(ENV_ID, wave_height=2.0)
    env.close()


def test_asv_out_of_box_actions_are_clipped():
    def run(action):
        env = LakeWavesEnv()
        env.reset(seed=4)
        for _ in range(5):
            obs, *_ = env.step(np.asarray(action, dtype=np.float32))
        env.close()
        return obs

    np.testing.assert_array_equal(run([5.0, -3.0]), run([1.0, -1.0]))


def test_asv_reset_options_fix_start_targets_and_sea_state():
    env = LakeWavesEnv(n_targets=2)
    obs, info = env.reset(
        seed=0,
        options={
            "start": (1.0, -2.0, 0.5),
            "targets": [(5.0, 5.0), (-5.0, 3.0)],
            "sea_state": "ripples",
        },
    )
    np.testing.assert_allclose(info["state"][:2], [1.0, -2.0])
    assert info["state"][5] == pytest.approx(0.5)
    np.testing.assert_allclose(info["goal"], [5.0, 5.0])
    assert info["latent_name"] == "ripples"
    env.close()


def test_asv_reaching_all_targets_succeeds():
    env = LakeWavesEnv(n_targets=2, switch_interval=NO_SWITCH)
    obs, _ = env.reset(
        seed=0, options={"sea_state": "calm", "start": (0, 0, 0), "targets": [(6, 0), (6, 6)]}
    )
    total, info = 0.0, {}
    for _ in range(300):
        bearing = np.arctan2(obs[13], obs[12])
        a = np.array([max(np.cos(bearing), 0.0), np.clip(2 * bearing, -1, 1)], dtype=np.float32)
        obs, r, term, trunc, info = env.step(a)
        total += r
        if term or trunc:
            break
    assert info["success"] and term and info["targets_reached"] == 2
    assert total > 20.0
    env.close()


def test_asv_leaving_the_lake_terminates():
    env = LakeWavesEnv(lake_size=20.0, target_distance=(2.0, 3.0))
    env.reset(seed=0, options={"start": (8.0, 0.0, 0.0), "goal": (0.0, 0.0), "sea_state": "calm"})
    for _ in range(100):
        _, r, term, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if term:
            break
    assert term and info["out_of_bounds"] and not info["success"] and r < -5
    env.close()


def test_asv_human_render_without_display_warns_and_runs_headless(monkeypatch):
    """As the UGV and QuadX: pybullet's GUI would kill Python without a display."""
    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.warns(RuntimeWarning, match="needs a display"):
        env = LakeWavesEnv(render_mode="human")
    try:
        assert env.sim.gui is False
        env.reset(seed=0)
        env.step(np.zeros(2, np.float32))
        assert env.render() is None
    finally:
        env.close()


def test_asv_rgb_array_render_headless_and_leaves_the_physics_alone():
    actions = np.random.default_rng(2).uniform(-1, 1, (12, 2)).astype(np.float32)
    plain, _ = _rollout(5, 12, actions)
    env = gym.make(ENV_ID, render_mode="rgb_array")
    obs, _ = env.reset(seed=5)
    rendered = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        img = env.render()
        rendered.append(obs)
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8 and img.std() > 1.0
    assert len(env.unwrapped._water.tiles) == 25 * 25
    env.close()
    np.testing.assert_array_equal(np.array(rendered), plain)


def test_asv_truncates_after_max_episode_steps():
    env = LakeWavesEnv(max_episode_steps=5)
    env.reset(seed=0, options={"start": (0.0, 0.0), "goal": (10.0, 10.0)})
    flags = [env.step(np.zeros(2, dtype=np.float32))[2:5] for _ in range(5)]
    assert [t for _, t, _ in flags] == [False] * 4 + [True]
    assert not any(term for term, _, _ in flags) and flags[-1][2]["timeout"]
    assert flags[-1][2]["sim_time"] == pytest.approx(0.5)
    env.close()
