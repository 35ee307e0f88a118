"""Exact behaviour of ``TransitionFeaturizer`` (issue 14: mutants that survived the suite).

A small layout keeps every value hand-computable: state ``[x, th, v, y, phi]`` with positions
``x, y`` and angles ``th, phi``, so ``f(s) = [sin th, cos th, v, sin phi, cos phi]`` and, with
a 2-D action, ``x_t = [f(s_prev); a; f(s)]`` has 5 + 2 + 5 = 12 entries.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from sa_agents.situation.features import TransitionFeaturizer
from sa_envs.core.state import StateLayout

LAYOUT = StateLayout(names=("x", "th", "v", "y", "phi"), position=(0, 3), angles=(1, 4))
NAMES = ("sin_th", "cos_th", "v", "sin_phi", "cos_phi")
S_PREV = np.array([10.0, 0.3, 1.5, -4.0, -1.2])
S_NOW = np.array([11.0, 0.5, 2.5, -3.0, 2.0])


def _f(s: np.ndarray) -> list[float]:
    return [math.sin(s[1]), math.cos(s[1]), s[2], math.sin(s[4]), math.cos(s[4])]


def _feat(action_dim: int = 2) -> TransitionFeaturizer:
    return TransitionFeaturizer(LAYOUT, action_dim)


def test_layout_of_the_small_featurizer():
    feat = _feat()
    assert feat.state_feature_names == NAMES
    assert (feat.state_feature_dim, feat.input_dim, feat.dim) == (5, 7, 12)


def test_call_flattens_a_row_shaped_action_to_the_hand_computed_vector():
    """A (1, 2) action (a batch of one, as policies return) is flattened, not rejected.
    Kills ``TransitionFeaturizer.__call__`` 8 (``reshape(None)`` keeps the 2-D shape)."""
    x = _feat()(S_PREV, np.array([[0.25, -0.75]]), S_NOW)
    expected = [*_f(S_PREV), 0.25, -0.75, *_f(S_NOW)]
    assert x.dtype == np.float64 and x.shape == (12,)
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-15)


def test_call_accepts_a_scalar_action_for_a_one_dimensional_action_space():
    """A 0-d action with ``action_dim`` 1 becomes a length-1 vector (also kills 8)."""
    x = _feat(1)(S_PREV, np.float64(0.4), S_NOW)
    np.testing.assert_allclose(x, [*_f(S_PREV), 0.4, *_f(S_NOW)], rtol=0, atol=1e-15)
    x_int = _feat(1)(S_PREV, 3, S_NOW)
    assert x_int.dtype == np.float64 and x_int[5] == 3.0


def test_call_rejects_a_complex_action_instead_of_dropping_its_imaginary_part():
    """The action is cast to float64 first: a complex action raises ``TypeError`` rather than
    losing its imaginary part silently (with only a ``ComplexWarning``).
    Kills ``TransitionFeaturizer.__call__`` 10, 12 (``dtype=None`` / no dtype)."""
    with pytest.raises(TypeError, match="complex"):
        _feat()(S_PREV, [0.5 + 1.0j, 0.25], S_NOW)


def test_call_rejects_a_wrong_length_action_with_the_exact_message():
    with pytest.raises(ValueError, match=re.escape("action must have length 2, got 3")):
        _feat()(S_PREV, [0.1, 0.2, 0.3], S_NOW)


def test_dynamics_selection_defaults_to_every_state_feature():
    """No targets: every regressor column and all of ``f(s_t)``.
    Kills ``TransitionFeaturizer.dynamics_selection`` 2 (``tuple(None)`` raises)."""
    feat = _feat()
    assert feat.dynamics_selection() == list(range(12))
    assert feat.dynamics_selection(None) == list(range(12))
    assert feat.dynamics_selection(["cos_phi", "v"]) == [0, 1, 2, 3, 4, 5, 6, 11, 9]


def test_dynamics_selection_unknown_target_message():
    """Kills ``TransitionFeaturizer.dynamics_selection`` 11 (message None) and 12
    (``list(None)`` raises TypeError instead of the KeyError)."""
    with pytest.raises(KeyError) as err:
        _feat().dynamics_selection(("v", "q"))
    assert err.value.args == (
        "targets ['v', 'q'] not all in the state features "
        "('sin_th', 'cos_th', 'v', 'sin_phi', 'cos_phi')",
    )


def test_previous_columns_default_to_every_state_feature():
    """Kills ``TransitionFeaturizer.previous_columns`` 2 (``tuple(None)`` raises)."""
    feat = _feat()
    assert feat.previous_columns() == [0, 1, 2, 3, 4]
    assert feat.previous_columns(None) == [0, 1, 2, 3, 4]
    assert feat.previous_columns(("cos_phi", "sin_th")) == [4, 0]
    assert [feat.names[c] for c in feat.previous_columns()] == [f"{n}_prev" for n in NAMES]
