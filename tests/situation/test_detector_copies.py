"""Copies of a trained identifier (``copy.deepcopy``, pickle: what ``env.spec`` records and
subprocess workers receive) behave exactly as the original."""

from __future__ import annotations

import copy
import pickle

import numpy as np

from sa_agents.situation import SituationIdentifier
from sa_agents.situation.synthetic import switching_stream


def test_deep_copied_and_pickled_paper_identifier_step_as_the_original():
    X = switching_stream(d=6, n_situations=3, n_segments=5, segment_length=(50, 70), seed=2).X
    ident = SituationIdentifier(6, hazard_lambda=30.0, tau=5.0, min_support=20, warmup=20)
    for x in X[:150]:
        ident.step(x)
    clones = [copy.deepcopy(ident), pickle.loads(pickle.dumps(ident))]
    for x in X[150:]:
        ref = ident.step(x)
        for c in clones:
            got = c.step(x)
            assert (got.id, got.changepoint, got.run_length) == (
                ref.id,
                ref.changepoint,
                ref.run_length,
            )
            np.testing.assert_array_equal(got.symbol, ref.symbol)
