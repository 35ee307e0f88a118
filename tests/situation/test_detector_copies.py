"""Copies of a trained identifier or detector (``copy.deepcopy``, pickle: what ``env.spec``
records and subprocess workers receive) behave exactly as the original."""

from __future__ import annotations

import copy
import pickle

import numpy as np

from sa_agents.situation import RegressionBOCD, SituationIdentifier
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW
from sa_agents.situation.synthetic import switching_stream
from tests.situation.test_bocd_live_runs import _regression_stream


def _assert_copies_step_as_the_original(obj, step: str, X, warm: int, scalars, arrays):
    """Feed ``X[:warm]``, copy ``obj`` both ways, then feed the rest to all three: every
    step's ``scalars`` equal and its ``arrays`` equal to the bit."""
    for x in X[:warm]:
        getattr(obj, step)(x)
    clones = [copy.deepcopy(obj), pickle.loads(pickle.dumps(obj))]
    for x in X[warm:]:
        ref = getattr(obj, step)(x)
        for c in clones:
            got = getattr(c, step)(x)
            assert [getattr(got, k) for k in scalars] == [getattr(ref, k) for k in scalars]
            for k in arrays:
                np.testing.assert_array_equal(getattr(got, k), getattr(ref, k))


def test_deep_copied_and_pickled_paper_identifier_step_as_the_original():
    X = switching_stream(d=6, n_situations=3, n_segments=5, segment_length=(50, 70), seed=2).X
    ident = SituationIdentifier(6, hazard_lambda=30.0, tau=5.0, min_support=20, warmup=20)
    _assert_copies_step_as_the_original(
        ident, "step", X, 150, ("id", "changepoint", "run_length"), ("symbol",)
    )


def test_copies_of_a_regression_detector_step_as_the_original():
    """A kept torch view of the statistics would stop sharing memory in a copy (the copy
    then updated the original's view): it diverged on 685 of 750 checks before."""
    X = _regression_stream()
    det = RegressionBOCD(MNIW.from_data(X[:100], 3), 30.0, prune_mass=1e-6)
    _assert_copies_step_as_the_original(
        det, "update", X, 150, ("map_run_length", "changepoint"), ("run_length_posterior",)
    )


def test_copies_of_the_dynamics_identifier_step_as_the_original():
    X = _regression_stream(n=700, seed=3)
    ident = DynamicsIdentifier(5, 3, warmup=100, refit_every=0, min_support=10)
    _assert_copies_step_as_the_original(
        ident, "step", X, 250, ("id", "changepoint", "created"), ("posterior",)
    )
