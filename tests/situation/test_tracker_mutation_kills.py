"""SituationTracker and its helpers, pinned exactly (issue 14's surviving mutants of
``sa_agents/situation/tracker.py``): the "no situation" result, the action as the featurizer
sees it (clipped into the Box, float64), what reset clears, the fast path's checks and their
exact error messages. Fakes only: a recording featurizer and a recording identifier."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest

from sa_agents.situation import tracker as tracker_mod
from sa_agents.situation.config import PaperConfig
from sa_agents.situation.features import TransitionFeaturizer
from sa_agents.situation.identifier import SituationStep
from sa_agents.situation.tracker import SituationTracker, action_vector, no_situation
from sa_envs.core.state import StateLayout

#: a 3-entry state: a position (dropped), an angle (sin, cos), a velocity -> f(s) has 3 entries
LAYOUT = StateLayout(names=("p", "th", "v"), position=(0,), angles=(1,))
BOX = gym.spaces.Box(low=np.float32([-1.0, -2.0]), high=np.float32([1.0, 2.0]))


def exactly(message: str) -> str:
    """A ``match=`` pattern for the whole message, nothing before or after it."""
    return "^" + re.escape(message) + "$"


class FakeIdentifier:
    """The :class:`~sa_agents.situation.tracker.Identifier` protocol, recording every call."""

    def __init__(self, dim: int, symbol_dim: int = 2, end_run_value: int | None = None):
        self.dim = dim
        self._symbol_dim = symbol_dim
        self.end_run_value = end_run_value
        self.xs: list[np.ndarray] = []
        self.asked: list[int] = []
        self.end_runs = 0

    @property
    def symbol_dim(self) -> int:
        return self._symbol_dim

    def step(self, x):
        self.xs.append(np.array(x))
        n = len(self.xs)
        return SituationStep(
            id=n,
            symbol=np.full(self.symbol_dim, float(n)),
            distance=0.5,
            changepoint=False,
            changepoint_at=None,
            run_length=n,
            created=None,
        )

    def end_run(self):
        self.end_runs += 1
        return self.end_run_value

    def symbol_of(self, situation_id):
        self.asked.append(situation_id)
        if situation_id != -1:
            raise KeyError(situation_id)
        return list(range(2, 2 + self.symbol_dim))  # ints on purpose: the tracker casts


class WithResetStep(FakeIdentifier):
    """A fake with its own "no situation" result (as the dynamics identifier has)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.reset_steps: list[int | None] = []

    def reset_step(self, created=None):
        self.reset_steps.append(created)
        return SituationStep(
            id=-1,
            symbol=np.zeros(self.symbol_dim),
            distance=float("inf"),
            changepoint=False,
            changepoint_at=None,
            run_length=0,
            created=created,
            posterior=np.array([0.25, 0.75]),
            probability=0.5,
        )


class Recording:
    """A plain featurizer (not the fast path): records its inputs, returns ``[s_prev; a; s]``."""

    def __init__(self, dim: int | None = None):
        if dim is not None:
            self.dim = dim
        self.calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, s_prev, a, s):
        self.calls.append((s_prev, a, s))
        return np.concatenate([np.ravel(s_prev), np.ravel(a), np.ravel(s)]).astype(float)


def _plain_tracker(action_space=None, symbol_dim=2, **kw):
    rec = Recording(dim=5)  # the fake identifier takes any length
    ident = FakeIdentifier(5, symbol_dim=symbol_dim, **kw)
    return SituationTracker(rec, ident, action_space=action_space), rec, ident


# ------------------------------------------------------------------ no_situation()
def test_no_situation_function_has_exact_fields_and_a_float64_copy_of_the_symbol():
    """x_no_situation 4, 6, 17, 19 (22, float("INF"), is the same number)."""
    sym = np.array([1, 2])
    r = no_situation(sym, 7)
    assert r.id == -1 and r.created == 7 and r.run_length == 0
    assert r.changepoint is False and r.changepoint_at is None
    assert r.distance == float("inf")
    assert r.symbol.dtype == np.float64 and r.symbol.tolist() == [1.0, 2.0]
    assert no_situation(np.zeros(1, dtype=np.float32)).symbol.dtype == np.float64
    assert no_situation(sym).created is None
    assert r.posterior.shape == (0,) and r.probability == 0.0


# ------------------------------------------------------------------ action_vector()
def test_action_vector_of_a_discrete_or_unknown_space_is_a_float64_1_vector():
    """x_action_vector 5, 7, 9."""
    for space in (gym.spaces.Discrete(5), None):
        a = action_vector(3, space)
        assert a.shape == (1,) and a.dtype == np.float64 and a.tolist() == [3.0]
    a = action_vector(np.array([[1], [2]]), None)
    assert a.shape == (2,) and a.dtype == np.float64 and a.tolist() == [1.0, 2.0]
    np.testing.assert_array_equal(action_vector([3.0, -5.0], BOX), [1.0, -2.0])


def test_discrete_action_reaches_the_featurizer_as_a_float64_1_vector():
    """xǁSituationTrackerǁ__init__ 5 (the space is kept), action_vector 5, 7, 9 via step."""
    space = gym.spaces.Discrete(4)
    rec = Recording(dim=3)
    t = SituationTracker(rec, FakeIdentifier(3), action_space=space)
    assert t.action_space is space
    t.reset([0.0])
    t.step(np.int64(2), [1.0])
    a = rec.calls[0][1]
    assert a.shape == (1,) and a.dtype == np.float64 and a.tolist() == [2.0]


# ------------------------------------------------------------------ the Box action
def test_box_action_is_clipped_exactly_at_and_beyond_the_bounds_as_float64():
    """_BoxAction.__call__ 10, 12 (a float32 action stays float64), __init__ 5 (space kept)."""
    rec = Recording(dim=5)
    t = SituationTracker(rec, FakeIdentifier(5), action_space=BOX)
    assert t.action_space is BOX
    t.reset([0.0])
    cases = [
        ([-1.0, 2.0], [-1.0, 2.0]),  # exactly at the bounds
        ([-1.0001, 2.5], [-1.0, 2.0]),  # just beyond
        ([3.0, -4.0], [1.0, -2.0]),  # far beyond, the other side
        (np.array([0.25, -0.5], dtype=np.float32), [0.25, -0.5]),  # inside, float32
        ([0, 1], [0.0, 1.0]),  # ints
    ]
    for action, want in cases:
        t.step(action, [0.0])
        got = rec.calls[-1][1]
        assert got.dtype == np.float64 and got.shape == (2,)
        assert got.tolist() == want


def test_box_action_of_another_shape_with_the_right_size_is_flattened():
    """_BoxAction.__call__ 8 ((2, 1) would broadcast against the bounds), __init__ 6, 11
    (a 2x2 box's bounds flattened)."""
    rec = Recording(dim=5)
    t = SituationTracker(rec, FakeIdentifier(5), action_space=BOX)
    t.reset([0.0])
    t.step(np.array([[3.0], [-0.5]]), [0.0])
    assert rec.calls[-1][1].shape == (2,) and rec.calls[-1][1].tolist() == [1.0, -0.5]

    box22 = gym.spaces.Box(low=np.array([[-1, -2], [-3, -4]]), high=np.array([[1, 2], [3, 4]]))
    rec = Recording(dim=7)
    t = SituationTracker(rec, FakeIdentifier(7), action_space=box22)
    t.reset([0.0])
    t.step(np.array([[5.0, -5.0], [0.5, 9.0]]), [0.0])
    got = rec.calls[-1][1]
    assert got.shape == (4,) and got.dtype == np.float64
    assert got.tolist() == [1.0, -2.0, 0.5, 4.0]


def test_box_action_errors_are_the_envs_exact_errors():
    """_BoxAction.__call__ 1 (a scalar on a 1-element box is an error), 17 (a wrong length
    is an error, a 1-element one would broadcast)."""
    box1 = gym.spaces.Box(low=-1.0, high=1.0, shape=(1,))
    t1 = SituationTracker(Recording(dim=3), FakeIdentifier(3), action_space=box1)
    t1.reset([0.0])
    with pytest.raises(ValueError, match=exactly("action must have shape (1,), got ()")):
        t1.step(0.5, [0.0])
    t1.step([0.5], [0.0])  # the 1-vector is fine

    t, rec, _ = _plain_tracker(action_space=BOX)
    t.reset([0.0])
    with pytest.raises(ValueError, match=exactly("action must have shape (2,), got ()")):
        t.step(0.5, [0.0])
    with pytest.raises(ValueError, match=exactly("action must have shape (2,), got (3,)")):
        t.step([0.5, 0.5, 0.5], [0.0])
    with pytest.raises(ValueError, match=exactly("action must have shape (2,), got (1,)")):
        t.step([5.0], [0.0])
    msg = "action must be finite (no NaN or inf), got [nan, 0.0]"
    with pytest.raises(ValueError, match=exactly(msg)):
        t.step([np.nan, 0.0], [0.0])
    msg = "action must be finite (no NaN or inf), got [inf]"
    with pytest.raises(ValueError, match=exactly(msg)):
        t1.step([np.inf], [0.0])
    assert rec.calls == []  # nothing reached the featurizer


def test_valid_box_actions_take_the_precomputed_path(monkeypatch):
    """The per-step set-up of checked_action is skipped for a valid Box action (it is only
    called to raise its error): xǁSituationTrackerǁ__init__ 50, 51, step 19,
    _BoxAction.__call__ 1, 2, 9, 17, _BoxAction.__init__ 2."""
    calls = []
    real = tracker_mod.checked_action

    def counting(action, space, *args):
        calls.append(action)
        return real(action, space, *args)

    monkeypatch.setattr(tracker_mod, "checked_action", counting)
    t, rec, _ = _plain_tracker(action_space=BOX)
    t.reset([0.0])
    for action in ([0.5, 3.0], np.array([-2.0, 0.0]), [[1.0], [1.0]]):
        t.step(action, [0.0])
    assert calls == []
    assert [c[1].tolist() for c in rec.calls] == [[0.5, 2.0], [-1.0, 0.0], [1.0, 1.0]]
    with pytest.raises(ValueError):
        t.step([1.0, np.nan], [0.0])
    assert len(calls) == 1


# ------------------------------------------------------------------ __init__
@pytest.mark.parametrize("dim", [0, -1, True, False])
def test_dim_that_is_not_a_positive_integer_is_rejected_by_name(dim):
    """xǁSituationTrackerǁ__init__ 16 (True / False are not sizes; 0 not one either)."""
    with pytest.raises(ValueError, match=exactly(f"dim must be a positive integer, got {dim!r}")):
        SituationTracker(Recording(), config=PaperConfig(), dim=dim)


def test_a_tracker_takes_an_identifier_or_a_config_exactly():
    """Neither (nothing to identify with) nor both (the config would be ignored)."""
    msg = "give a tracker an identifier or a config to build one, not both"
    with pytest.raises(TypeError, match=exactly(msg)):
        SituationTracker(Recording(dim=5))
    with pytest.raises(TypeError, match=exactly(msg)):
        SituationTracker(Recording(dim=5), FakeIdentifier(5), config=PaperConfig())


def test_dim_one_is_accepted():
    """xǁSituationTrackerǁ__init__ 18, 19: the smallest size."""
    t = SituationTracker(Recording(), config=PaperConfig(), dim=1)
    assert t.dim == 1 and t.identifier.dim == 1


def test_current_after_construction_is_the_identifiers_no_situation():
    """xǁSituationTrackerǁ__init__ 54, 55, _none_symbol 9 (the none id is -1; 4 and 6, the
    cast, is done again by no_situation)."""
    ident = FakeIdentifier(5, symbol_dim=3)
    t = SituationTracker(Recording(dim=5), ident)
    c = t.current
    assert isinstance(c, SituationStep)
    assert c.id == -1 and c.run_length == 0 and c.created is None
    assert c.symbol.dtype == np.float64 and c.symbol.tolist() == [2.0, 3.0, 4.0]
    assert ident.asked == [-1]
    # before the identifier exists: zeros of the promised symbol size
    onehot = PaperConfig(symbol="onehot", symbol_kwargs={"max_situations": 3})
    t = SituationTracker(Recording(), config=onehot)
    assert t.identifier is None
    assert t.current.symbol.dtype == np.float64 and t.current.symbol.tolist() == [0.0] * 3
    assert t.current.id == -1 and t.current.distance == float("inf")


# ------------------------------------------------------------------ no_situation method
def test_no_situation_method_uses_the_identifiers_reset_step_and_passes_created():
    """xǁSituationTrackerǁno_situation 1, 2, 7, 8, 10."""
    ident = WithResetStep(5)
    t = SituationTracker(Recording(dim=5), ident)
    r = t.no_situation(4)
    assert ident.reset_steps == [4]
    assert r.created == 4 and r.posterior.tolist() == [0.25, 0.75] and r.probability == 0.5
    assert t.no_situation().created is None and ident.reset_steps == [4, None]


def test_no_situation_method_without_reset_step_keeps_created():
    """xǁSituationTrackerǁno_situation 12, 14."""
    t = SituationTracker(Recording(dim=5), FakeIdentifier(5))
    r = t.no_situation(5)
    assert r.created == 5 and r.id == -1 and r.symbol.tolist() == [2.0, 3.0]
    assert t.no_situation().created is None


# ------------------------------------------------------------------ reset
def test_reset_ends_the_run_and_reports_what_it_created():
    """xǁSituationTrackerǁreset 1, 2, 15."""
    t, _, ident = _plain_tracker(end_run_value=3)
    r = t.reset([0.0])
    assert ident.end_runs == 1 and r.created == 3 and t.current is r and r.id == -1
    ident = WithResetStep(5, end_run_value=6)
    t = SituationTracker(Recording(dim=5), ident)
    assert t.reset().created == 6 and ident.reset_steps == [6]
    # no identifier yet: nothing to end
    t = SituationTracker(Recording(), config=PaperConfig())
    assert t.reset().created is None


def test_reset_without_a_state_clears_the_previous_state():
    """xǁSituationTrackerǁreset 6, step 11 (the exact message)."""
    t, rec, _ = _plain_tracker()
    t.reset([1.0])
    t.step([0.0, 0.0], [2.0])
    assert t.prev_state.tolist() == [2.0]
    t.reset()
    assert t.prev_state is None
    msg = "call reset(state) before step(), or pass prev_state"
    with pytest.raises(RuntimeError, match=exactly(msg)):
        t.step([0.0, 0.0], [3.0])
    assert len(rec.calls) == 1


def test_reset_state_is_kept_as_a_float64_copy():
    """xǁSituationTrackerǁreset 10, 12."""
    t, rec, _ = _plain_tracker()
    state = np.array([4])
    t.reset(state)
    assert t.prev_state.dtype == np.float64 and t.prev_state.tolist() == [4.0]
    state[0] = 9
    t.step([0.0, 0.0], [5])
    s_prev = rec.calls[0][0]
    assert s_prev.dtype == np.float64 and s_prev.tolist() == [4.0]


# ------------------------------------------------------------------ step, plain featurizer
def test_step_gives_the_featurizer_float64_states():
    """xǁSituationTrackerǁstep 6, 8 (prev_state), 15, 17 (state)."""
    t, rec, ident = _plain_tracker()
    t.reset()
    r = t.step([0, 1], [7], prev_state=[6])
    s_prev, a, s = rec.calls[0]
    assert s_prev.dtype == np.float64 and s_prev.tolist() == [6.0]
    assert s.dtype == np.float64 and s.tolist() == [7.0]
    assert a.tolist() == [0.0, 1.0]
    assert t.prev_state.dtype == np.float64 and t.prev_state.tolist() == [7.0]
    assert t.current is r and r.id == 1
    np.testing.assert_array_equal(ident.xs[0], [6.0, 0.0, 1.0, 7.0])


# ------------------------------------------------------------------ _build_identifier
@pytest.mark.parametrize(
    ("out", "shape"), [(np.zeros((2, 3)), (2, 3)), (np.zeros(0), (0,)), (np.float64(1.0), ())]
)
def test_featurizer_output_that_is_not_a_nonempty_vector_is_rejected(out, shape):
    """xǁSituationTrackerǁ_build_identifier 3, 8."""
    t = SituationTracker(lambda s_prev, a, s: out, config=PaperConfig())
    t.reset([0.0])
    msg = f"the featurizer must return a 1-D vector, got shape {shape}"
    with pytest.raises(ValueError, match=exactly(msg)):
        t.step([0.0], [0.0])
    assert t.identifier is None


def test_one_entry_featurizer_output_builds_a_one_dim_identifier():
    """xǁSituationTrackerǁ_build_identifier 6, 7: the smallest vector."""
    t = SituationTracker(lambda s_prev, a, s: np.array([0.5]), config=PaperConfig())
    t.reset([0.0])
    r = t.step([0.0], [0.0])
    assert t.identifier.dim == 1 and t.dim == 1 and r.id == -1 and r.run_length == 1


class _BuildsAnotherSymbolSize(PaperConfig):
    """A config whose identifier breaks ``symbol_dim()``'s promise (1 entry, builds 5)."""

    def build(self, dim, *, training=True, metadata=None):
        return FakeIdentifier(dim, 5)


def test_identifier_built_with_another_symbol_size_is_an_exact_error():
    """xǁSituationTrackerǁ_build_identifier 14, 15, 16 (the config's symbol_dim() promise
    broken)."""
    t = SituationTracker(
        lambda s_prev, a, s: np.array([0.5, 1.0]), config=_BuildsAnotherSymbolSize()
    )
    assert t.symbol_dim == 1
    t.reset([0.0])
    msg = "symbol size changed when the identifier was built"
    with pytest.raises(RuntimeError, match=exactly(msg)):
        t.step([0.0], [0.0])


# ------------------------------------------------------------------ step, fast featurizer
def _fast(action_space=None, featurizer=None):
    feat = featurizer or TransitionFeaturizer(LAYOUT, 2)
    ident = FakeIdentifier(feat.dim)
    return SituationTracker(feat, ident, action_space=action_space), feat, ident


def test_fast_path_with_an_explicit_prev_state_uses_its_features():
    """xǁSituationTrackerǁstep 30, 31: a given prev_state is featurized, not the last state."""
    t, feat, ident = _fast()
    ref = TransitionFeaturizer(LAYOUT, 2)
    s0, s1, s2, s3, s4 = (np.array([0.0, 0.1 * k, float(k)]) for k in range(5))
    a = np.array([0.5, -0.5])
    t.reset(s0)
    t.step(a, s1)
    t.step(a, s3, prev_state=s2)
    t.step(a, s4)
    np.testing.assert_array_equal(ident.xs[0], ref(s0, a, s1))
    np.testing.assert_array_equal(ident.xs[1], ref(s2, a, s3))
    np.testing.assert_array_equal(ident.xs[2], ref(s3, a, s4))


def test_fast_path_featurizes_each_state_once():
    """xǁSituationTrackerǁstep 28, 29, 31: the previous state's features are reused."""
    t, feat, ident = _fast()
    seen = []
    real = feat.state_features

    def counting(s):
        seen.append(np.array(s))
        return real(s)

    feat.state_features = counting  # an instance attribute: still a TransitionFeaturizer
    ref = TransitionFeaturizer(LAYOUT, 2)
    states = [np.array([1.0, 0.3 * k, -float(k)]) for k in range(4)]
    t.reset(states[0])
    for k in range(1, 4):
        t.step([0.25, 0.75], states[k])
        np.testing.assert_array_equal(ident.xs[-1], ref(states[k - 1], [0.25, 0.75], states[k]))
    assert len(seen) == 1 and seen[0].tolist() == states[0].tolist()
    t.reset(states[3])  # reset forgets the features too
    t.step([0.0, 0.0], states[1])
    assert len(seen) == 2
    np.testing.assert_array_equal(ident.xs[-1], ref(states[3], [0.0, 0.0], states[1]))


@pytest.mark.parametrize("state", [np.zeros(2), np.zeros(4)])
def test_fast_path_rejects_a_state_of_the_wrong_shape(state):
    """xǁSituationTrackerǁstep 36."""
    t, _, ident = _fast()
    t.reset(np.zeros(3))
    msg = f"state must have shape (3,), got {state.shape}"
    with pytest.raises(ValueError, match=exactly(msg)):
        t.step([0.0, 0.0], state)
    bad = np.array([0.0, np.nan, 1.0])
    with pytest.raises(ValueError, match=exactly(f"state has non-finite entries: {bad}")):
        t.step([0.0, 0.0], bad)
    assert ident.xs == []


def test_fast_path_without_a_box_checks_the_action_by_name():
    """xǁSituationTrackerǁstep 40, 43, 44, 46, 47, 48, 49."""
    t, _, ident = _fast()
    t.reset(np.zeros(3))
    with pytest.raises(ValueError, match=exactly("action has non-finite entries (NaN or inf)")):
        t.step([np.nan, 0.0], np.zeros(3))
    with pytest.raises(ValueError, match=exactly("action must have length 2, got 3")):
        t.step([0.0, 0.0, 0.0], np.zeros(3))
    with pytest.raises(ValueError, match=exactly("action must have length 2, got 1")):
        t.step(0.0, np.zeros(3))
    assert ident.xs == []
    t.step([[3.0], [-4.0]], np.ones(3))  # no box: not clipped, flattened
    np.testing.assert_array_equal(ident.xs[0][3:5], [3.0, -4.0])


def test_fast_path_with_a_box_of_another_size_than_the_featurizers():
    """xǁSituationTrackerǁstep 51, 52."""
    box3 = gym.spaces.Box(low=-1.0, high=1.0, shape=(3,))
    t, _, ident = _fast(action_space=box3)
    t.reset(np.zeros(3))
    with pytest.raises(ValueError, match=exactly("action must have length 2, got 3")):
        t.step([0.0, 5.0, 0.0], np.zeros(3))
    assert ident.xs == []
    t, _, ident = _fast(action_space=BOX)
    t.reset(np.zeros(3))
    t.step([3.0, -4.0], np.ones(3))
    np.testing.assert_array_equal(ident.xs[0][3:5], [1.0, -2.0])
