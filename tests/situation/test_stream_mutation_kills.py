"""feed_stream: the rows an identifier sees are float64, ``episodes`` of any shape is
flattened, and the declared / located arrays are int64 even when nothing was declared."""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.situation.identifier import SituationStep
from sa_agents.situation.stream import feed_stream


class _Recorder:
    """Answers id 0 with no change (or a scripted change) and records each row it is fed."""

    def __init__(self, changes=()):
        self.rows: list[np.ndarray] = []
        self.ends = 0
        self.changes = dict(changes)  # step index -> run_length of a declared change

    def step(self, x):
        t = len(self.rows)
        self.rows.append(x)
        rl = self.changes.get(t)
        return SituationStep(0, np.zeros(1), 0.0, rl is not None, None, rl or t + 1, None)

    def end_run(self):
        self.ends += 1
        return None


@pytest.mark.parametrize(
    "X",
    [
        np.array([[1, 2], [3, 4]], dtype=np.int64),
        np.array([[1.5, 2.5], [3.5, 4.5]], dtype=np.float32),
        [[1, 2], [3, 4]],
    ],
)
def test_each_row_fed_to_the_identifier_is_float64(X):
    """Kills x_feed_stream__mutmut_3, _5 (X no longer cast to float64)."""
    ident = _Recorder()
    feed_stream(ident, X)
    assert len(ident.rows) == 2
    for row, want in zip(ident.rows, np.asarray(X, dtype=np.float64), strict=True):
        assert row.dtype == np.float64 and row.shape == (2,)
        np.testing.assert_array_equal(row, want)


def test_episodes_given_as_a_one_row_matrix_is_flattened():
    """Kills x_feed_stream__mutmut_30 (reshape(None) keeps the [1, n] shape and rejects it)."""
    ident = _Recorder()
    out = feed_stream(ident, np.zeros((4, 1)), episodes=np.array([[0, 0, 1, 1]]))
    assert ident.ends == 2  # once at the boundary before row 2, once after the last row
    np.testing.assert_array_equal(out.prior_ids, [-1, 0, -1, 0])


def test_episodes_with_two_columns_counts_all_its_entries():
    """Kills x_feed_stream__mutmut_30 (an [n, 2] episodes would pass the length check)."""
    with pytest.raises(ValueError, match=re.escape("episodes has 8 entries for 4 rows")):
        feed_stream(_Recorder(), np.zeros((4, 1)), episodes=np.zeros((4, 2), dtype=np.int64))


def test_declared_and_located_are_int64_when_nothing_was_declared():
    """Kills x_feed_stream__mutmut_86, _88, _90, _92 (np.array([]) would be float64)."""
    out = feed_stream(_Recorder(), np.zeros((3, 2)))
    assert out.declared.shape == out.located.shape == (0,)
    assert out.declared.dtype == np.int64 and out.located.dtype == np.int64
    empty = feed_stream(_Recorder(), np.zeros((0, 2)))
    assert empty.declared.dtype == np.int64 and empty.located.dtype == np.int64
    assert empty.ids.dtype == empty.prior_ids.dtype == np.int64


def test_declared_and_located_values_and_dtype_with_changes():
    """The declared rows and located starts (t - run_length + 1) of two scripted changes."""
    out = feed_stream(_Recorder({2: 1, 4: 2}), np.zeros((5, 1)))
    np.testing.assert_array_equal(out.declared, [2, 4])
    np.testing.assert_array_equal(out.located, [2, 3])
    assert out.declared.dtype == out.located.dtype == np.int64
