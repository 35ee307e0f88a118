"""Behaviour of ``sa_agents.situation.hmm`` that the exhaustive mutation run of that module
(``python benchmarks/mutation_score.py --groups situation:hmm --max-mutants``) found unpinned:
input validation and its messages, empty and one-step streams, the filter's outputs, the
online filter's growth, and the episode-parallel recursions' fall-back on a zero likelihood.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from sa_agents.situation import hmm
from sa_agents.situation.hmm import (
    OnlineFilter,
    check_probability,
    episode_starts_of,
    forward_backward,
    forward_filter,
    sticky_transition,
    viterbi,
)

A2 = np.array([[0.9, 0.1], [0.2, 0.8]])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"loglik": np.zeros(4)}, r"loglik must be \(T, K\) with K >= 1, got shape \(4,\)"),
        ({"loglik": np.zeros((4, 0))}, r"loglik must be \(T, K\) with K >= 1"),
        ({"loglik": np.array([[0.0, np.nan]] * 3)}, "^loglik has NaN or \\+inf entries$"),
        ({"loglik": np.array([[0.0, np.inf]] * 3)}, "^loglik has NaN or \\+inf entries$"),
        ({"transition": np.eye(3)}, r"transition must be a \(2, 2\) row-stochastic matrix"),
        ({"transition": np.array([[1.2, -0.2], [0.5, 0.5]])}, "row-stochastic"),  # rows sum to 1
        ({"transition": np.array([[0.5, 0.6], [0.5, 0.5]])}, "row-stochastic"),
        ({"initial": np.array([0.5, 0.6])}, "^initial must be a probability vector of length 2$"),
        ({"initial": np.array([1.5, -0.5])}, "initial must be a probability vector"),
        ({"initial": np.array([0.5, 0.25, 0.25])}, "initial must be a probability vector"),
        ({"episode_starts": np.zeros(5, dtype=bool)}, "^episode_starts must have length 3$"),
    ],
)
@pytest.mark.parametrize("fn", [forward_filter, forward_backward, viterbi])
def test_bad_input_is_refused_with_a_message_naming_it(fn, kwargs, message):
    args = {"loglik": np.zeros((3, 2)), "transition": A2, "episode_starts": None, "initial": None}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        fn(args["loglik"], args["transition"], args["episode_starts"], args["initial"])


def test_float32_inputs_are_computed_in_float64():
    rng = np.random.default_rng(0)
    L = rng.normal(scale=3.0, size=(9, 2)).astype(np.float32)
    A, pi = A2.astype(np.float32), np.array([0.3, 0.7], dtype=np.float32)
    want = forward_backward(L.astype(np.float64), A.astype(np.float64), None, pi.astype(float))
    got = forward_backward(L, A, None, pi)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert got[2] == want[2]
    res = forward_filter(L, A, None, pi)
    assert res.posterior.dtype == np.float64
    f64 = forward_filter(L.astype(float), A.astype(float), None, pi.astype(float))
    np.testing.assert_array_equal(res.posterior, f64.posterior)


def test_a_transition_with_zeros_warns_nothing(hmm_recursions):
    L = np.random.default_rng(1).normal(size=(8, 2))
    starts = np.zeros(8, dtype=bool)
    starts[[0, 4]] = True
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        forward_backward(L, np.eye(2), starts, np.array([1.0, 0.0]))
        forward_filter(L, np.eye(2), starts, np.array([1.0, 0.0]))
        viterbi(L, np.eye(2), starts, np.array([1.0, 0.0]))


def test_empty_streams_give_empty_results():
    L = np.zeros((0, 3))
    res = forward_filter(L, sticky_transition(3, 0.1))
    assert res.ids.shape == (0,) and res.ids.dtype == np.int64
    assert res.map_prob.shape == (0,) and res.posterior.shape == (0, 3)
    assert res.log_evidence == 0.0
    g, xi, ev = forward_backward(L, sticky_transition(3, 0.1))
    assert g.shape == (0, 3) and ev == 0.0
    np.testing.assert_array_equal(xi, np.zeros((3, 3)))
    assert viterbi(L, sticky_transition(3, 0.1)).shape == (0,)


def test_one_and_two_step_streams_count_transitions_exactly():
    L = np.array([[0.0, math.log(3.0)]])
    g, xi, ev = forward_backward(L, A2, None, np.array([0.5, 0.5]))
    np.testing.assert_allclose(g, [[0.25, 0.75]], rtol=1e-15)
    assert xi.shape == (2, 2) and not xi.any()
    assert ev == pytest.approx(math.log(2.0), rel=1e-15)  # 0.5 * 1 + 0.5 * 3
    # two steps, one episode: xi = P(s0, s1 | x) by hand
    L = np.log(np.array([[1.0, 2.0], [3.0, 1.0]]))
    joint = np.array(
        [[0.5 * 1 * 0.9 * 3, 0.5 * 1 * 0.1 * 1], [0.5 * 2 * 0.2 * 3, 0.5 * 2 * 0.8 * 1]]
    )
    _, xi, ev = forward_backward(L, A2, None, np.array([0.5, 0.5]))
    np.testing.assert_allclose(xi, joint / joint.sum(), rtol=1e-14)
    assert ev == pytest.approx(math.log(joint.sum()), rel=1e-14)


def test_the_filter_returns_its_map_and_map_probability():
    L = np.random.default_rng(2).normal(scale=2.0, size=(7, 3))
    res = forward_filter(L, sticky_transition(3, 0.2))
    np.testing.assert_array_equal(res.map_prob, res.posterior.max(axis=1))
    np.testing.assert_array_equal(res.ids, res.posterior.argmax(axis=1))
    assert res.map_prob.shape == (7,)


def test_the_filter_refuses_a_zero_likelihood_step_by_its_index():
    L = np.zeros((6, 2))
    L[3] = -np.inf  # no state explains step 3
    for fn in (forward_filter, forward_backward):
        with pytest.raises(FloatingPointError, match="^step 3: every situation gives the data"):
            fn(L, A2)
    L = np.zeros((6, 2))
    L[1, 1] = L[4, 0] = -np.inf  # state 0 from step 1 on, then ruled out at step 4
    with pytest.raises(FloatingPointError, match="^step 4: the data has zero likelihood under"):
        forward_filter(L, np.eye(2))


def test_a_zero_likelihood_reached_through_the_chain_is_found_on_either_path(hmm_recursions):
    # the data rules out state 1 at step 1 and state 0 at step 2: with no switching
    # (identity A) nothing explains step 2, but only inside the episode (a fresh start would)
    L = np.zeros((12, 2))
    L[1, 1] = -np.inf
    L[2, 0] = -np.inf
    starts = np.zeros(12, dtype=bool)
    starts[[0, 3, 6, 9]] = True  # four 3-step episodes: the zero is at episode 0's last step
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(FloatingPointError, match="^step 2: the data has zero likelihood"):
            forward_backward(L, np.eye(2), starts)


def test_the_episode_path_starts_at_exactly_four_episodes_a_stream(monkeypatch):
    calls = []
    real = hmm._recursions_by_episode
    monkeypatch.setattr(hmm, "_recursions_by_episode", lambda *a: calls.append(1) or real(*a))
    L = np.zeros((100, 2))
    starts = np.zeros(100, dtype=bool)
    starts[::25] = True  # longest episode 25 = T / 4
    forward_backward(L, A2, starts)
    assert calls == [1]


@pytest.mark.parametrize("p, ok", [(0.5, True), (1.0, False), (1.5, False), (0.0, False)])
def test_probabilities_must_lie_strictly_between_zero_and_one(p, ok):
    if ok:
        assert check_probability(p, "x") == p
    else:
        with pytest.raises(ValueError, match=f"^x must be in \\(0, 1\\), got {p}$"):
            check_probability(p, "x")


def test_constructors_name_the_bad_argument():
    with pytest.raises(ValueError, match="^n_states must be >= 1, got 0$"):
        sticky_transition(0, 0.1)
    with pytest.raises(ValueError, match="^switch_prob must be in"):
        sticky_transition(3, 1.0)
    with pytest.raises(ValueError, match="^switch_prob must be in"):
        OnlineFilter(0.0)
    with pytest.raises(ValueError, match="^new_mass must be in"):
        OnlineFilter(0.1, new_mass=1.0)
    with pytest.raises(ValueError, match=r"^episodes must have length 4, got shape \(3,\)$"):
        episode_starts_of(np.zeros(3), 4)


def test_online_filter_predicts_uniform_then_grows_and_refuses_to_shrink():
    f = OnlineFilter(0.1, new_mass=0.4)
    np.testing.assert_allclose(f.predict(3), np.full(3, -math.log(3)), rtol=1e-15)
    with pytest.raises(ValueError, match="^the filter needs at least one situation$"):
        f.predict(0)
    post = f.step(np.log([0.2, 0.8]))
    np.testing.assert_allclose(post, [0.2, 0.8], rtol=1e-14)
    # two new situations share new_mass; the old belief keeps 1 - new_mass, then moves
    b = np.r_[0.6 * np.array([0.2, 0.8]), 0.2, 0.2]
    moved = 0.9 * b + 0.1 * (1 - b) / 3
    np.testing.assert_allclose(np.exp(f.predict(4)), moved, rtol=1e-13)
    f.step(np.zeros(4))
    with pytest.raises(ValueError, match="^the filter held 4 situations, got 3: they cannot"):
        f.predict(3)


def test_online_filter_with_one_situation_is_certain_and_flattens_row_input():
    f = OnlineFilter(0.1)
    out = f.step(np.array([[-3.0]]))
    assert out.shape == (1,) and out[0] == 1.0
    p = f.predict(1)
    assert p.shape == (1,) and p[0] == 0.0
    out = f.step(np.array([[-1.0, -2.0]]))  # (1, K) rows are read as length-K vectors
    assert out.shape == (2,)
    with pytest.raises(ValueError, match="^loglik has NaN or \\+inf entries$"):
        f.step(np.array([0.0, np.nan]))


def test_the_step_by_step_fall_back_keeps_the_episode_starts(hmm_recursions):
    # episode 0 (rows 0-2) ends sure of state 1; episode 1 (rows 3-5) restarts uniform, is
    # then sure of state 0 (row 4), and nothing explains row 5. Carried over from episode 0,
    # the belief would already fail at row 4.
    L = np.zeros((12, 2))
    L[1, 0] = L[4, 1] = L[5, 0] = -np.inf
    starts = np.zeros(12, dtype=bool)
    starts[[0, 3, 6, 9]] = True
    with pytest.raises(FloatingPointError, match="^step 5: the data has zero likelihood"):
        forward_backward(L, np.eye(2), starts)


def test_online_filter_grows_from_one_situation_with_the_new_mass():
    f = OnlineFilter(0.1, new_mass=0.4)
    f.step(np.array([-2.0]))
    b = np.array([0.6, 0.2, 0.2])  # the old situation keeps 1 - new_mass, two share the rest
    np.testing.assert_allclose(np.exp(f.predict(3)), 0.9 * b + 0.1 * (1 - b) / 2, rtol=1e-13)
