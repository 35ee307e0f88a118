"""GatesCost's optional terms (velocity, aim point beside the bars, gate bars, action range),
each pinned on a hand-made trajectory with the value worked out by hand."""

import math

import numpy as np
import pytest
import torch

from sa_agents.pets.costs import GatesCost, task_cost


def _traj(*positions, tilt=0.0):
    """States ``[1, H+1, 12]`` at the given positions (the first is the current state)."""
    s = torch.zeros(1, len(positions), 12, dtype=torch.float64)
    s[0, :, 9:12] = torch.tensor(positions, dtype=torch.float64)
    s[0, :, 3] = tilt
    return s


NO_ACTIONS = torch.zeros(1, 2, 4, dtype=torch.float64)
# one far gate; two steps of 0.1 s: 1 m along +y (across the line to the gate), then
# 1 m along +x (almost at it)
FAR = np.array([[5.0, 0.0, 1.0]])  # within out_of_range (8 m)
SIDEWAYS = _traj((0.0, 0.0, 1.0), (0.0, 1.0, 1.0), (1.0, 1.0, 1.0))
D1, D2 = math.sqrt(5**2 + 1), math.sqrt(4**2 + 1)  # distances to the gate after each step


def test_default_cost_is_the_distance_sum():
    c = GatesCost(FAR, dt=0.1)(SIDEWAYS, NO_ACTIONS)
    assert float(c) == pytest.approx(D1 + D2, rel=1e-6)


def test_lateral_velocity_term():
    # the line to the gate is taken from where each step ends. Step 1: v = (0, 10, 0) m/s,
    # the line (5, -1, 0): across it 10 sin(a) with cos(a) = -1/sqrt(26), i.e.
    # 50 / sqrt(26); step 2: v = (10, 0, 0), the line (4, -1, 0): 10 / sqrt(17)
    c = GatesCost(FAR, dt=0.1, lateral_weight=0.5)(SIDEWAYS, NO_ACTIONS)
    lateral = 50.0 / math.sqrt(26) + 10.0 / math.sqrt(17)
    assert float(c) == pytest.approx(D1 + D2 + 0.5 * lateral, rel=1e-6)


def test_speed_and_terminal_terms():
    # both steps at 10 m/s: 5 m/s over a 5 m/s limit, squared, weight 2, twice
    c = GatesCost(FAR, dt=0.1, speed_limit=5.0, speed_weight=2.0)(SIDEWAYS, NO_ACTIONS)
    assert float(c) == pytest.approx(D1 + D2 + 2 * 2 * 25.0, rel=1e-6)
    c = GatesCost(FAR, dt=0.1, terminal_weight=3.0)(SIDEWAYS, NO_ACTIONS)
    assert float(c) == pytest.approx(D1 + 4 * D2, rel=1e-6)


def test_slow_flight_pays_no_speed_term():
    c = GatesCost(FAR, dt=1.0, speed_limit=5.0, speed_weight=2.0)(SIDEWAYS, NO_ACTIONS)
    assert float(c) == pytest.approx(D1 + D2, rel=1e-6)  # 1 m/s


# two gates with the world's axes as their frames; gate 1 lies on gate 0's +x side
TWO = np.array([[0.0, 0.0, 1.0], [1.0, 2.0, 1.0]])
FRAMES = np.stack([np.eye(3), np.eye(3)])


def test_aim_point_beside_the_bars():
    # the drone starts on gate 1's -x side, so the last gate's aim point is (0.85, 2, 1);
    # gate 0's is on +x (where gate 1 is): (0.15, 0, 1)
    s = _traj((-1.0, -1.0, 1.0), (0.15, -1.0, 1.0), (0.15, 0.05, 1.0))
    after = math.sqrt(0.7**2 + 1.95**2)  # from (0.15, 0.05, 1) to (0.85, 2, 1)
    to_next = math.sqrt(5.0)  # path length from gate 0 to gate 1
    # step 1: 1 m before the aim point (not within reach); step 2: 0.158 m from the centre
    # and 0.05 m from the aim point: gate 0 is passed
    c = GatesCost(TWO, frames=FRAMES, aim_offset=0.15, aim_reach=0.07)(s, NO_ACTIONS)
    assert float(c) == pytest.approx(1.0 + to_next + after, rel=1e-6)
    # a tighter aim reach does not count the pass: still 0.05 m from gate 0's aim point
    c = GatesCost(TWO, frames=FRAMES, aim_offset=0.15, aim_reach=0.04)(s, NO_ACTIONS)
    assert float(c) == pytest.approx(1.0 + to_next + 0.05 + to_next, rel=1e-6)
    # without the aim point: distances to the centres
    c = GatesCost(TWO)(s, NO_ACTIONS)
    assert float(c) == pytest.approx(
        math.sqrt(1 + 0.15**2) + to_next + math.sqrt(0.85**2 + 1.95**2)
    )


def test_aim_point_side_of_the_last_gate_follows_the_drone():
    one, frame = TWO[1:], FRAMES[1:]
    s = _traj((2.0, 2.0, 1.0), (1.5, 2.0, 1.0), (1.5, 2.0, 1.0))  # on its +x side
    c = GatesCost(one, frames=frame, aim_offset=0.15)(s, NO_ACTIONS)
    assert float(c) == pytest.approx(2 * 0.35, rel=1e-6)


def test_gate_bars_are_obstacles():
    gate = np.array([[0.0, 0.0, 1.0]])
    passed = np.array([[5.0, 0.0, 1.0]])
    kw = {"frames": np.eye(3)[None], "bar_margin": 0.1, "bar_radius": 0.05, "bar_weight": 8.0}
    cost = GatesCost(gate, reach_distance=0.01, **kw)
    # 0.1 m off the gate's plane, level with a side bar (centre y = 0.225): 0.075 m from its
    # face (the bar is 0.05 m thick), inside the 0.1 m margin, outside the 0.05 m radius
    s = _traj((0.5, 0.225, 1.0), (0.1, 0.225, 1.0))
    expected = math.hypot(0.1, 0.225) + 8.0 * (1 - 0.075 / 0.1) ** 2
    assert float(cost(s, NO_ACTIONS[:, :1])) == pytest.approx(expected, rel=1e-5)
    # at the gate's centre (passed, nothing left), 0.2 m from every bar: no cost
    s = _traj((0.5, 0.0, 1.0), (0.0, 0.0, 1.0))
    assert float(cost(s, NO_ACTIONS[:, :1])) == pytest.approx(0.0, abs=1e-9)
    # 0.02 m from a passed gate's top bar (z = 1.2-1.25, 0.5 m wide): within the drone's
    # radius, a failure (100 per step)
    hit = _traj((5.5, 0.0, 1.3), (5.0, 0.2, 1.27))
    free = GatesCost(gate, reach_distance=0.01, **kw)(hit, NO_ACTIONS[:, :1])
    with_passed = GatesCost(
        gate, reach_distance=0.01, passed=passed, passed_frames=np.eye(3)[None], **kw
    )(hit, NO_ACTIONS[:, :1])
    d = math.sqrt(25 + 0.04 + 0.27**2)
    assert float(free) == pytest.approx(d, rel=1e-5)
    assert float(with_passed) == pytest.approx(d + 8.0 * (1 - 0.02 / 0.1) ** 2 + 100.0, rel=1e-5)


def test_action_range_term():
    a = torch.zeros(1, 2, 4, dtype=torch.float64)
    a[0, 0] = torch.tensor([0.0, 0.0, 0.0, 0.5])  # thrust 0.11 over
    a[0, 1] = torch.tensor([-5.0, 0.0, 0.0, 0.1])  # roll rate 1 under, thrust 0.09 under
    cost = GatesCost(FAR, dt=0.1, action_low=[-4, -4, -1, 0.19], action_high=[4, 4, 1, 0.39],
                     action_weight=10.0)  # fmt: skip
    assert float(cost(SIDEWAYS, a)) == pytest.approx(D1 + D2 + 10 * (0.11 + 1.09), rel=1e-6)


def test_options_need_the_frames():
    with pytest.raises(ValueError, match="frames"):
        GatesCost(TWO, aim_offset=0.1)
    with pytest.raises(ValueError, match="frames"):
        GatesCost(TWO, bar_margin=0.1)
    with pytest.raises(ValueError, match="frames for"):
        GatesCost(TWO, frames=FRAMES[:1], aim_offset=0.1)
    with pytest.raises(ValueError, match="dt"):
        GatesCost(TWO, dt=0.0)


def test_task_cost_reads_the_gate_poses_from_the_env():
    import gymnasium as gym

    import sa_envs  # noqa: F401

    env = gym.make("sa_envs/QuadX-GatesWind-E1-v0")
    try:
        _, info = env.reset(seed=3)
        u = env.unwrapped
        target = u.platform.task(u, info)
        assert target.frames.shape == (5, 3, 3) and target.passed is None
        for r in target.frames:
            np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
        # PyFlyt's course: each gate lies (nearly: its Euler angles add up, its rotations do
        # not commute) along the next gate's local y axis, in the gate's plane
        step = target.gates[1] - target.gates[0]
        assert abs(target.frames[1][:, 1] @ step) > 0.95 * np.linalg.norm(step)
        first = np.asarray(u.targets[0]).copy()
        u.targets, u.gates = u.targets[1:], u.gates[1:]  # as PyFlyt does when gate 0 is passed
        target = u.platform.task(u, info)
        assert target.frames.shape == (4, 3, 3) and target.passed_frames.shape == (1, 3, 3)
        np.testing.assert_allclose(target.passed[0], first, atol=1e-9)
        c = task_cost(env, info, aim_offset=0.13, bar_margin=0.1)
        assert c.obstacles[0].shape == (5, 3) and c.normals.shape == (4, 3)
        assert c.dt == pytest.approx(u.platform.control_dt)
        # the cpu preset's quadrotor cost (measured in results/pets-gates-E1/) builds on it
        from baselines.compare.presets import get_preset

        c = task_cost(env, info, **get_preset("cpu").cost_for("quadx"))
        assert (c.tilt_limit, c.lateral_weight, c.aim_offset) == (0.45, 1.0, 0.13)
        assert c.normals is not None and c.obstacles is not None
    finally:
        env.close()


def test_task_cost_without_gate_poses_refuses_the_geometric_terms():
    from sa_envs.quadx.platform import QUADX

    class _Env:  # a gates task without gate bodies (no frames)
        targets = [np.array([1.0, 0.0, 1.0])]
        goal_reach_distance = 0.2
        platform = QUADX

        @property
        def unwrapped(self):
            return self

    assert task_cost(_Env(), {}).normals is None
    for kw in ({"aim_offset": 0.1}, {"bar_margin": 0.1}):
        with pytest.raises(ValueError, match="frames"):
            task_cost(_Env(), {}, **kw)
