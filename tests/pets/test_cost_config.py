"""CostConfig: the planner's task-cost settings, typed and checked once where a dict comes in
(AgentConfig, task_cost, a saved agent's header)."""

from __future__ import annotations

import dataclasses
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.pets.cost_config import GATES_SETTINGS, GOAL_SETTINGS, CostConfig
from sa_agents.pets.costs import GatesCost, GoalCost, task_cost
from sa_agents.util import load_npz_checked, save_npz_atomic

UGV = "sa_envs/UGV-Terrain-D1-v0"
QUAD = "sa_envs/QuadX-GatesWind-E1-v0"


@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"rho": -1.0}, "rho must be >= 0.0, finite, got -1.0"),
        ({"barrier_range": 0.0}, "barrier_range must be > 0.0"),
        ({"tilt_limit": math.inf}, "tilt_limit must be > 0.0, finite, got inf"),
        ({"speed_limit": math.nan}, "speed_limit must be >= 0.0, got nan"),
        ({"crash_height": math.inf}, "crash_height"),
        ({"failure_penalty": True}, "failure_penalty must be a number, got True"),
        ({"lateral_weight": "1.0"}, "lateral_weight must be a number, got '1.0'"),
        ({"reach_distance": 0.0}, "reach_distance must be > 0.0"),
        ({"dt": -0.1}, "dt must be > 0.0"),
        ({"action_low": [0.0, math.nan]}, "action_low must be finite numbers"),
        ({"action_high": "up"}, "action_high must be numbers, got 'up'"),
        ({"action_low": [0, 0], "action_high": [1, 1, 1]}, "action_low has 2 entries"),
    ],
)
def test_bad_values_name_the_setting_and_what_was_given(changes, named):
    with pytest.raises(ValueError, match=named.replace("(", r"\(")):
        CostConfig(**changes)


def test_limits_that_may_be_open_accept_inf_and_lists_become_tuples():
    c = CostConfig(speed_limit=math.inf, aim_reach=math.inf, action_low=[-1, 0])
    assert c.action_low == (-1.0, 0.0) and isinstance(c.rho, float)
    assert CostConfig(rho=np.float32(2.0), crash_height=-1).rho == 2.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.rho = 3.0  # type: ignore[misc]
    hash(c)  # frozen and of tuples: usable as a key


def test_a_dict_is_converted_once_with_unknown_keys_named():
    cfg = AgentConfig(cost={"tilt_limit": 0.45, "aim_offset": 0.13})
    assert cfg.cost == CostConfig(tilt_limit=0.45, aim_offset=0.13)
    cfg.cost = {"rho": 2.0}  # a later assignment is converted too
    assert cfg.cost == CostConfig(rho=2.0)
    with pytest.raises(ValueError, match=r"unknown cost settings \['tilt_limt'\]"):
        AgentConfig(cost={"tilt_limt": 0.4})
    with pytest.raises(ValueError, match="unknown cost settings"):
        cfg.cost = {"frames": None}  # geometry comes from the task, not the settings
    with pytest.raises(ValueError, match="must be a mapping, got 3"):
        CostConfig.coerce(3)  # type: ignore[arg-type]
    assert AgentConfig().cost == CostConfig() == CostConfig.coerce(None)


def test_dict_round_trip_through_json_keeps_every_setting():
    c = CostConfig(rho=0.5, action_low=[-1.0, 0.1], action_high=[1.0, 0.3], dt=0.05)
    assert CostConfig.from_dict(json.loads(json.dumps(c.to_dict()))) == c
    assert c.changed() == {"rho": 0.5, "action_low": [-1.0, 0.1], "action_high": [1.0, 0.3],
                           "dt": 0.05}  # fmt: skip
    assert set(GOAL_SETTINGS) | set(GATES_SETTINGS) == set(c.to_dict())
    assert c.with_(rho=1.0).changed()["dt"] == 0.05


def test_task_cost_refuses_settings_its_task_does_not_read():
    ugv, quad = gym.make(UGV), gym.make(QUAD)
    try:
        _, ui = ugv.reset(seed=0)
        _, qi = quad.reset(seed=0)
        with pytest.raises(ValueError, match=r"\['lateral_weight'\] do not apply to a goal"):
            task_cost(ugv, ui, {"lateral_weight": 1.0})
        with pytest.raises(ValueError, match=r"\['rho'\] do not apply to a gates"):
            task_cost(quad, qi, CostConfig(rho=2.0))
        # overrides replace the config's; the untouched settings keep theirs
        c = task_cost(ugv, ui, CostConfig(rho=2.0, flip_angle=0.5), rho=3.0)
        assert isinstance(c, GoalCost) and (c.rho, c.flip_angle) == (3.0, 0.5)
        c = task_cost(quad, qi, CostConfig(tilt_limit=0.45, dt=0.05))
        assert isinstance(c, GatesCost) and (c.tilt_limit, c.dt) == (0.45, 0.05)
        assert c.reach_distance == quad.unwrapped.platform.task(quad.unwrapped, qi).reach_distance
    finally:
        ugv.close()
        quad.close()


def test_an_agent_saves_its_cost_and_older_files_with_the_given_keys_load(tmp_path):
    env = gym.make(UGV)
    try:
        agent = SAPETSAgent(env, AgentConfig(planner="cpu", cost={"rho": 2.0}))
        path = agent.save(tmp_path / "a.npz")
        assert SAPETSAgent.load(path, env).config.cost == CostConfig(rho=2.0)
        header, arrays = load_npz_checked(path, "sa_agents.sapets_agent", 1)
        header["config"]["cost"] = {"barrier_range": 0.5}  # the dict files held before
        save_npz_atomic(path, header, arrays)
        assert SAPETSAgent.load(path, env).config.cost == CostConfig(barrier_range=0.5)
        header["config"]["cost"] = {"rho": -2.0}
        save_npz_atomic(path, header, arrays)
        with pytest.raises(ValueError, match="rho must be >= 0.0"):
            SAPETSAgent.load(path, env)
    finally:
        env.close()
