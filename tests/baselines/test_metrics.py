"""Metrics against independent references (closed forms, hand-built trajectories)."""

from __future__ import annotations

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
from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT

DT = 0.05


def test_success_rate():
    assert success_rate([True, False, True, True]) == 0.75
    assert success_rate(np.array([0, 0])) == 0.0
    assert success_rate(x for x in (1, 1)) == 1.0


@pytest.mark.parametrize("bad", [[], [0.5], [[1, 0]], [np.nan], [2]])
def test_success_rate_rejects(bad):
    with pytest.raises(ValueError):
        success_rate(bad)


def test_cubic_has_jerk_six_c():
    c = np.array([0.3, -1.2, 2.0])
    t = np.arange(50) * DT
    p = np.outer(t**3, c)
    # d^3/dt^3 (c t^3) = 6c exactly, and the third difference of a cubic is exact too
    assert position_jerk(p, DT) == pytest.approx(6 * np.linalg.norm(c), rel=1e-6)


def test_straight_line_and_parabola_jerk_zero():
    t = np.arange(40)[:, None] * DT
    line = np.hstack([2 * t + 1, -t, 0 * t])
    assert position_jerk(line, DT) == pytest.approx(0.0, abs=1e-6)
    parabola = np.hstack([t**2, 3 * t, 0 * t])
    assert position_jerk(parabola, DT) == pytest.approx(0.0, abs=1e-6)
    assert path_length(line) == pytest.approx(np.sqrt(5) * 39 * DT)


def test_jerk_is_mean_of_norms_of_third_difference():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(20, 3))
    ref = (
        np.mean([np.linalg.norm(p[i + 3] - 3 * p[i + 2] + 3 * p[i + 1] - p[i]) for i in range(17)])
        / DT**3
    )
    assert position_jerk(p, DT) == pytest.approx(ref)


def test_yaw_spinning_through_pi():
    rate = 2.5  # rad/s, several turns through +-pi
    t = np.arange(400) * DT
    yaw = (rate * t + np.pi) % (2 * np.pi) - np.pi  # wrapped, as the envs report it
    assert np.sum(np.abs(np.diff(yaw)) > np.pi) >= 5  # it does cross +-pi
    q = np.column_stack([np.zeros_like(t), np.zeros_like(t), yaw])
    assert orientation_vibration(q, DT) == pytest.approx(rate, rel=1e-9)
    assert orientation_jerk(q, DT) == pytest.approx(0.0, abs=1e-6)
    # without unwrapping the crossing would be a 2 pi / dt^3 spike
    naive = np.linalg.norm(np.diff(q, n=3, axis=0), axis=1).mean() / DT**3
    assert naive > 1e3


def test_vibration_of_roll_oscillation():
    # roll = A sin(w t): mean |rate| -> A w * 2/pi over whole periods
    a, w = 0.1, 2 * np.pi
    t = np.arange(0, 10, 0.001)
    q = np.column_stack([a * np.sin(w * t), 0 * t, 0 * t])
    assert orientation_vibration(q, 0.001) == pytest.approx(a * w * 2 / np.pi, rel=1e-3)
    # third derivative A w^3 cos: mean |.| = A w^3 * 2/pi
    assert orientation_jerk(q, 0.001) == pytest.approx(a * w**3 * 2 / np.pi, rel=1e-2)


def test_control_inconsistency():
    rng = np.random.default_rng(1)
    poses = rng.normal(size=(30, 3))
    assert control_inconsistency(poses, poses.copy()) == 0.0
    assert control_inconsistency(poses + 0.2, poses) == pytest.approx(0.04)
    # angle errors wrapped: 3.1 vs -3.1 is 2 pi - 6.2 apart, not 6.2
    p = np.array([[0.0, 3.1]])
    r = np.array([[0.0, -3.1]])
    assert control_inconsistency(p, r, angle_columns=(1,)) == pytest.approx(
        (2 * np.pi - 6.2) ** 2 / 2
    )
    assert control_inconsistency(p, r) == pytest.approx(6.2**2 / 2)


@pytest.mark.parametrize(
    "fn, arg",
    [
        (position_jerk, np.zeros((10, 2))),  # wrong width
        (position_jerk, np.zeros(10)),  # 1-D
        (position_jerk, np.zeros((3, 3))),  # too short for a third difference
        (orientation_vibration, np.full((5, 3), np.nan)),
        (orientation_jerk, np.array([[0, 0, np.inf]] * 5)),
    ],
)
def test_bad_series_raise(fn, arg):
    with pytest.raises(ValueError):
        fn(arg, DT)


@pytest.mark.parametrize("dt", [0.0, -1.0, np.nan, "x"])
def test_bad_dt_raises(dt):
    with pytest.raises(ValueError):
        position_jerk(np.zeros((5, 3)), dt)


def test_control_inconsistency_rejects():
    with pytest.raises(ValueError):
        control_inconsistency(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError):
        control_inconsistency(np.zeros((4, 3)), np.full((4, 3), np.nan))
    with pytest.raises(ValueError):
        control_inconsistency(np.zeros((4, 3)), np.zeros((4, 3)), angle_columns=(3,))


def test_trajectory_metrics_uses_layout():
    t = np.arange(60) * DT
    states = np.zeros((60, 12))
    states[:, 0] = 0.5 * t**3  # x
    states[:, 5] = (1.5 * t + np.pi) % (2 * np.pi) - np.pi  # yaw
    m = trajectory_metrics(states, DT, success=True)
    assert m["position_jerk"] == pytest.approx(3.0, rel=1e-6)
    assert m["orientation_vibration"] == pytest.approx(1.5)
    assert m["orientation_jerk"] == pytest.approx(0.0, abs=1e-6)
    assert m["path_length"] == pytest.approx(0.5 * t[-1] ** 3)
    assert m["steps"] == 60 and m["success"] is True
    # the same motion in the quadrotor's order gives the same numbers
    q = np.zeros_like(states)
    q[:, list(QUADX_STATE_LAYOUT.position)] = states[:, list(GROUND_STATE_LAYOUT.position)]
    q[:, list(QUADX_STATE_LAYOUT.angles)] = states[:, list(GROUND_STATE_LAYOUT.angles)]
    mq = trajectory_metrics(q, DT, success=True, layout=QUADX_STATE_LAYOUT)
    assert mq == pytest.approx(m)


def test_trajectory_metrics_short_episode_gives_nan():
    m = trajectory_metrics(np.zeros((2, 12)), DT, success=False)
    assert np.isnan(m["position_jerk"]) and np.isnan(m["orientation_jerk"])
    assert m["orientation_vibration"] == 0.0 and m["steps"] == 2
    with pytest.raises(ValueError):
        trajectory_metrics(np.zeros((10, 11)), DT, success=False)
