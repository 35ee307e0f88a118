"""SA-PETS on the ground robot with the filter preset: situation vectors with the platform's
regressors, through the agent's own tracker, passive annotation and save / load."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.pets.model import ModelSpec
from sa_agents.pets.mppi import MPPIConfig
from sa_agents.situation.regressor_features import RegressorFeaturizer
from sa_agents.wrappers import identifier_defaults
from tests.pets.test_agent import _actions

UGV = "sa_envs/UGV-Terrain-D1-v0"


def test_filter_preset_agent_uses_regressor_vectors_and_round_trips(tmp_path):
    env = gym.make(UGV)
    ident = identifier_defaults(UGV, "filter").replace(warmup=40, refit_min=60)
    assert ident.inputs == "regressors"
    cfg = AgentConfig(
        model=ModelSpec.ground_sa(hidden=32, members=3, max_epochs=4, patience=2),
        planner=MPPIConfig(horizon=5, population=64, iterations=2),
        identifier=ident,
        seed=3,
    )
    agent = SAPETSAgent(env, cfg)
    assert isinstance(agent.tracker.featurizer, RegressorFeaturizer)
    assert agent.identifier.dim == 49
    agent.train(2, max_steps=40)
    agent.train_model()
    assert agent.identifier.prior is not None  # past the warm-up: the entries exist
    path = agent.save(tmp_path / "agent.npz")
    clone = SAPETSAgent.load(path, env)
    assert isinstance(clone.tracker.featurizer, RegressorFeaturizer)
    assert len(clone.identifier.library) == len(agent.identifier.library)
    np.testing.assert_array_equal(_actions(clone, env), _actions(agent, env))
    env.close()
