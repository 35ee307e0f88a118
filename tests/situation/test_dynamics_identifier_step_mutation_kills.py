"""Exact behaviour of the dynamics identifier's step: the answer during warm-up and with an
empty library, the training (detector) path's fields, changepoints from the filter and from
the detector (the run split at a detector change), the episode reset with and without
``keep_belief``, the last refit when training is switched off, and the input check (issue
14: the survivors of ``_answer``, ``_filter_change``, ``_reset_run``, ``_step``,
``set_training`` and ``step`` in the mutation run of ``situation:dynamics_identifier`` at
251644e)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from sa_agents.situation.bocd import RegressionBOCD
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from tests.situation.test_dynamics_identifier_filter_mutation_kills import (
    _frozen,
    _reference_filter,
)
from tests.situation.test_dynamics_identifier_filter_mutation_kills import _rows as _rows1
from tests.situation.test_dynamics_identifier_runs_mutation_kills import (
    _feed,
    _ready,
    _rows,
    _with_entries,
)


def _is_no_answer(out, run_length: int, posterior_dim: int = 9, symbol_dim: int = 8) -> None:
    """The fields of an answer without a belief (warm-up): nothing identified."""
    assert (out.id, out.changepoint, out.changepoint_at, out.created) == (-1, False, None, None)
    assert type(out.changepoint) is bool
    assert type(out.probability) is float and out.probability == 0.0
    assert out.distance == math.inf and out.run_length == run_length
    np.testing.assert_array_equal(out.posterior, np.zeros(posterior_dim))
    np.testing.assert_array_equal(out.symbol, np.zeros(symbol_dim))


# ------------------------------------------------------------------ warm-up, empty library
def test_warm_up_answers_nothing_and_counts_its_steps_until_exactly_warmup_vectors():
    """step 12, 15, 16, 17, 24; _answer 8, 9, 10, 12; _reset_run 28: the first
    ``warmup - 1`` answers have no belief (id -1, probability 0, an all-zero posterior,
    no change) and run lengths 1, 2, ...; the ``warmup``-th vector builds the prior."""
    ident = DynamicsIdentifier(4, 2, warmup=20, refit_every=0)
    X = _rows(np.random.default_rng(20), 20, 0)
    for i, x in enumerate(X[:19]):
        _is_no_answer(ident.step(x), run_length=i + 1)
        assert ident.prior is None
    last = ident.step(X[19])
    assert ident.prior is not None and last.run_length == 20


def test_a_step_with_an_empty_library_is_all_unknown():
    """_answer 12, 13, 14, 15, 16 (and _step 19, 20, 21, 24 on the training path): no
    entries yet, the belief is all on "unknown", the last slot of the posterior."""
    ident = _ready()
    outs = _feed(ident, _rows(np.random.default_rng(21), 3, 1))
    for i, out in enumerate(outs):
        assert (out.id, out.changepoint, out.changepoint_at) == (-1, False, None)
        assert out.created is None and out.run_length == i + 1
        assert type(out.probability) is float and out.probability == 0.0
        np.testing.assert_array_equal(out.posterior, [0.0] * 8 + [1.0])
        np.testing.assert_array_equal(out.symbol, np.zeros(8))
        assert out.distance == math.inf


def test_a_situation_vector_of_another_length_is_refused_by_name():
    """step 3, 4, 6, 7, 8, 9."""
    ident = _ready()
    for n in (5, 3):
        msg = f"situation vector must have length 4, got {n}"
        with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
            ident.step(np.zeros(n))
    msg = "situation vector must be a 1-D vector, got shape (1, 4)"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        ident.step(np.zeros((1, 4)))


# ------------------------------------------------------------------ the training path
def test_training_steps_report_the_filter_change_distance_and_probability():
    """The detector (training) path with filter changes, three entries: ten rows of regime 0,
    then ten of regime 1; with ``confirm=3`` the change is declared on the third row of
    regime 1, located at its first (index 10); run lengths count from the episode start,
    then from the located change; ``distance`` is ``-loglik`` of the MAP entry,
    ``probability`` its posterior, ``created`` None; a gross outlier then reports no change.

    Kills _step 17, 19, 20, 21, 24, 49, 61, 72, 73, 77, 78, 79, 80; _answer 30, 32, 36, 45,
    50, 52; _filter_change 19."""
    ident = _with_entries(confirm=3)
    rng = np.random.default_rng(22)
    X = np.vstack([_rows(rng, 10, 0), _rows(rng, 10, 1)])
    outs = []
    for x in X:
        out = ident.step(x)
        outs.append(out)
        L = ident.library.loglik_row(x)
        assert out.distance == pytest.approx(-L[out.id], rel=1e-12, abs=0)
        assert type(out.probability) is float and out.probability == out.posterior[out.id]
        assert out.created is None
    assert [o.id for o in outs] == [0] * 10 + [1] * 10
    assert [o.changepoint for o in outs] == [False] * 12 + [True] + [False] * 7
    assert [o.changepoint_at for o in outs] == [None] * 12 + [10] + [None] * 7
    assert [o.run_length for o in outs] == list(range(1, 13)) + list(range(3, 11))
    assert len(ident._buffer) == 20
    huge = X[-1].copy()
    huge[2:] = 1e10
    out = ident.step(huge)
    assert (out.id, out.changepoint, out.changepoint_at, out.created) == (1, False, None, None)
    assert out.run_length == 10


def test_training_first_identification_after_entries_appear_is_not_a_change():
    """_step 69 (``_map = +1`` after a step without entries): one training step with an
    empty library, then two entries appear; with ``confirm=1`` the first identification
    is the episode's confirmed entry, not a change."""
    ident = _ready(confirm=1)
    rng = np.random.default_rng(23)
    assert ident.step(_rows(rng, 1, 1)[0]).id == -1
    ident.library.add_run(_rows(rng, 200, 0))
    ident.library.add_run(_rows(rng, 200, 1))
    outs = _feed(ident, _rows(rng, 3, 1))
    assert [o.id for o in outs] == [1, 1, 1]
    assert [o.changepoint for o in outs] == [False, False, False]


def test_training_switch_to_an_entry_added_mid_episode_is_a_change():
    """_step 68 (``len(post) > 2``: with one entry the MAP is never recorded): one entry
    identified for three training steps, then a second one appears and the rows are its;
    with ``confirm=1`` the first step on it is a change, located there."""
    ident = _ready(confirm=1)
    rng = np.random.default_rng(24)
    ident.library.add_run(_rows(rng, 200, 0))
    assert [o.id for o in _feed(ident, _rows(rng, 3, 0))] == [0, 0, 0]
    ident.library.add_run(_rows(rng, 200, 1))
    out = ident.step(_rows(rng, 1, 1)[0])
    assert (out.id, out.changepoint, out.changepoint_at, out.run_length) == (1, True, 3, 1)


# ------------------------------------------------------------------ detector changes
def test_bocd_changes_split_the_run_where_the_new_segment_starts():
    """``changepoint_source="bocd"``, training, an empty library: 20 rows of regime 0 then
    20 of regime 1. Changes are exactly those of a detector of the same settings fed the
    same rows; at the change the rows before its location close into entry 0 (returned as
    ``created``), the rest stays the run and closes into entry 1 at the episode's end.

    Kills _step 27, 28, 46, 49, 50, 51, 52, 53, 74; _answer 32, 34."""
    ident = _ready(changepoint_source="bocd")
    rng = np.random.default_rng(25)
    X = np.vstack([_rows(rng, 20, 0), _rows(rng, 20, 1)])
    c = ident.config
    det = RegressionBOCD(
        ident.prior, hazard_lambda=c.hazard_lambda, max_run_length=c.max_run_length,
        confirm=5, prune_mass=c.prune_mass,
    )  # fmt: skip
    ref = [det.update(x) for x in X]
    [s] = [i for i, r in enumerate(ref) if r.changepoint]  # the premise: one change
    a = ref[s].changepoint_at
    assert 18 <= a <= 22 and s > a
    outs = _feed(ident, X)
    assert [o.changepoint for o in outs] == [r.changepoint for r in ref]
    assert [o.changepoint_at for o in outs] == [r.changepoint_at for r in ref]
    assert [o.created for o in outs] == [None] * s + [0] + [None] * (39 - s)
    assert outs[s].run_length == s + 1 - a and outs[-1].run_length == 40 - a
    assert ident.library.supports == [float(a)]
    np.testing.assert_allclose(ident.library[0].M, ident.prior.update_batch(X[:a]).M)
    assert ident.end_run() == 1
    assert ident.library.supports == [float(a), float(40 - a)]
    np.testing.assert_allclose(ident.library[1].M, ident.prior.update_batch(X[a:]).M)


# ------------------------------------------------------------------ filter changes
def test_unknown_is_never_a_change_candidate():
    """_filter_change 1, 2: rows far from every entry (nearest to entry 0, the confirmed
    one) put the belief on "unknown"; the candidate is the best *entry*, so no change."""
    ident = _with_entries(confirm=3)
    ident.set_training(False)
    rng = np.random.default_rng(26)
    far = _rows(rng, 6, 0)
    far[:, 2:] += 20.0
    assert all(ident.detector._prior_distance(x) < ident.detector.gross_sigmas**2 for x in far)
    outs = _feed(ident, np.vstack([_rows(rng, 3, 0), far]))
    assert all(o.posterior[-1] > 0.99 for o in outs[3:])  # the premise
    assert [o.id for o in outs] == [0] * 9
    assert [o.changepoint for o in outs] == [False] * 9


def _first_change(confirm_prob: float):
    """Frozen, two close entries (offset shift 0.6 against noise 0.5): regime-0 rows, then
    shifted rows; the first change's step and the posterior of its entry there."""
    ident = _with_entries(n_entries=1, confirm=2, confirm_prob=confirm_prob, hazard_lambda=4.0)
    rng = np.random.default_rng(27)
    shifted = _rows(rng, 200, 0)
    shifted[:, 2:] += 0.6
    ident.library.add_run(shifted)
    ident.set_training(False)
    rng = np.random.default_rng(28)
    X = np.vstack([_rows(rng, 4, 0, noise=0.5), _rows(rng, 6, 0, noise=0.5) + [0, 0, 0.6, 0.6]])
    for i, x in enumerate(X):
        out = ident.step(x)
        if out.changepoint:
            return i, float(out.posterior[out.id])
    return None, None


def test_a_change_needs_a_posterior_of_at_least_confirm_prob():
    """_filter_change 28: with ``confirm_prob`` equal to the posterior the change had
    without one, it is still declared at the same step."""
    step, p = _first_change(0.0)
    assert step is not None and 0.5 < p < 1.0  # the premise: not saturated
    assert _first_change(p) == (step, p)


# ------------------------------------------------------------------ episode reset
def _two_episodes(keep_belief: bool):
    """Frozen, two entries (offsets 0 and 1, one input), an unknown penalty: an episode of
    ambiguous rows near offset 0, then one of rows near 0.6 (no belief saturates;
    ``confirm=10``: no change)."""
    ident, rng = _frozen(
        2, hazard_lambda=4.0, unknown_penalty=0.7, max_situations=3, confirm=10,
        keep_belief=keep_belief,
    )  # fmt: skip
    X1, X2 = _rows1(rng, 4, 0.0, noise=0.3), _rows1(rng, 4, 0.6, noise=0.3)
    first = _feed(ident, X1)
    ident.end_run()
    second = _feed(ident, X2)
    return ident, X1, X2, first, second


def _posteriors(steps, K: int = 2) -> np.ndarray:
    return np.array([np.r_[s.posterior[:K], s.posterior[-1]] for s in steps])


def test_keep_belief_carries_the_belief_into_the_next_episode():
    """_reset_run 2, 3, 5, 6, 7, 8, 9, 10, 11: the two episodes are one forward chain."""
    ident, X1, X2, first, second = _two_episodes(keep_belief=True)
    ref, _ = _reference_filter(ident, np.vstack([X1, X2]))
    np.testing.assert_allclose(_posteriors(first + second), ref, rtol=1e-9, atol=1e-300)
    fresh, _ = _reference_filter(ident, X2)
    assert np.abs(_posteriors(second)[0] - fresh[0]).max() > 1e-3  # the premise
    assert [s.run_length for s in second] == [1, 2, 3, 4]


def test_without_keep_belief_each_episode_starts_from_the_uniform_belief():
    """_reset_run 4, 28: the second episode is a chain of its own; run lengths restart."""
    ident, X1, X2, first, second = _two_episodes(keep_belief=False)
    ref, _ = _reference_filter(ident, X2)
    np.testing.assert_allclose(_posteriors(second), ref, rtol=1e-9, atol=1e-300)
    joined, _ = _reference_filter(ident, np.vstack([X1, X2]))
    assert np.abs(joined[4] - ref[0]).max() > 1e-3  # the premise
    assert [s.run_length for s in second] == [1, 2, 3, 4]


# ------------------------------------------------------------------ the last refit
def _buffered(n_rows: int = 30, **kw) -> DynamicsIdentifier:
    """``_ready`` (training) fed ``n_rows`` vectors of two regimes, one episode."""
    ident = _ready(em_restarts=0, **kw)
    rng = np.random.default_rng(30)
    _feed(ident, np.vstack([_rows(rng, n_rows // 2, 0), _rows(rng, n_rows - n_rows // 2, 1)]))
    assert len(ident._buffer) == ident._since_refit == n_rows
    return ident


def _freezing_refits(**kw) -> bool:
    ident = _buffered(**kw)
    ident.set_training(False)
    assert not ident.training and ident.library.frozen
    return ident.library.generation == 1


def test_switching_training_off_refits_exactly_when_due():
    """set_training 7, 10, 11, 14: a buffer of exactly ``refit_min`` vectors is refitted
    with ``refit_every=1``; ``refit_every=0`` never refits."""
    assert _freezing_refits(refit_every=1, refit_min=30)
    assert not _freezing_refits(refit_every=0, refit_min=30)
    assert not _freezing_refits(refit_every=1, refit_min=31)


def test_only_switching_training_off_with_new_vectors_refits():
    """set_training 2, 12, 13: switching training on (already on) never refits; after a
    refit, switching off again refits only once a vector came in since, even one."""
    ident = _buffered(refit_every=1, refit_min=30)
    ident.set_training(True)
    assert ident.library.generation == 0 and ident.training
    ident.set_training(False)
    assert ident.library.generation == 1 and ident._since_refit == 0
    ident.set_training(True)
    ident.set_training(False)
    assert ident.library.generation == 1
    ident.set_training(True)
    ident.step(_rows(np.random.default_rng(31), 1, 0)[0])
    assert ident._since_refit == 1
    ident.set_training(False)
    assert ident.library.generation == 2
