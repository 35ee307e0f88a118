"""Passive mode identifies: the filter identifier, fed a dataset whole, labels every
transition of every traction segment with that traction's situation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.pets.agent import SAPETSAgent
from sa_agents.situation import TransitionFeaturizer
from sa_envs.core.state import UGV_STATE_LAYOUT
from tests.pets.test_agent import UGV, _switching_dataset, tiny_config


def test_passive_filter_labels_each_traction_segment_with_its_own_situation():
    feat = TransitionFeaturizer(UGV_STATE_LAYOUT, 2)
    ident = {
        "kind": "filter",
        "select": feat.dynamics_selection(("vx", "vy", "wz")),  # what the traction acts on
        "n_inputs": feat.input_dim,
        "tied_slopes": False,  # the traction scales the command -> speed slopes
        "n_situations": 2,
        "warmup": 100,
        "refit_min": 200,
        "refit_every": 200,
        # the prior (the "unknown" hypothesis) is fitted on exactly the first 100 grip rows,
        # so there it ties with the grip entry; half a nat of handicap breaks the tie (the
        # warm-up rows used to be buffered twice, which tilted EM's grip entry toward them)
        "unknown_penalty": 0.5,
    }
    ds = _switching_dataset()  # grip, slip, grip, slip: 150 steps each
    env = gym.make(UGV)
    agent = SAPETSAgent(env, tiny_config(identifier=ident))
    ids = agent.train_passive(ds).situation_ids  # MAP segmentation of the whole dataset
    env.close()
    segments = ids.reshape(4, 150)
    grip, slip = segments[0, 0], segments[1, 0]
    assert grip >= 0 and slip >= 0 and grip != slip
    np.testing.assert_array_equal(segments[0::2], grip)  # both grip segments, every row
    np.testing.assert_array_equal(segments[1::2], slip)
