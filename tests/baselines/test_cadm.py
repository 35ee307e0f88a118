"""CaDM baseline: shapes, learning, the context carrying the hidden gain, windows, agent."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch

import sa_envs  # noqa: F401  (registers the IDs)
from baselines.cadm import CaDMModel, make_cadm_agent
from baselines.context_agent import ContextAgent
from sa_agents.pets.buffer import TransitionDataset
from sa_agents.pets.mppi import preset
from sa_envs.core.state import GROUND_STATE_LAYOUT as LAYOUT
from sa_envs.ugv.platform import UGV as UGV_PLATFORM
from tests.baselines.test_pe_lstm import TOY_SPEC, UGV, no_context_mse, toy_dataset

CADM_KW = {"encoder_hidden": (64, 64), "backward_hidden": (64,)}


@pytest.fixture(scope="module")
def toy():
    return toy_dataset(60, 25, 0), toy_dataset(20, 25, 1)


@pytest.fixture(scope="module")
def fitted(toy):
    m = CaDMModel(TOY_SPEC, LAYOUT, 2, seed=0, **CADM_KW)
    return m, m.fit(toy[0])


def test_shapes(fitted, toy):
    m, _ = fitted
    ds = toy[1]
    assert m.window == 10 and m.context_dim == 10
    for k in (0, 4, 30):
        c = m.context(ds.states[:k], ds.actions[:k], ds.next_states[:k])
        assert c.shape == (10,) and np.all(np.isfinite(c))
    B = 9
    s = torch.as_tensor(ds.states[:B], dtype=torch.float32)
    a = torch.as_tensor(ds.actions[:B], dtype=torch.float32)
    ctx = torch.as_tensor(m.contexts(ds)[:B], dtype=torch.float32)
    out = m.step(s, a, ctx, torch.arange(B) % m.members, sample=False)
    assert out.shape == (B, 12) and torch.isfinite(out).all()
    r = m.evaluate(ds)
    assert np.isfinite(r["nll"]) and np.isfinite(r["mse"])


def test_joint_loss_goes_down_and_backward_model_learns(fitted, toy):
    m, hist = fitted
    assert hist["train_loss"][-1] < hist["train_loss"][0] - 1.0
    ds = toy[1]
    # backward model: predicts s - s' from (s', a, c), better than predicting zero change
    b = m.base
    s, a, s2 = m._tensors(ds)
    ctx = torch.as_tensor(m.contexts(ds), dtype=torch.float32)
    with torch.no_grad():
        x2n = (b.features(s2, a, ctx) - b.in_mean) / b.in_std
        pred = m.nets["backward"](x2n) * b.out_std - b.out_mean
    target = -b.target_deltas(s, s2)
    assert float(((pred - target) ** 2).mean()) < 0.5 * float((target**2).mean())


def test_context_carries_the_hidden_gain(fitted, toy):
    m, _ = fitted
    assert m.evaluate(toy[1])["mse"] < 0.5 * no_context_mse(*toy)


def test_windows_do_not_cross_episodes(fitted, toy):
    m, _ = fitted
    ds = toy[1]
    ctx = m.contexts(ds)
    first = np.flatnonzero(ds.episodes == 2)[0]
    assert np.allclose(ctx[first], ctx[0])  # every episode starts from the empty window
    for i in (first + 1, first + 7, first + 20):
        c = m.context(ds.states[first:i], ds.actions[first:i], ds.next_states[first:i])
        np.testing.assert_allclose(c, ctx[i], atol=1e-5)
    arrays = dict(ds.arrays())
    arrays["actions"] = -arrays["actions"]
    arrays["actions"][ds.episodes >= 2] *= -1
    ctx2 = m.contexts(TransitionDataset.from_arrays(arrays))
    np.testing.assert_array_equal(ctx2[ds.episodes >= 2], ctx[ds.episodes >= 2])


def test_seeded_determinism_and_state_dict():
    small = toy_dataset(8, 12, 3)
    spec = replace(TOY_SPEC, max_epochs=3)
    a, b, c = (CaDMModel(spec, LAYOUT, 2, seed=s, **CADM_KW) for s in (0, 0, 1))
    ha, hb, hc = a.fit(small), b.fit(small), c.fit(small)
    assert ha["train_loss"] == hb["train_loss"] and ha["train_loss"] != hc["train_loss"]
    # refitting starts from fresh (differently seeded) weights and stays reproducible
    assert a.fit(small)["train_loss"] == b.fit(small)["train_loss"]
    r = CaDMModel.from_state_dict(a.state_dict(), LAYOUT)
    np.testing.assert_array_equal(r.contexts(small), a.contexts(small))
    with pytest.raises(ValueError):
        CaDMModel.from_state_dict({"format": "nope"}, LAYOUT)


def test_fit_reproduces_the_numbers_of_the_old_fit_loop():
    """Pinned from ``ContextModel.fit``'s own loop before the shared trainer (issue 10), the
    backward MSE then added inside it; now an auxiliary loss through the trainer's hook."""
    small = toy_dataset(8, 12, 3)
    m = CaDMModel(replace(TOY_SPEC, max_epochs=3), LAYOUT, 2, seed=0, **CADM_KW)
    h = m.fit(small)
    assert h["train_loss"] == pytest.approx([1.1422232, 1.1302457, 1.1189874], abs=1e-6)
    assert h["val_loss"] == pytest.approx([0.5040382, 0.5003978, 0.49669], abs=1e-6)
    assert len(h["backward_loss"]) == 3 and h["backward_loss"][-1] < h["backward_loss"][0]
    assert m.contexts(small)[5, 0] == pytest.approx(-0.0584008, abs=1e-6)


def test_agent_trains_and_acts_in_the_action_space():
    env = gym.make(UGV)
    try:
        planner = preset("cpu", UGV_PLATFORM).with_(population=64, horizon=5)
        agent = make_cadm_agent(env, seed=0, planner=planner, hidden=32, members=2,
                                max_epochs=3, patience=2, encoder_hidden=(32,),
                                backward_hidden=(32,))  # fmt: skip
        assert isinstance(agent, ContextAgent)
        rows = agent.train(2, seed=0, max_steps=30)
        assert [r["steps"] for r in rows] == [30, 30] and rows[1]["fit_epochs"] > 0
        obs, info = env.reset(seed=7)
        agent.start_episode(train=False)
        for _ in range(3):
            s = np.asarray(info["state"])
            a = agent.act(s, info)
            assert env.action_space.contains(a.astype(np.float32))
            obs, r, term, trunc, info = env.step(a.astype(np.float32))
            agent.observe(s, a, np.asarray(info["state"]), info)
        assert len(agent._recent) == 3 and agent.current_context.shape == (10,)
        with pytest.raises(NotImplementedError):
            agent.save("unused.npz")
    finally:
        env.close()


def test_same_seed_same_episodes():
    def run() -> np.ndarray:
        env = gym.make(UGV)
        try:
            planner = preset("cpu", UGV_PLATFORM).with_(population=32, horizon=4)
            tiny = {"hidden": 16, "members": 2, "max_epochs": 2, "encoder_hidden": (16,),
                    "backward_hidden": (16,)}  # fmt: skip
            agent = make_cadm_agent(env, seed=3, planner=planner, **tiny)
            agent.train(2, seed=0, max_steps=12)
            return agent.buffer.actions.copy()
        finally:
            env.close()

    np.testing.assert_array_equal(run(), run())
