"""The privileged references: Sim-MPC (plans on the env's own physics), Sim-MPC-blind and
SA-PETS-true (the true condition as the symbol)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import sa_envs  # noqa: F401
from baselines.compare.cli import main
from baselines.compare.presets import PRESETS
from baselines.methods import METHODS, build_method
from baselines.sim_mpc import SIM_MPC_SETTINGS, SimMPCAgent, SimMPCSettings, settings_for
from baselines.true_condition import TrueConditionAgent, one_hot
from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.rollout import run_episode
from sa_agents.wrappers import identifier_defaults

D3 = "sa_envs/UGV-Terrain-D3-v0"
SMALL = SimMPCSettings(population=4, horizon=4, replan_every=2)


@pytest.mark.parametrize("env_id", [D3, "sa_envs/QuadX-GatesWind-E1-v0",
                                    "sa_envs/ASV-LakeWaves-v0"])  # fmt: skip
def test_sim_mpc_leaves_the_env_as_a_replay_of_its_actions(env_id):
    """Closed loop: the states Sim-MPC saw are the states a fresh env reaches by replaying
    its actions without any planning (the quadrotor: within pybullet's restore effect)."""
    env = gym.make(env_id)
    agent = SimMPCAgent(env, SMALL, seed=1)
    ep = run_episode(env, agent_policy(agent), False, seed=21, max_steps=12)
    replay = gym.make(env_id)
    replay.reset(seed=21)
    states = [replay.step(a.astype(np.float32))[4]["state"] for a in ep.actions]
    if env_id.startswith("sa_envs/QuadX"):
        np.testing.assert_allclose(states, ep.states[1:], atol=5e-3)
    else:
        np.testing.assert_array_equal(states, ep.states[1:])


def agent_policy(agent):
    from sa_agents.pets.agent import AgentPolicy

    return AgentPolicy(agent)


def test_replanning_interval_and_the_planners_settings():
    env = gym.make(D3)
    agent = SimMPCAgent(env, SimMPCSettings(population=3, horizon=2, replan_every=3), seed=0)
    assert (agent.planner.config.population, agent.planner.config.horizon) == (3, 2)
    calls = []
    orig = agent.planner.plan
    agent.planner.plan = lambda *a, **k: calls.append(1) or orig(*a, **k)
    run_episode(env, agent_policy(agent), False, seed=0, max_steps=7)
    assert len(calls) == 3  # steps 0, 3 and 6
    assert len(agent.buffer) == 0 and not agent.model.fitted  # nothing learned


def test_settings_are_checked():
    assert set(SIM_MPC_SETTINGS) == {"ugv", "quadx", "asv"}
    assert settings_for("ugv", {"population": 7}).population == 7
    with pytest.raises(ValueError, match="unknown Sim-MPC"):
        settings_for("ugv", {"populaton": 7})
    with pytest.raises(ValueError, match="no Sim-MPC settings"):
        settings_for("mars-rover")
    with pytest.raises(ValueError, match="integer >= 1"):
        SimMPCSettings(population=0, horizon=3)
    with pytest.raises(ValueError, match="> 0"):
        SimMPCSettings(population=2, horizon=3, gamma=float("nan"))
    cfg = SimMPCSettings(population=5, horizon=6, iterations=2, gamma=7.0).planner(_base())
    assert (cfg.population, cfg.horizon, cfg.iterations, cfg.gamma) == (5, 6, 2, 7.0)
    assert cfg.sigma == _base().sigma


def _base():
    from sa_agents.pets.mppi import MPPIConfig

    return MPPIConfig()


def test_one_hot():
    np.testing.assert_array_equal(one_hot(2, 4), [0.0, 0.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="outside"):
        one_hot(4, 4)


class _ScrambledLatent(gym.Wrapper):
    """Replaces info["latent"] by noise: what must not change a non-privileged agent."""

    def __init__(self, env, seed):
        super().__init__(env)
        self.rng = np.random.default_rng(seed)

    def _scramble(self, info):
        info = dict(info)
        info["latent"] = int(self.rng.integers(len(self.env.unwrapped.conditions)))
        return info

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        return obs, self._scramble(info)

    def step(self, a):
        obs, r, te, tr, info = self.env.step(a)
        return obs, r, te, tr, self._scramble(info)


def _symbols(agent_cls, env, cfg, steps=40):
    agent = agent_cls(env, cfg)
    agent.start_episode(True)
    obs, info = env.reset(seed=4)
    out, rng = [], np.random.default_rng(0)
    for _ in range(steps):
        s = info["state"]
        a = rng.uniform(env.action_space.low, env.action_space.high)
        if isinstance(agent, TrueConditionAgent):
            agent._latent = int(info["latent"])
        obs, _, te, tr, info = env.step(a.astype(np.float32))
        agent.observe(s, a, info["state"], info)
        out.append(agent.symbol.copy())
    return np.array(out), agent


def test_only_the_privileged_agent_reads_the_latent():
    """SA-PETS's symbols do not move when info["latent"] is scrambled; SA-PETS-true's are
    the one-hot of whatever info["latent"] says, and its buffer records them."""
    env_id = "sa_envs/QuadX-GatesWind-E3-v0"
    cfg = AgentConfig(identifier=identifier_defaults(gym.make(env_id), "filter"))
    plain, _ = _symbols(SAPETSAgent, gym.make(env_id), cfg)
    scrambled, _ = _symbols(SAPETSAgent, _ScrambledLatent(gym.make(env_id), 9), cfg)
    np.testing.assert_array_equal(plain, scrambled)
    env = _ScrambledLatent(gym.make(env_id), 9)
    true_sym, agent = _symbols(TrueConditionAgent, env, AgentConfig())
    expect = np.random.default_rng(9).integers(4, size=41)[1:]  # reset draws the first
    np.testing.assert_array_equal(true_sym, np.eye(4)[expect])
    np.testing.assert_array_equal(agent.buffer.symbols, np.eye(4)[expect])
    np.testing.assert_array_equal(agent.buffer.situation_ids, expect)
    assert agent.model.symbol_dim == 4


def test_true_condition_passive_labels_come_from_the_dataset():
    from sa_agents.pets.buffer import TransitionDataset

    env = gym.make("sa_envs/QuadX-GatesWind-E1-v0")
    agent = TrueConditionAgent(env, AgentConfig(model=None))
    n = 30
    rng = np.random.default_rng(0)
    lat = rng.integers(2, size=n)
    ds = TransitionDataset.from_arrays({
        "states": rng.normal(size=(n, 12)), "actions": rng.normal(size=(n, 4)),
        "next_states": rng.normal(size=(n, 12)), "latents": lat,
        "episodes": np.zeros(n, dtype=np.int64)})  # fmt: skip
    out = agent.train_passive(ds, fit=False)
    np.testing.assert_array_equal(out.symbols, np.eye(2)[lat])
    np.testing.assert_array_equal(agent.buffer.situation_ids, lat)
    bad = TransitionDataset.from_arrays({**ds.arrays(), "latents": np.full(n, -1)})
    with pytest.raises(ValueError, match="latent"):
        agent.train_passive(bad, fit=False)


def test_privileged_methods_in_sa_compare(tmp_path):
    for name in ("Sim-MPC", "Sim-MPC-blind", "SA-PETS-true"):
        assert METHODS[name].family == "privileged"
    out = tmp_path / "nav"
    code = main(["navigate", "--env", "sa_envs/UGV-Terrain-D1-v0", "--methods",
                 "Sim-MPC,Sim-MPC-blind,SA-PETS-true", "--preset", "smoke", "--out", str(out),
                 "--no-progress"])  # fmt: skip
    assert code == 0
    rows = json.loads((out / "results.json").read_text())["rows"]
    pairs = {(r["method"], r["pair"]) for r in rows if r["metric"] == "pair_success"}
    assert len(pairs) == 3 * PRESETS["smoke"].pairs
    train = [r for r in rows if r["metric"] == "train_return"]
    assert {r["method"] for r in train} == {"SA-PETS-true"}  # Sim-MPC trains on nothing
    with pytest.raises(ValueError, match="privileged"):
        from baselines.compare.validation import check_methods

        check_methods("predict", ["Sim-MPC"])


def test_blind_method_plans_in_the_nominal_world():
    env = gym.make(D3)
    m = build_method("Sim-MPC-blind", env, D3, 0, PRESETS["smoke"])
    assert m.agent.blind and m.agent.dynamics().blind
    assert not build_method("Sim-MPC", gym.make(D3), D3, 0, PRESETS["smoke"]).agent.blind


def test_mppi_advance_follows_the_plan_without_replanning():
    import torch

    from sa_agents.pets.mppi import MPPI, MPPIConfig

    mppi = MPPI(np.array([-1.0, -2.0]), np.array([1.0, 2.0]), MPPIConfig(horizon=3, population=4))
    mppi.mean = torch.tensor([[0.5, -0.5], [0.25, 1.0], [-1.0, 0.0]])
    np.testing.assert_array_equal(mppi.advance(), [0.5, -1.0])  # env units
    np.testing.assert_array_equal(mppi.past_action.numpy(), [0.5, -0.5])
    np.testing.assert_array_equal(mppi.mean.numpy(), [[0.25, 1.0], [-1.0, 0.0], [-1.0, 0.0]])
    np.testing.assert_array_equal(mppi.advance(), [0.25, 2.0])
