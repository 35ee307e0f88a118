"""The one episode loop: seeds, caps, clipping, what it records, when it asks for predictions."""

from __future__ import annotations

import numpy as np
import pytest

from sa_agents.rollout import ExplorerPolicy, run_episode, run_steps
from tests.situation.toy_env import HiddenDragEnv


class ContractDrag(HiddenDragEnv):
    """The toy env with the ``sa_envs`` info keys; a target is reached every 7 steps; it
    records the seed of every reset."""

    def __init__(self, max_steps: int = 200):
        super().__init__(max_steps)
        self.reset_seeds: list[int | None] = []

    def _info(self):
        return {**super()._info(), "targets_reached": self.t // 7, "success": self.t >= 14,
                "crashed": False}  # fmt: skip

    def reset(self, *, seed=None, options=None):
        self.reset_seeds.append(seed)
        return super().reset(seed=seed, options=options)


class Spy:
    """A policy that records every call; acts outside the box to test the clipping."""

    def __init__(self, action=(5.0, -5.0)):
        self.calls: list[str] = []
        self.action = np.array(action)
        self.observed: list[tuple] = []

    def begin_episode(self, train):
        self.calls.append(f"begin {train}")
        return {"fit": 1}

    def start_episode(self, train):
        self.calls.append("start")

    def act(self, obs, info):
        return self.action

    def observe(self, s, a, s2, info):
        self.observed.append((s.copy(), a.copy(), s2.copy()))

    def end_episode(self):
        self.calls.append("end")

    def predict_next(self, s, a):
        self.calls.append("predict")
        return s + 1.0


def test_one_episode_records_clipped_actions_chained_states_and_targets():
    env = ContractDrag(max_steps=30)
    spy = Spy()
    ep = run_episode(env, spy, train=True, seed=4, max_steps=20, dt=0.1)
    assert env.reset_seeds == [4]
    assert spy.calls == ["begin True", "start", "end"]  # no predictions while training
    assert ep.steps == 20 and ep.states.shape == (21, 12) and ep.actions.shape == (20, 2)
    np.testing.assert_array_equal(ep.actions, np.tile([1.0, -1.5], (20, 1)))  # the box
    np.testing.assert_array_equal(np.array([o[1] for o in spy.observed]), ep.actions)
    np.testing.assert_array_equal(np.array([o[0] for o in spy.observed]), ep.states[:-1])
    np.testing.assert_array_equal(np.array([o[2] for o in spy.observed]), ep.states[1:])
    assert ep.waypoint_times == pytest.approx([0.7, 1.4])  # targets at steps 7 and 14
    assert ep.success and ep.sim_time == pytest.approx(2.0) and ep.fit == {"fit": 1}
    assert ep.predicted is None and ep.latents.shape == (20,)


def test_test_episodes_record_predictions_and_end_with_the_env():
    env = ContractDrag(max_steps=12)
    spy = Spy(action=(0.5, 0.0))
    ep = run_episode(env, spy, train=False, seed=0, dt=0.1)  # no cap: the env truncates
    assert ep.steps == 12 and spy.calls.count("predict") == 12
    np.testing.assert_array_equal(ep.predicted, ep.states[:-1] + 1.0)
    ep = run_episode(env, spy, train=False, seed=0, max_steps=3, dt=0.1, predict=False)
    assert ep.predicted is None and spy.calls.count("predict") == 12


def test_run_steps_spends_the_budget_episode_by_episode():
    env = ContractDrag(max_steps=25)
    spy = Spy(action=(0.5, 0.0))
    eps = run_steps(env, spy, steps=70, seed=100, episode_cap=20, dt=0.1)
    assert [e.steps for e in eps] == [20, 20, 20, 10]
    assert env.reset_seeds == [100, 101, 102, 103]
    assert spy.calls.count("start") == 4 and spy.calls.count("end") == 4
    eps = run_steps(env, spy, steps=60, seed=0, dt=0.1)  # episodes end by truncation
    assert [e.steps for e in eps] == [25, 25, 10]
    with pytest.raises(ValueError, match="episode_cap"):
        run_steps(env, spy, steps=5, seed=0, episode_cap=0, dt=0.1)


def test_explorer_policy_resets_the_explorer_and_shares_its_rng():
    class Explorer:
        resets = 0

        def reset(self):
            self.resets += 1

        def __call__(self, obs, info, rng):
            return rng.uniform([-1, -1], [1, 1])

    explorer = Explorer()
    policy = ExplorerPolicy(explorer, np.random.default_rng(3))
    eps = run_steps(ContractDrag(max_steps=10), policy, steps=15, seed=0, dt=0.1)
    assert explorer.resets == 2
    expected = np.random.default_rng(3).uniform([-1, -1], [1, 1], size=(15, 2))
    np.testing.assert_array_equal(np.concatenate([e.actions for e in eps]), expected)
    with pytest.raises(TypeError, match="callable"):
        ExplorerPolicy(object(), np.random.default_rng(0))
