"""feed_stream: runs closed at exactly the episode boundaries and at the end, ids after and
before each row, declared and located changes, and its input errors."""

from __future__ import annotations

import numpy as np
import pytest

from sa_agents.situation.identifier import SituationIdentifier, SituationStep
from sa_agents.situation.stream import feed_stream
from sa_agents.situation.synthetic import switching_stream


class _Scripted:
    """Answers a script of (id, changepoint, run_length) and records every call."""

    def __init__(self, script):
        self.script = list(script)
        self.calls: list = []

    def step(self, x):
        self.calls.append(("step", float(x[0])))
        sid, cp, rl = self.script.pop(0)
        return SituationStep(sid, np.zeros(1), 0.0, cp, None, rl, None)

    def end_run(self):
        self.calls.append(("end",))
        return None


def test_runs_close_at_each_episode_boundary_and_at_the_end():
    X = np.arange(6, dtype=float)[:, None]
    script = [(-1, False, 1), (0, False, 2), (0, False, 1), (1, True, 2), (1, False, 3),
              (2, True, 1)]  # fmt: skip
    ident = _Scripted(script)
    out = feed_stream(ident, X, episodes=np.array([4, 4, 7, 7, 7, 9]))
    assert ident.calls == [("step", 0.0), ("step", 1.0), ("end",), ("step", 2.0),
                           ("step", 3.0), ("step", 4.0), ("end",), ("step", 5.0),
                           ("end",)]  # fmt: skip
    np.testing.assert_array_equal(out.ids, [-1, 0, 0, 1, 1, 2])
    # the id held before each row; -1 at each episode's first row
    np.testing.assert_array_equal(out.prior_ids, [-1, -1, -1, 0, 1, -1])
    np.testing.assert_array_equal(out.declared, [3, 5])
    np.testing.assert_array_equal(out.located, [2, 5])  # t - run_length + 1
    assert out.ids.dtype == out.located.dtype == np.int64


def test_one_episode_without_episodes_and_an_empty_stream():
    ident = _Scripted([(0, False, 1), (0, False, 2)])
    out = feed_stream(ident, np.zeros((2, 3)))
    assert ident.calls == [("step", 0.0), ("step", 0.0), ("end",)]
    np.testing.assert_array_equal(out.prior_ids, [-1, 0])
    empty = _Scripted([])
    out = feed_stream(empty, np.zeros((0, 3)))
    assert empty.calls == [] and out.ids.shape == (0,) and out.declared.shape == (0,)


def test_the_same_answers_as_the_hand_written_loop_on_a_real_identifier():
    s = switching_stream(d=26, seed=0, n_segments=8)
    episodes = np.arange(len(s.X)) // 300
    a, b = (SituationIdentifier(26, tau=8.0, min_support=40) for _ in range(2))
    out = feed_stream(a, s.X, episodes)
    ids, located = [], []
    for t, x in enumerate(s.X):
        if t and episodes[t] != episodes[t - 1]:
            b.end_run()
        r = b.step(x)
        ids.append(r.id)
        if r.changepoint:
            located.append(t - r.run_length + 1)
    b.end_run()
    np.testing.assert_array_equal(out.ids, ids)
    np.testing.assert_array_equal(out.located, located)
    assert len(a.library) == len(b.library) >= 2 and len(located) >= 3


@pytest.mark.parametrize(
    ("X", "episodes", "message"),
    [
        (np.zeros(4), None, r"X must be \[n, d\], got shape \(4,\)"),
        (np.array([[0.0], [np.nan], [np.inf]]), None, "non-finite rows, first at 1"),
        (np.zeros((3, 2)), np.zeros(2), "episodes has 2 entries for 3 rows"),
    ],
)
def test_bad_input_is_refused_before_anything_is_fed(X, episodes, message):
    ident = _Scripted([(0, False, 1)] * 3)
    with pytest.raises(ValueError, match=message):
        feed_stream(ident, X, episodes)
    assert ident.calls == []
