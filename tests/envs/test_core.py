"""Shared env pieces: the switching schedule, action checking, goal geometry, state layout."""

import numpy as np
import pytest
from gymnasium import spaces

from sa_envs.core import GROUND_STATE_LAYOUT, ConditionSet, StateLayout, SwitchingSchedule
from sa_envs.core.control import checked_action, yaw_frame_offset
from sa_envs.core.latent import Condition


def test_schedule_switches_inside_interval_to_a_different_condition():
    sched = SwitchingSchedule(3, (4, 9))
    sched.reset(np.random.default_rng(0))
    prev, last_switch = sched.active, 0
    for t in range(1, 2000):
        active, switched = sched.step()
        if switched:
            assert active != prev and 4 <= t - last_switch <= 9
            last_switch = t
        else:
            assert active == prev
        prev = active
    a = SwitchingSchedule(3, (4, 9))
    b = SwitchingSchedule(3, (4, 9))
    a.reset(np.random.default_rng(7))
    b.reset(np.random.default_rng(7))
    assert [a.step() for _ in range(100)] == [b.step() for _ in range(100)]


def test_schedule_and_conditions_reject_bad_settings():
    with pytest.raises(ValueError, match="interval"):
        SwitchingSchedule(2, (5, 3))
    with pytest.raises(RuntimeError, match="reset"):
        SwitchingSchedule(2, (1, 2)).step()
    with pytest.raises(ValueError, match="unique"):
        ConditionSet([Condition("a"), Condition("a")])
    conds = ConditionSet([Condition("calm"), Condition("windy", {"u": 2.0})])
    assert conds.info(1) == {"latent": 1, "latent_name": "windy"}
    assert conds.id_of("calm") == 0
    with pytest.raises(TypeError):
        conds[1].params["u"] = 3.0  # parameters are read-only


def test_checked_action_clips_and_rejects():
    low, high = np.array([-1.0, -2.0], np.float32), np.array([1.0, 2.0], np.float32)
    box = spaces.Box(low, high)
    np.testing.assert_array_equal(checked_action([3.0, -5.0], box), [1.0, -2.0])
    with pytest.raises(ValueError, match="finite"):
        checked_action([np.nan, 0.0], box)
    with pytest.raises(ValueError, match="shape"):
        checked_action([0.0, 0.0, 0.0], box)
    with pytest.raises(ValueError, match="shape"):
        checked_action(0.5, box)


def test_yaw_frame_offset():
    s = np.zeros(12)
    s[:2], s[5] = [1.0, 1.0], np.pi / 2  # facing +y
    np.testing.assert_allclose(
        yaw_frame_offset(s, np.array([1.0, 3.0]), 0.5), [2.0, 0.0, 0.5], atol=1e-12
    )
    np.testing.assert_allclose(
        yaw_frame_offset(s, np.array([0.0, 1.0]), 0.0), [0.0, 1.0, 0.0], atol=1e-12
    )


def test_state_layout_validation():
    assert GROUND_STATE_LAYOUT.other == (6, 7, 8, 9, 10, 11)
    with pytest.raises(ValueError, match="both"):
        StateLayout(("a", "b"), position=(0,), angles=(0,))
    with pytest.raises(ValueError, match="out of range"):
        StateLayout(("a",), position=(3,), angles=())
    with pytest.raises(ValueError, match="shape"):
        GROUND_STATE_LAYOUT.check(np.zeros(5))
