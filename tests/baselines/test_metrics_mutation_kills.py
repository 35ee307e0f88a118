"""Exact behaviour of ``baselines.metrics`` that the mutation run found unpinned (issue 14).

Each test pins what a surviving mutant changed: the exact error text (it names the bad
argument and the shape it wanted), the shortest series each metric accepts, the boundary
where ``trajectory_metrics`` switches from a value to NaN, and integer input being read as
float64 (an integer pose log must not have its wrapped angle error truncated to 0).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from baselines.metrics import (
    control_inconsistency,
    orientation_jerk,
    orientation_vibration,
    path_length,
    position_jerk,
    success_rate,
    trajectory_metrics,
)
from sa_envs.core.state import GROUND_STATE_LAYOUT, StateLayout

NAN = float("nan")
GOOD3 = np.zeros((5, 3))
CI = control_inconsistency

ERRORS = [
    (position_jerk, (GOOD3, "x"), "dt must be a positive number, got 'x'"),
    (position_jerk, (GOOD3, None), "dt must be a positive number, got None"),
    (position_jerk, (GOOD3, 0.0), "dt must be a positive finite number, got 0.0"),
    (position_jerk, (GOOD3, float("inf")), "dt must be a positive finite number, got inf"),
    (position_jerk, (np.zeros((5, 2)), 0.1), "positions must have shape [T, 3], got (5, 2)"),
    (position_jerk, (np.zeros((3, 3)), 0.1), "positions needs at least 4 samples, got 3"),
    (
        orientation_vibration,
        (np.zeros((5, 4)), 0.1),
        "orientations must have shape [T, 3], got (5, 4)",
    ),
    (
        orientation_vibration,
        (np.zeros((1, 3)), 0.1),
        "orientations needs at least 2 samples, got 1",
    ),
    (orientation_jerk, (np.zeros((5, 4)), 0.1), "orientations must have shape [T, 3], got (5, 4)"),
    (orientation_jerk, (np.zeros((3, 3)), 0.1), "orientations needs at least 4 samples, got 3"),
    (path_length, (np.zeros((5, 4)),), "positions must have shape [T, 3], got (5, 4)"),
    (path_length, (np.zeros((0, 3)),), "positions needs at least 1 samples, got 0"),
    (path_length, ([[0.0, np.nan, 0.0]],), "positions has non-finite entries (NaN or inf)"),
    (
        CI,
        (np.zeros((3, 0)), np.zeros((3, 0))),
        "predicted_poses must have shape [T, k], got (3, 0)",
    ),
    (CI, ([[np.inf]], [[0.0]]), "predicted_poses has non-finite entries (NaN or inf)"),
    (CI, (np.zeros((3, 2)), np.zeros(3)), "reached_poses must have shape [T, k], got (3,)"),
    (CI, ([[0.0]], [[np.nan]]), "reached_poses has non-finite entries (NaN or inf)"),
    (
        CI,
        (np.zeros((3, 2)), np.zeros((4, 2))),
        "predicted (3, 2) and reached (4, 2) poses differ in shape",
    ),
    (CI, (np.zeros((3, 2)), np.zeros((3, 2)), (2,)), "angle_columns (2,) invalid for 2 columns"),
    (
        CI,
        (np.zeros((3, 2)), np.zeros((3, 2)), [1, 1]),
        "angle_columns (1, 1) invalid for 2 columns",
    ),
    (success_rate, ([],), "successes must be a non-empty 1-D sequence, got shape (0,)"),
    (success_rate, (np.array(True),), "successes must be a non-empty 1-D sequence, got shape ()"),
    (success_rate, ([2],), "successes must be booleans or 0/1"),
    (
        trajectory_metrics,
        (np.zeros((3, 5)), 0.1, True),
        "states must have shape [T, 12], got (3, 5)",
    ),
    (trajectory_metrics, (np.zeros((0, 12)), 0.1, True), "states needs at least 1 samples, got 0"),
]


@pytest.mark.parametrize(("fn", "args", "message"), ERRORS, ids=[m for _, _, m in ERRORS])
def test_each_rejection_names_the_argument_and_what_it_wanted(fn, args, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        fn(*args)


def test_a_layout_without_three_positions_is_rejected():
    names = tuple("abcdef")
    two_positions = StateLayout(names=names, position=(0, 1), angles=(2, 3, 4))
    two_angles = StateLayout(names=names, position=(0, 1, 2), angles=(3, 4))
    for layout in (two_positions, two_angles):
        with pytest.raises(ValueError, match="^layout must name 3 position and 3 angle entries$"):
            trajectory_metrics(np.zeros((4, 6)), 0.1, True, layout=layout)


def test_the_shortest_series_each_metric_accepts_gives_its_exact_value():
    # p = t^3 at t = 0..3 with dt = 0.5: the one third difference is 6, / 0.5^3 = 48
    cubic = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [8.0, 0.0, 0.0], [27.0, 0.0, 0.0]])
    assert position_jerk(cubic, 0.5) == 48.0
    # angles t^3 / 8 (no step reaches pi, so unwrap changes nothing): 0.75 / 0.5^3 = 6
    assert orientation_jerk(cubic[:, [1, 0, 2]] / 8.0, 0.5) == 6.0
    assert orientation_vibration([[0.0, 0.0, 0.0], [0.0, 0.3, 0.4]], 0.5) == 1.0
    assert path_length([[1.0, 2.0, 3.0]]) == 0.0
    assert path_length([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]]) == 5.0


def _states(n: int) -> np.ndarray:
    s = np.zeros((n, 12))
    s[:, 0] = np.arange(n) ** 3  # x = t^3
    s[:, 5] = 0.25 * np.arange(n)  # yaw at 0.25 rad per step
    return s


def test_trajectory_metrics_switches_to_values_at_exactly_two_and_four_steps():
    one = trajectory_metrics(_states(1), 1.0, False)
    assert np.isnan(one["position_jerk"]) and np.isnan(one["orientation_jerk"])
    assert np.isnan(one["orientation_vibration"])
    assert (one["path_length"], one["steps"], one["success"]) == (0.0, 1, False)

    two = trajectory_metrics(_states(2), 1.0, True)
    assert np.isnan(two["position_jerk"]) and np.isnan(two["orientation_jerk"])
    assert (two["orientation_vibration"], two["path_length"], two["steps"]) == (0.25, 1.0, 2)

    four = trajectory_metrics(_states(4), 1.0, True)
    assert four == {
        "position_jerk": 6.0,
        "orientation_vibration": 0.25,
        "orientation_jerk": 0.0,
        "path_length": 27.0,
        "steps": 4,
        "success": True,
    }
    assert GROUND_STATE_LAYOUT.position == (0, 1, 2) and GROUND_STATE_LAYOUT.angles == (3, 4, 5)


def test_integer_poses_are_read_as_float_so_a_wrapped_angle_error_is_not_truncated():
    # one column, which is also the angle column 0: error 6 rad wraps to 6 - 2 pi
    got = control_inconsistency(np.array([[3]]), np.array([[-3]]), angle_columns=(0,))
    assert got == pytest.approx((6.0 - 2.0 * np.pi) ** 2, rel=1e-12)
    assert control_inconsistency(np.array([[3, 1]]), np.array([[-3, 0]])) == 18.5
