"""Passive training labels a whole dataset with the identifier's MAP segmentation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.buffer import annotate_situations
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.wrappers import identifier_defaults
from tests.pets.test_agent import UGV, _switching_dataset, tiny_config


def _agent(env) -> SAPETSAgent:
    ident = identifier_defaults(UGV, "filter").replace(warmup=100, min_support=20)
    return SAPETSAgent(env, tiny_config(identifier=ident))


def test_passive_training_segments_the_whole_dataset_and_keeps_the_online_pass_on_request():
    env = gym.make(UGV)
    try:
        ds = _switching_dataset()
        seg = _agent(env)
        assert isinstance(seg.identifier, DynamicsIdentifier)
        annotated = seg.train_passive(ds, fit=False)  # labels="auto": segment; symbols online
        ident = seg.identifier
        assert ident.training and len(ident) >= 1  # it learned, and is back in training
        feat = seg.tracker.featurizer
        rows = zip(ds.states, ds.actions, ds.next_states, strict=True)
        X = np.array([feat(s, a, s2) for s, a, s2 in rows])
        ids = ident.map_labels(X, ds.episodes)
        assert (ids >= 0).mean() > 0.9 and len(np.unique(ids[ids >= 0])) == 2
        # ids: the MAP situation of each row's own transition; symbols: the frozen online
        # pass's (what the agent will be given when it acts)
        ident.set_training(False)
        online, _ = annotate_situations(ds, seg.layout, ident, feat)
        ident.set_training(True)
        np.testing.assert_array_equal(annotated.situation_ids, ids)
        np.testing.assert_array_equal(annotated.symbols, online.symbols)
        assert not np.array_equal(online.situation_ids, ids)  # the two labellings differ
        np.testing.assert_array_equal(seg.buffer.situation_ids, ids)
        np.testing.assert_array_equal(seg.buffer.symbols, online.symbols)
        # symbols="segment": each row carries its MAP situation's symbol
        full = _agent(env).train_passive(ds, fit=False, symbols="segment")
        np.testing.assert_array_equal(full.situation_ids, ids)
        np.testing.assert_array_equal(full.symbols, [ident.symbol_of(int(k)) for k in ids])
        # the explicit online option: the frozen library's online pass, as before
        onl = _agent(env)
        got = onl.train_passive(ds, fit=False, labels="online")
        np.testing.assert_array_equal(got.situation_ids, online.situation_ids)
        np.testing.assert_array_equal(got.symbols, online.symbols)
        assert got.situation_ids[0] == -1  # online: nothing known before the first row
        with pytest.raises(ValueError, match="labels must be"):
            _agent(env).train_passive(ds, fit=False, labels="viterbi")
        with pytest.raises(ValueError, match="symbols must be"):
            _agent(env).train_passive(ds, fit=False, symbols="map")
    finally:
        env.close()


def test_passive_training_of_the_paper_identifier_stays_online_and_refuses_segment():
    env = gym.make(UGV)
    try:
        ds = _switching_dataset(n_per=60, segments=2)
        paper = SAPETSAgent(env, tiny_config(identifier={"tau": 8.0, "min_support": 40}))
        with pytest.raises(ValueError, match="offline segmentation"):
            paper.train_passive(ds, fit=False, labels="segment")
        with pytest.raises(ValueError, match="offline segmentation"):
            paper.train_passive(ds, fit=False, symbols="segment")
        assert len(paper.buffer) == 0  # refused before anything was learned or added
        auto = SAPETSAgent(env, tiny_config(identifier={"tau": 8.0, "min_support": 40}))
        online = SAPETSAgent(env, tiny_config(identifier={"tau": 8.0, "min_support": 40}))
        a = auto.train_passive(ds, fit=False)
        b = online.train_passive(ds, fit=False, labels="online")
        np.testing.assert_array_equal(a.situation_ids, b.situation_ids)
        np.testing.assert_array_equal(a.symbols, b.symbols)
    finally:
        env.close()
