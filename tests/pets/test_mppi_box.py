"""The planner's own action box (``MPPIConfig.action_low`` / ``action_high``): intersected with
the env's, every sample and every returned action inside it, exact mapping to env units,
validation errors, and the bounds surviving to_dict / JSON / agent save-load."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import sa_envs  # noqa: F401
from baselines.compare.presets import get_preset
from baselines.methods import build_method
from sa_agents.pets.costs import GoalCost
from sa_agents.pets.dynamics import DubinsDynamics
from sa_agents.pets.mppi import MPPI, MPPIConfig

LOW = np.array([-1.0, -np.pi / 2])
HIGH = np.array([1.0, np.pi / 2])


def test_box_is_the_intersection_with_the_envs():
    cfg = MPPIConfig(action_low=(-0.5, -9.0), action_high=(2.0, 0.25))
    lo, hi = cfg.box(LOW, HIGH)
    np.testing.assert_array_equal(lo, [-0.5, -np.pi / 2])
    np.testing.assert_array_equal(hi, [1.0, 0.25])
    # one bound alone narrows only that side
    lo, hi = MPPIConfig(action_high=(0.5, 0.5)).box(LOW, HIGH)
    np.testing.assert_array_equal(lo, LOW)
    np.testing.assert_array_equal(hi, [0.5, 0.5])


def test_samples_and_actions_stay_in_the_narrowed_box_and_map_exactly():
    cfg = MPPIConfig(horizon=6, population=4000, sigma=3.0, beta=1.0,
                     action_low=(0.2, -0.3), action_high=(0.6, 0.1))  # fmt: skip
    p = MPPI(LOW, HIGH, cfg, seed=3)
    a = p.to_env(p.sample_population())
    assert a[..., 0].min().item() == pytest.approx(0.2)  # sigma 3: the bounds are hit
    assert a[..., 0].max().item() == pytest.approx(0.6)
    assert a[..., 1].min().item() == pytest.approx(-0.3)
    assert a[..., 1].max().item() == pytest.approx(0.1)
    # normalized 0 is the box's centre, +-1 its edges
    np.testing.assert_allclose(p.to_env(torch.zeros(2)).numpy(), [0.4, -0.1], atol=1e-7)
    np.testing.assert_allclose(p.to_env(torch.ones(2)).numpy(), [0.6, 0.1], atol=1e-7)
    cost = GoalCost(np.array([3.0, 3.0]))  # far: the plan pushes against the box
    for _ in range(5):
        act = p.plan(np.zeros(12), DubinsDynamics(dt=0.1), cost)
        assert 0.2 - 1e-6 <= act[0] <= 0.6 + 1e-6 and -0.3 - 1e-6 <= act[1] <= 0.1 + 1e-6


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"action_low": (0.0, float("nan"))}, "action_low must be finite numbers"),
        ({"action_high": ()}, "action_high must be finite numbers"),
        ({"action_low": (0.0,), "action_high": (1.0, 1.0)}, "action_low has 1 entries"),
        ({"action_low": (0.0, 1.0), "action_high": (1.0, 1.0)}, "need action_high > action_low"),
    ],
)
def test_bad_bounds_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MPPIConfig(**kwargs)


def test_bounds_of_the_wrong_length_or_outside_the_env_box_are_refused():
    with pytest.raises(ValueError, match="action_low has 3 entries for 2 action dims"):
        MPPI(LOW, HIGH, MPPIConfig(action_low=(0.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="is empty inside the env's"):
        MPPI(LOW, HIGH, MPPIConfig(action_low=(1.5, 0.0)))


def test_bounds_round_trip_through_json_as_tuples():
    cfg = MPPIConfig(action_low=[-3.0, -3.0, -0.8, 0.0], action_high=[3.0, 3.0, 0.8, 0.8])
    assert cfg.action_low == (-3.0, -3.0, -0.8, 0.0)  # lists become tuples
    back = MPPIConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg and hash(back) == hash(cfg)
    assert MPPIConfig.from_dict(MPPIConfig().to_dict()) == MPPIConfig()


def test_the_cpu_preset_plans_the_quadrotor_inside_its_yaw_box_and_saves_it(tmp_path):
    env_id = "sa_envs/QuadX-GatesWind-E1-v0"
    env = gym.make(env_id)
    preset = get_preset("cpu")
    agent = build_method("PETS", env, env_id, 0, preset).agent
    box = preset.platform_planner["quadx"]
    assert agent.config.planner.population == 250  # planner_overrides still apply
    np.testing.assert_allclose(agent.planner.to_env(torch.tensor([-1.0] * 4)).numpy(),
                               box["action_low"], atol=1e-6)  # fmt: skip
    np.testing.assert_allclose(agent.planner.to_env(torch.tensor([1.0] * 4)).numpy(),
                               box["action_high"], atol=1e-6)  # fmt: skip
    # the ground robot gets no quadrotor box
    ugv_id = "sa_envs/UGV-Terrain-D1-v0"
    ugv = build_method("PETS", gym.make(ugv_id), ugv_id, 0, preset).agent
    assert ugv.config.planner.action_low is None and ugv.config.planner.action_high is None
    agent.save(tmp_path / "a.npz")
    from sa_agents.pets.agent import SAPETSAgent

    back = SAPETSAgent.load(tmp_path / "a.npz", env)
    assert back.config.planner == agent.config.planner
    np.testing.assert_array_equal(back.planner._half.numpy(), agent.planner._half.numpy())
    env.close()
