"""SituationTracker: what the featurizer sees, plain featurizers, the "no situation" result,
and the exact agreement of every consumer (wrapper, SA-PETS, dataset annotator)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from sa_agents import SituationObservationWrapper
from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.pets.buffer import TransitionDataset, annotate_situations
from sa_agents.situation import SituationIdentifier, TransitionFeaturizer
from sa_agents.situation.config import PaperConfig
from sa_agents.situation.tracker import SituationTracker
from sa_agents.wrappers import identifier_defaults
from sa_envs.core import GROUND_STATE_LAYOUT
from tests.situation.toy_env import HiddenDragEnv

TOY = {"tau": 5.0, "min_support": 25}


class Recording:
    """The ground-robot featurizer, recording every call."""

    def __init__(self):
        self.inner = TransitionFeaturizer(GROUND_STATE_LAYOUT, 2)
        self.dim = self.inner.dim
        self.calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, s_prev, a, s):
        self.calls.append((np.array(s_prev), np.array(a), np.array(s)))
        return self.inner(s_prev, a, s)


def test_featurizer_sees_the_reset_state_and_the_clipped_action():
    rec = Recording()
    env = SituationObservationWrapper(HiddenDragEnv(), featurizer=rec, **TOY)
    _, info = env.reset(seed=0)
    first = info["state"]
    env.step(np.array([3.0, -4.0]))  # outside the box [-1, 1] x [-1.5, 1.5]
    np.testing.assert_array_equal(rec.calls[0][0], first)
    np.testing.assert_array_equal(rec.calls[0][1], [1.0, -1.5])  # as the env applied it
    for _ in range(4):
        _, _, _, _, info = env.step(np.array([0.5, 0.2]))
    last = info["state"]
    _, info = env.reset(seed=1)
    env.step(np.array([0.5, 0.2]))
    assert not np.array_equal(info["state"], last)
    np.testing.assert_array_equal(rec.calls[-1][0], info["state"])  # not the last episode's
    np.testing.assert_array_equal(rec.calls[-2][2], last)


def test_reset_and_step_report_the_same_keys():
    env = SituationObservationWrapper(HiddenDragEnv(), **TOY)
    _, info = env.reset(seed=0)
    at_reset = info["situation"]
    assert at_reset["id"] == -1 and at_reset["run_length"] == 0
    assert at_reset["distance"] == float("inf") and not at_reset["changepoint"]
    np.testing.assert_array_equal(at_reset["symbol"], np.zeros(env.identifier.symbol_dim))
    _, _, _, _, info = env.step(np.zeros(2))
    assert set(info["situation"]) == set(at_reset)


def _stream(env, steps: int, seed: int):
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        _, _, term, trunc, info = env.step(rng.uniform([-1, -1.5], [1, 1.5]))
        out.append((info["situation"]["id"], info["situation"]["symbol"]))
        if term or trunc:
            env.reset()
    return out


@pytest.mark.parametrize("dim", [26, None])  # given, or inferred from the first vector
def test_a_plain_function_works_as_featurizer(dim):
    feat = TransitionFeaturizer(GROUND_STATE_LAYOUT, 2)

    def plain(s_prev, a, s):
        return feat(s_prev, a, s)

    env = SituationObservationWrapper(HiddenDragEnv(), featurizer=plain, dim=dim, **TOY)
    assert env.observation_space.shape == (13,)
    assert (env.identifier is None) == (dim is None)
    got = _stream(env, 450, seed=3)
    assert env.identifier.dim == 26
    ref = _stream(SituationObservationWrapper(HiddenDragEnv(), **TOY), 450, seed=3)
    assert [i for i, _ in got] == [i for i, _ in ref] and max(i for i, _ in ref) >= 0
    np.testing.assert_array_equal(np.array([s for _, s in got]), np.array([s for _, s in ref]))


def test_bad_featurizers_and_sizes_are_clear_errors():
    plain = TransitionFeaturizer(GROUND_STATE_LAYOUT, 2).__call__
    with pytest.raises(ValueError, match="dim="):  # this symbol's size needs the vector's
        SituationObservationWrapper(HiddenDragEnv(), featurizer=plain, symbol="mean")
    with pytest.raises(TypeError, match="callable"):
        SituationTracker("not a function")
    with pytest.raises(ValueError, match="builds 26-D"):
        SituationTracker(TransitionFeaturizer(GROUND_STATE_LAYOUT, 2), dim=20)
    with pytest.raises(ValueError, match="dim must be"):
        SituationTracker(plain, dim=0)
    with pytest.raises(TypeError, match="not both"):
        SituationTracker(plain, SituationIdentifier(26), config=PaperConfig(tau=3.0))


def test_tracker_stream_reset_restore_and_identifier_swap():
    feat = TransitionFeaturizer(GROUND_STATE_LAYOUT, 2)
    tracker = SituationTracker(feat, SituationIdentifier(26))
    with pytest.raises(RuntimeError, match="reset"):
        tracker.step([0.0, 0.0], np.zeros(12))
    tracker.reset()  # no state: the step brings its previous state
    r = tracker.step([0.1, 0.0], np.ones(12), prev_state=np.zeros(12))
    assert tracker.current is r and r.id == -1 and r.run_length == 1
    np.testing.assert_array_equal(tracker.prev_state, np.ones(12))
    tracker.restore(3, [0.25])
    assert tracker.current.id == 3 and tracker.current.symbol.tolist() == [0.25]
    with pytest.raises(ValueError, match="symbols"):
        tracker.identifier = SituationIdentifier(26, symbol="onehot")
    with pytest.raises(ValueError, match="26"):
        tracker.identifier = SituationIdentifier(20)


def test_wrapper_agent_and_annotator_give_identical_situations():
    """One stream through the three consumers: the same ids and symbols, bit for bit."""
    env_id = "sa_envs/ASV-LakeWaves-v0"
    cfg = identifier_defaults(env_id, "paper").replace(tau=1e-9, min_support=20)  # runs -> entries
    wrapped = SituationObservationWrapper(gym.make(env_id), preset="paper", config=cfg)
    agent = SAPETSAgent(gym.make(env_id), AgentConfig(identifier=cfg))
    space = wrapped.action_space
    layout = wrapped.unwrapped.state_layout
    ds = TransitionDataset(layout.size, 2)
    rng = np.random.default_rng(0)
    seen_wrapper, seen_agent = [], []
    for episode in range(3):
        _, info = wrapped.reset(seed=episode)
        agent.start_episode(True)
        for _ in range(90):
            s, before = info["state"], info["situation"]
            a = rng.uniform(space.low, space.high)
            seen_wrapper.append((before["id"], before["symbol"]))
            seen_agent.append((agent.tracker.current.id, agent.symbol.copy()))
            _, _, term, trunc, info = wrapped.step(a)
            agent.observe(s, a, info["state"], info)
            ds.add(s, a, info["state"], episode=episode)
            if term or trunc:
                break
    annotated, ident = annotate_situations(ds, layout, **cfg.own_settings())
    assert ident.config == agent.identifier.config == wrapped.identifier.config
    ids = np.array([i for i, _ in seen_wrapper])
    assert (ids >= 0).sum() > 20 and len(set(ids[ids >= 0])) >= 2  # situations were found
    np.testing.assert_array_equal(np.array([i for i, _ in seen_agent]), ids)
    np.testing.assert_array_equal(annotated.situation_ids, ids)
    symbols = np.array([s for _, s in seen_wrapper])
    np.testing.assert_array_equal(np.array([s for _, s in seen_agent]), symbols)
    np.testing.assert_array_equal(annotated.symbols, symbols)
    wrapped.close()
    agent.env.close()
