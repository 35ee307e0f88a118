"""A refit starts EM from what the library already knows: the current entries' smoothed MAP
labels of the buffer (the k-means restarts come after it). Pins the mutant that dropped
this start (``results/mutation/survivors.md``, refit__mutmut_45)."""

from __future__ import annotations

import numpy as np

from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.hmm import forward_backward, sticky_transition
from sa_agents.situation.synthetic import switching_linear_system
from tests.situation.test_dynamics_identifier_filter import _feed


def _grown_identifier(em_restarts: int) -> DynamicsIdentifier:
    s = switching_linear_system(n=1500, n_regimes=3, seed=3)
    ident = DynamicsIdentifier(
        s.X.shape[1], s.n_inputs, warmup=200, refit_every=0, min_support=15, hazard_lambda=60.0,
        n_situations=2, em_restarts=em_restarts,
    )  # fmt: skip
    _feed(ident, s)
    return ident


def _spy_on_em(ident: DynamicsIdentifier) -> list[np.ndarray]:
    starts: list[np.ndarray] = []
    em = ident._em

    def spy(X, ep, K, init):
        starts.append(np.array(init))
        return em(X, ep, K, init)

    ident._em = spy
    return starts


def test_refit_starts_from_the_librarys_smoothed_labels_then_k_means():
    ident = _grown_identifier(em_restarts=2)
    assert len(ident.library) >= 2  # growth found situations: there is a start to keep
    X = np.array(ident._buffer)
    ep = np.array(ident._buffer_episodes)
    L = ident.library.loglik(X)
    first = np.r_[True, ep[1:] != ep[:-1]]
    g, _, _ = forward_backward(L, sticky_transition(L.shape[1], 1.0 / 60.0), first)
    want = g.argmax(axis=1)
    starts = _spy_on_em(ident)
    ident.refit()
    assert len(starts) == 3  # the library's start and the two k-means restarts
    np.testing.assert_array_equal(starts[0], want)
    assert not np.array_equal(starts[1], want)


def test_without_restarts_the_library_start_is_the_only_one():
    ident = _grown_identifier(em_restarts=0)
    starts = _spy_on_em(ident)
    ident.refit()
    assert len(starts) == 1
    assert len(np.unique(starts[0])) >= 2  # a labelling by the entries, not a constant
