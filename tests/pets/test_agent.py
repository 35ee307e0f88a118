"""SAPETSAgent: active loop on the UGV, passive annotation, test phase, save / load."""

from __future__ import annotations

import csv

import gymnasium as gym
import numpy as np
import pytest

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents import SituationObservationWrapper
from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.pets.buffer import TransitionDataset
from sa_agents.pets.model import ModelSpec
from sa_agents.pets.mppi import MPPIConfig
from sa_agents.wrappers import identifier_defaults
from sa_envs.core.state import GROUND_STATE_LAYOUT, UGV_STATE_LAYOUT

UGV = "sa_envs/UGV-Terrain-D1-v0"


def tiny_config(**kw) -> AgentConfig:
    spec = ModelSpec.ground_sa(hidden=32, members=3, max_epochs=4, patience=2)
    planner = MPPIConfig(horizon=5, population=64, iterations=2)
    kw.setdefault("identifier", identifier_defaults(UGV, "paper"))  # the paper's, pinned
    return AgentConfig(model=spec, planner=planner, **kw)


@pytest.fixture
def env():
    """Per test: the agents step it, so a shared one would carry one test's episode (and
    its RNG state) into the next."""
    e = gym.make(UGV)
    yield e
    e.close()


def test_active_loop_two_short_episodes(env, tmp_path):
    csv_path = tmp_path / "metrics.csv"
    agent = SAPETSAgent(env, tiny_config(), metrics_csv=csv_path)
    rows = agent.train(2, seed=0, max_steps=30)
    # episode 0 explores (empty buffer), episode 1 retrains first and plans
    assert rows[0]["fit_epochs"] == 0 and np.isnan(rows[0]["train_loss"])
    assert rows[1]["fit_epochs"] > 0 and np.isfinite(rows[1]["train_loss"])
    assert agent.model.fitted
    assert len(agent.buffer) == 60
    np.testing.assert_array_equal(agent.buffer.episodes, np.repeat([0, 1], 30))
    # recorded transitions chain: s' of step t is s of step t+1 within an episode
    b = agent.buffer
    np.testing.assert_allclose(b.next_states[:29], b.states[1:30])
    assert np.all(np.abs(b.actions) <= env.action_space.high + 1e-6)
    with csv_path.open() as f:
        logged = list(csv.DictReader(f))
    assert [r["episode"] for r in logged] == ["0", "1"]
    assert {"return", "success", "steps", "situations", "train_loss", "wall_s"} <= set(logged[0])


def _switching_dataset(n_per: int = 150, segments: int = 4, seed: int = 0) -> TransitionDataset:
    """Random commands; the hidden traction switches between 1.0 and 0.3 every ``n_per``
    steps (speed and yaw rate scaled, a side slip appears). Heading held near 0 so that the
    only change the detector sees is the traction; the UGV's motor readings (entries 12-15)
    are noise."""
    rng = np.random.default_rng(seed)
    ds = TransitionDataset(UGV_STATE_LAYOUT.size, 2, 0)
    s = np.zeros(UGV_STATE_LAYOUT.size)
    for k in range(segments):
        grip = 1.0 if k % 2 == 0 else 0.3
        for _ in range(n_per):
            a = rng.uniform([-1.0, -1.5], [1.0, 1.5])
            s2 = s.copy()
            v = grip * a[0]
            s2[0] += v * 0.1
            s2[2:6] = rng.normal(0, 0.02, 4)
            s2[6], s2[7], s2[11] = v, (1 - grip) * 0.5, grip * a[1]
            s2[6:12] += rng.normal(0, 0.02, 6)
            s2[12:] = rng.normal(0, 0.02, 4)
            ds.add(s, a, s2, latent=int(grip < 1), episode=0)
            s = s2
    return ds


def test_passive_mode_annotates_and_trains(env, tmp_path):
    ds = _switching_dataset()
    path = ds.save(tmp_path / "data.npz")
    cfg = tiny_config(identifier={"tau": 8.0, "min_support": 40})
    agent = SAPETSAgent(env, cfg)
    annotated = agent.train_passive(path)
    assert len(agent.buffer) == len(ds) and agent.model.fitted
    assert len(agent.identifier.library) >= 2  # both tractions found
    ids = annotated.situation_ids
    assert ids[0] == -1 and (ids[-100:] >= 0).all()
    # each labelled transition carries the symbol of its situation
    labelled = ids >= 0
    for i in np.unique(ids[labelled]):
        np.testing.assert_allclose(
            annotated.symbols[ids == i],
            agent.identifier.symbol_of(int(i))[None].repeat((ids == i).sum(), 0),
        )
    # the paper's identifier does not identify the traction here: its second grip segment
    # takes the first slip segment's id (measured); passive identification is measured with
    # the filter identifier in test_passive_identification.py
    # hybrid: the first active episode already plans (model fitted), and retrains first
    row = agent.run_episode(train=True, seed=1, max_steps=5)
    assert row["fit_epochs"] > 0 and len(agent.buffer) == len(ds) + 5


def test_test_phase_freezes_and_records_nothing(env):
    # tiny tau: every closed run of >= 20 vectors is novel and becomes a situation
    agent = SAPETSAgent(env, tiny_config(identifier={"min_support": 20, "tau": 1e-9}))
    agent.train(2, max_steps=70)
    n, lib = len(agent.buffer), len(agent.identifier.library)
    rows = agent.evaluate(2, max_steps=30)
    assert rows[0]["phase"] == "test" and rows[0]["fit_epochs"] == 0
    assert len(agent.buffer) == n
    # the last training run was closed (as training) when the test episode reset; the test
    # episodes' own runs were not added
    assert len(agent.identifier.library) == lib + 1
    assert agent.identifier.training  # restored after the test phase


def _actions(agent, env, steps=4):
    _, info = env.reset(seed=5)
    out = []
    for _ in range(steps):
        a = agent.act(info["state"], info)
        out.append(a)
        _, _, _, _, info = env.step(a.astype(np.float32))
    return np.array(out)


@pytest.mark.parametrize("steps", [20, 70])  # before / after the identifier's warm-up
def test_save_load_round_trip_gives_identical_actions(env, tmp_path, steps):
    agent = SAPETSAgent(env, tiny_config(seed=3))
    agent.train(2, max_steps=steps // 2)
    agent.train_model()
    path = agent.save(tmp_path / "agent.npz")
    clone = SAPETSAgent.load(path, env)
    assert len(clone.buffer) == len(agent.buffer)
    assert len(clone.identifier.library) == len(agent.identifier.library)
    assert (clone.identifier.prior is None) == (steps < 52)
    np.testing.assert_array_equal(_actions(clone, env), _actions(agent, env))


def test_corrupt_or_foreign_file_is_a_clear_error(env, tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an agent")
    with pytest.raises(ValueError, match="corrupt or wrong type"):
        SAPETSAgent.load(bad, env)
    foreign = TransitionDataset(12, 2, 0).save(tmp_path / "data.npz")
    with pytest.raises(ValueError, match="expected 'sa_agents.sapets_agent'"):
        SAPETSAgent.load(foreign, env)
    agent = SAPETSAgent(env, tiny_config())
    good = agent.save(tmp_path / "agent.npz")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(ValueError):
        SAPETSAgent.load(truncated, env)


def test_uses_the_wrappers_identifier(tmp_path):
    wrapped = SituationObservationWrapper(gym.make(UGV), preset="paper")
    agent = SAPETSAgent(wrapped, tiny_config())
    assert agent.identifier is wrapped.identifier
    agent.train(1, max_steps=60)  # past the warm-up: the wrapper's detector exists
    assert wrapped.identifier.detector is not None
    assert agent.buffer.symbol_dim == wrapped.identifier.symbol_dim
    path = agent.save(tmp_path / "agent.npz")
    other = SituationObservationWrapper(gym.make(UGV), preset="paper")
    clone = SAPETSAgent.load(path, other)
    assert other.identifier is clone.identifier  # the saved library replaced the wrapper's
    np.testing.assert_array_equal(clone.identifier.prior.mu, agent.identifier.prior.mu)
    wrapped.close()
    other.close()


def test_own_tracker_sees_each_reset_state_and_the_executed_action(env):
    agent = SAPETSAgent(env, tiny_config())
    inner, calls = agent.tracker.featurizer, []

    def recording(s_prev, a, s):
        calls.append((np.array(s_prev), np.array(a)))
        return inner(s_prev, a, s)

    agent.tracker.featurizer = recording
    agent.run_episode(train=True, seed=7, max_steps=3)
    agent.run_episode(train=True, seed=8, max_steps=3)
    b = agent.buffer
    np.testing.assert_array_equal(np.array([c[0] for c in calls]), b.states)
    np.testing.assert_array_equal(np.array([c[1] for c in calls]), b.actions)
    _, info = env.reset(seed=8)
    np.testing.assert_array_equal(calls[3][0], info["state"])  # not episode 7's last state


def test_rejects_envs_without_state_layout():
    with pytest.raises(ValueError, match="state_layout"):
        SAPETSAgent(gym.make("Pendulum-v1"), tiny_config())
    assert GROUND_STATE_LAYOUT.size == 12
