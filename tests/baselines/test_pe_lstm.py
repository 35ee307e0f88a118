"""PE+LSTM baseline: windows, shapes, learning, the context carrying the hidden gain, agent."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch

import sa_envs  # noqa: F401  (registers the IDs)
from baselines.context_agent import ContextAgent, window_index
from baselines.pe_lstm import PELSTMModel, make_pe_lstm_agent
from sa_agents.pets.buffer import TransitionDataset
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.mppi import preset
from sa_agents.pets.spec import ModelSpec
from sa_envs.core.state import GROUND_STATE_LAYOUT as LAYOUT
from sa_envs.ugv.platform import UGV as UGV_PLATFORM

UGV = "sa_envs/UGV-Terrain-D1-v0"
TOY_SPEC = ModelSpec(("yaw", "action"), ("x", "y"), hidden=32, members=2, max_epochs=60,
                     patience=10)  # fmt: skip
LSTM_KW = {"window": 10, "lstm_hidden": 16}


def toy_dataset(episodes: int, steps: int, seed: int) -> TransitionDataset:
    """``(x, y)' = (x, y) + g a``, the gain ``g`` hidden and fixed per episode: only the
    history can tell the model which ``g`` this episode has."""
    rng = np.random.default_rng(seed)
    ds = TransitionDataset(LAYOUT.size, 2, 0)
    for e in range(episodes):
        g = rng.choice([0.3, 1.0, 1.7])
        s = np.zeros(LAYOUT.size)
        s[5] = rng.uniform(-np.pi, np.pi)
        for _ in range(steps):
            a = rng.uniform(-1, 1, 2)
            s2 = s.copy()
            s2[:2] += g * a + 0.01 * rng.normal(size=2)
            ds.add(s, a, s2, episode=e, latent=int(10 * g))
            s = s2
    return ds


def no_context_mse(train: TransitionDataset, test: TransitionDataset) -> float:
    """The same ensemble without context (plain PETS) on the same data."""
    m = DynamicsModel(TOY_SPEC, LAYOUT, 2, seed=0)
    m.fit(train.states, train.actions, train.next_states)
    return m.evaluate(test.states, test.actions, test.next_states)["mse"]


@pytest.fixture(scope="module")
def toy():
    return toy_dataset(60, 25, 0), toy_dataset(20, 25, 1)


@pytest.fixture(scope="module")
def fitted(toy):
    m = PELSTMModel(TOY_SPEC, LAYOUT, 2, seed=0, **LSTM_KW)
    hist = m.fit(toy[0])
    return m, hist


def test_window_index_stays_in_its_episode():
    ep = np.array([0, 0, 0, 0, 1, 1, 2])
    idx, n = window_index(ep, 2, "right")
    assert n.tolist() == [0, 1, 2, 2, 0, 1, 0]
    assert idx.tolist() == [[-1, -1], [-1, 0], [0, 1], [1, 2], [-1, -1], [-1, 4], [-1, -1]]
    idx, _ = window_index(ep, 2, "left")
    assert idx.tolist() == [[-1, -1], [0, -1], [0, 1], [1, 2], [-1, -1], [4, -1], [-1, -1]]


def test_shapes_and_empty_history(fitted, toy):
    m, _ = fitted
    ds = toy[1]
    for k in (0, 3, 40):
        c = m.context(ds.states[:k], ds.actions[:k], ds.next_states[:k])
        assert c.shape == (16,) and np.all(np.isfinite(c))
    assert np.all(m.context(np.zeros((0, 12)), np.zeros((0, 2)), np.zeros((0, 12))) == 0)
    B = 7
    s = torch.as_tensor(ds.states[:B], dtype=torch.float32)
    a = torch.as_tensor(ds.actions[:B], dtype=torch.float32)
    ctx = torch.zeros(B, 16)
    out = m.step(s, a, ctx, torch.arange(B) % m.members, sample=True)
    assert out.shape == (B, 12) and torch.isfinite(out).all()
    assert torch.equal(out[:, 2:5], s[:, 2:5])  # non-targets held
    assert m.contexts(ds).shape == (len(ds), 16)
    r = m.evaluate(ds)
    assert set(r) >= {"nll", "mse"} and np.isfinite(r["nll"])


def test_nll_goes_down(fitted):
    _, hist = fitted
    assert hist["train_loss"][-1] < hist["train_loss"][0] - 1.0
    assert np.isfinite(hist["best_val_loss"]) and hist["epochs"] >= 1


def test_context_carries_the_hidden_gain(fitted, toy):
    m, _ = fitted
    with_ctx = m.evaluate(toy[1])["mse"]
    assert with_ctx < 0.5 * no_context_mse(*toy)


def test_context_is_causal_and_never_crosses_episodes(fitted, toy):
    m, _ = fitted
    ds = toy[1]
    ctx = m.contexts(ds)
    # the agent's incremental context equals the batched one of training/evaluation
    rows = np.flatnonzero(ds.episodes == 3)
    for j in (0, 1, 5, 24):
        i, first = rows[j], rows[0]
        c = m.context(ds.states[first:i], ds.actions[first:i], ds.next_states[first:i])
        np.testing.assert_allclose(c, ctx[i], atol=1e-5)
    # changing earlier episodes changes nothing in later ones
    arrays = dict(ds.arrays())
    arrays["next_states"] = arrays["next_states"].copy()
    arrays["next_states"][ds.episodes < 3, :2] += 5.0
    ctx2 = m.contexts(TransitionDataset.from_arrays(arrays))
    np.testing.assert_array_equal(ctx2[ds.episodes >= 3], ctx[ds.episodes >= 3])
    assert not np.allclose(ctx2[ds.episodes < 3], ctx[ds.episodes < 3])


def test_seeded_determinism_and_state_dict(toy):
    small = toy_dataset(8, 12, 3)
    spec = replace(TOY_SPEC, max_epochs=3)
    a, b, c = (PELSTMModel(spec, LAYOUT, 2, seed=s, **LSTM_KW) for s in (0, 0, 1))
    ha, hb, hc = a.fit(small), b.fit(small), c.fit(small)
    assert ha["train_loss"] == hb["train_loss"] and ha["train_loss"] != hc["train_loss"]
    np.testing.assert_array_equal(a.contexts(small), b.contexts(small))
    r = PELSTMModel.from_state_dict(a.state_dict(), LAYOUT)
    np.testing.assert_array_equal(r.contexts(small), a.contexts(small))
    assert r.evaluate(small)["mse"] == a.evaluate(small)["mse"] and r.fitted


def test_fit_reproduces_the_numbers_of_the_old_fit_loop():
    """Pinned from ``ContextModel.fit``'s own loop before the shared trainer (issue 10)."""
    small = toy_dataset(8, 12, 3)
    m = PELSTMModel(replace(TOY_SPEC, max_epochs=3), LAYOUT, 2, seed=0, **LSTM_KW)
    h = m.fit(small)
    assert h["train_loss"] == pytest.approx([1.1645006, 1.155357, 1.1464988], abs=1e-6)
    assert h["val_loss"] == pytest.approx([0.4876403, 0.4853238, 0.4830497], abs=1e-6)
    assert m.contexts(small)[5, 0] == pytest.approx(0.0510956, abs=1e-6)


def test_agent_trains_and_acts_in_the_action_space():
    env = gym.make(UGV)
    try:
        planner = preset("cpu", UGV_PLATFORM).with_(population=64, horizon=5)
        agent = make_pe_lstm_agent(env, seed=0, planner=planner, hidden=32, members=2,
                                   max_epochs=3, patience=2, window=10, lstm_hidden=8)  # fmt: skip
        assert isinstance(agent, ContextAgent) and not agent.model.fitted
        rows = agent.train(2, seed=0, max_steps=30)
        assert [r["steps"] for r in rows] == [30, 30] and rows[1]["fit_epochs"] > 0
        assert agent.model.fitted and len(agent.buffer) == 60
        assert agent.current_context.shape == (8,) and np.any(agent.current_context != 0)
        obs, info = env.reset(seed=5)
        agent.start_episode(train=False)
        s = np.asarray(info["state"])
        a = agent.act(s, info)
        assert env.action_space.contains(a.astype(np.float32))
        nxt = agent.predict_next(s, a)
        assert nxt.shape == s.shape and np.all(np.isfinite(nxt))
        rows = agent.evaluate(1, max_steps=5)
        assert rows[0]["steps"] == 5 and len(agent.buffer) == 60
    finally:
        env.close()


def test_factories_split_spec_and_model_arguments():
    from baselines.cadm import CaDMModel, make_cadm_agent

    env = gym.make(UGV)
    try:
        a = make_pe_lstm_agent(env, seed=1, hidden=8, members=1, window=5)
        b = make_cadm_agent(env, seed=1, hidden=8, members=1)
        assert isinstance(a.model, PELSTMModel) and a.model.window == 5
        assert isinstance(b.model, CaDMModel) and b.model.spec.hidden == 8
        assert a.config.model.inputs == ("roll", "pitch", "yaw", "action")
    finally:
        env.close()
