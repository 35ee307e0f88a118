"""The cascaded gates controller: its loops on known states, PyFlyt's sign conventions
checked against the env, and a pinned calm flight."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import sa_envs  # noqa: F401
from baselines.compare.presets import get_preset
from baselines.methods import METHODS, build_method
from baselines.pid import (
    CascadeGains,
    GateController,
    PIDMethod,
    attitude_for,
    gate_frames,
    rates_for,
    rotation,
)

E1 = "sa_envs/QuadX-GatesWind-E1-v0"
CALM = {"initial_condition": "nominal", "switch_interval": (1_000_000, 1_000_001)}
GAINS = CascadeGains()


def hover_state(**entries: float) -> np.ndarray:
    """A 12-D QuadX state (layout wx wy wz roll pitch yaw vx vy vz x y z) at 1 m."""
    names = ("wx", "wy", "wz", "roll", "pitch", "yaw", "vx", "vy", "vz", "x", "y", "z")
    s = np.zeros(12)
    s[11] = 1.0
    for k, v in entries.items():
        s[names.index(k)] = v
    return s


# ------------------------------------------------------------------ loops on known states
def test_attitude_for_hover_and_directions():
    roll, pitch, thrust = attitude_for(np.zeros(3), 0.0, GAINS)
    assert (roll, pitch) == (0.0, 0.0) and thrust == pytest.approx(GAINS.hover_thrust)
    roll, pitch, _ = attitude_for(np.array([1.0, 0.0, 0.0]), 0.0, GAINS)  # forward: +pitch
    assert pitch == pytest.approx(math.atan(1.0 / 9.81)) and roll == pytest.approx(0.0)
    roll, pitch, _ = attitude_for(np.array([0.0, 1.0, 0.0]), 0.0, GAINS)  # +y: -roll
    assert roll < 0 and pitch == pytest.approx(0.0)
    roll, pitch, _ = attitude_for(np.array([0.0, 1.0, 0.0]), math.pi / 2, GAINS)  # heading +y
    assert pitch > 0 and roll == pytest.approx(0.0, abs=1e-12)


def test_attitude_for_thrust_is_quadratic_and_tilt_limited():
    _, _, thrust = attitude_for(np.array([0.0, 0.0, 9.81]), 0.0, GAINS)  # twice the weight
    assert thrust == pytest.approx(GAINS.hover_thrust * math.sqrt(2.0))
    roll, pitch, thrust = attitude_for(np.array([100.0, -100.0, 0.0]), 0.3, GAINS)
    assert math.hypot(roll, pitch) <= GAINS.max_tilt * 1.05
    assert thrust <= GAINS.thrust_max
    # the thrust axis of the returned attitude points along the (limited) request
    axis = rotation(roll, pitch, 0.3)[:, 2]
    assert axis[0] > 0 and axis[1] < 0 and axis[2] > 0


def test_rates_for_signs_and_limits():
    p, q, r = rates_for(hover_state(), 0.1, -0.2, 0.3, GAINS)
    assert p == pytest.approx(GAINS.k_att * 0.1) and q == pytest.approx(-GAINS.k_att * 0.2)
    assert r == pytest.approx(GAINS.k_yaw * 0.3)
    damped = rates_for(hover_state(wx=2.0), 0.0, 0.0, 0.0, GAINS)
    assert damped[0] == pytest.approx(-GAINS.k_damp * 2.0)
    assert np.all(np.abs(rates_for(hover_state(), 3.0, -3.0, 0.0, GAINS)) <= GAINS.max_rate)
    # yaw error wraps: 350 deg away is 10 deg the other way
    assert rates_for(hover_state(yaw=3.1), 0.0, 0.0, -3.1, GAINS)[2] > 0


def test_controller_flies_at_a_centre_without_frames():
    ctl = GateController(dt=0.025)
    v = ctl.velocity_setpoint(np.zeros(3), np.array([10.0, 0.0, 0.0]), None, 1)
    np.testing.assert_allclose(v, [GAINS.speed_max, 0.0, 0.0])
    v = ctl.velocity_setpoint(np.zeros(3), np.array([0.0, 0.1, 0.0]), None, 1)
    np.testing.assert_allclose(v, [0.0, GAINS.speed_min, 0.0])  # speed floor near the gate
    a = ctl.command(hover_state(), np.array([[5.0, 0.0, 1.0]]))
    assert a[1] > 0 and a.shape == (4,)  # pitch up to fly +x


def test_controller_follows_the_gate_line_on_the_next_gates_side():
    ctl = GateController(dt=0.025)
    frame = np.eye(3)  # gate plane = local y-z; the course runs along local y
    gate, nxt = np.zeros(3), np.array([-1.0, 3.0, 0.0])  # next gate on the -x side
    v = ctl.velocity_setpoint(np.array([0.0, -3.0, 0.0]), gate, frame, 2, next_gate=nxt)
    assert ctl._side == (2, -1.0)
    assert v[1] == pytest.approx(GAINS.speed_max)  # along the line, toward the gate
    assert v[0] == pytest.approx(-GAINS.k_cross * GAINS.gate_offset)  # off the plane, -x
    # misaligned close to the bars: it stops advancing until aligned
    v = ctl.velocity_setpoint(np.array([0.3, -0.45, 0.0]), gate, frame, 2, next_gate=nxt)
    assert 0 < v[1] <= 0.1 + 1e-12


def test_controller_clears_a_passed_gate_before_turning():
    ctl = GateController(dt=0.025)
    frames = np.stack([np.eye(3), np.eye(3)])
    gates = np.array([[0.0, 0.0, 1.0], [-2.0, 2.0, 1.0]])
    ctl.command(hover_state(y=-1.0, x=-0.16), gates, frames)  # approaching gate 0
    # gate 0 just passed (the env drops it): still on its line, moving +y, slowly
    v = ctl.velocity_setpoint(np.array([-0.16, 0.1, 1.0]), gates[0], frames[0], 2, 1.0)
    assert v[1] == pytest.approx(GAINS.speed_min)
    ctl.command(hover_state(y=0.1, x=-0.16), gates[1:], frames[1:])
    assert ctl._last[0] == 2  # the passed gate is still the one followed


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"state": np.zeros(11)}, "12-D state"),
        ({"state": np.full(12, np.nan)}, "12-D state"),
        ({"gates": np.zeros((0, 3))}, "no gate"),
        ({"frames": np.stack([np.eye(3)] * 2)}, "frames"),
    ],
)
def test_controller_rejects_bad_input(bad, match):
    args = {"state": hover_state(), "gates": np.array([[1.0, 0.0, 1.0]]), "frames": None}
    args.update(bad)
    with pytest.raises(ValueError, match=match):
        GateController().command(**args)


def test_gains_validate():
    with pytest.raises(ValueError, match="speed_min"):
        CascadeGains(speed_min=3.0, speed_max=2.0)
    with pytest.raises(ValueError, match="max_tilt"):
        CascadeGains(max_tilt=2.0)
    with pytest.raises(ValueError, match="k_pos"):
        CascadeGains(k_pos=float("nan"))
    with pytest.raises(ValueError, match="dt"):
        GateController(dt=0.0)


# --------------------------------------------------------------- against the env itself
@pytest.fixture(scope="module")
def calm_env():
    env = gym.make(E1, **CALM)
    yield env
    env.close()


def _hold(env, seed: int, action_fn, steps: int) -> np.ndarray:
    _, info = env.reset(seed=seed)
    for _ in range(steps):
        _, _, _, _, info = env.step(np.asarray(action_fn(info["state"]), dtype=np.float32))
    return info["state"]


def test_pyflyt_sign_conventions(calm_env):
    """+p / +q / +r raise roll / pitch / yaw; +pitch flies +x, +roll flies -y (world)."""
    for axis in range(3):
        rate = np.zeros(3)
        rate[axis] = 1.0
        s = _hold(calm_env, 0, lambda s, r=rate: np.r_[r, 0.31], 8)
        assert s[3 + axis] > 0.15 and np.all(np.abs(np.delete(s[3:6], axis)) < 0.02)
    for axis, world, sign in ((4, 9, +1.0), (3, 10, -1.0)):  # pitch -> x, roll -> y

        def tilt(s, axis=axis):
            target = np.zeros(3)
            target[axis - 3] = 0.2
            return np.r_[4.0 * (target - s[3:6]) - 0.2 * s[0:3], 0.33]

        s = _hold(calm_env, 0, tilt, 30)
        assert sign * s[world] > 0.2


def test_gate_frames_match_the_course(calm_env):
    """PyFlyt's course: the line from a gate to the next runs along the next gate's local y
    axis, in its plane (so a straight line to a centre meets a side bar)."""
    calm_env.reset(seed=200_000)
    frames = gate_frames(calm_env)
    gates = np.asarray(calm_env.unwrapped.targets)
    assert frames.shape == (5, 3, 3)
    np.testing.assert_allclose(frames[0].T @ frames[0], np.eye(3), atol=1e-9)
    for k in range(1, 5):
        step = frames[k].T @ (gates[k] - gates[k - 1])
        assert abs(step[1]) > 0.9 * np.linalg.norm(step)


def test_flies_calm_e1_through_four_gates(calm_env):
    """Pinned: seed 200000 (the harness's first test seed) passes 4 gates in calm air,
    without a crash. Stopped at the 4th gate: the env raises ``IndexError`` when the last
    gate is passed (it colours a next gate that does not exist)."""
    method = PIDMethod(calm_env)
    obs, info = calm_env.reset(seed=200_000)
    method.start_episode(False)
    for _ in range(400):
        obs, _, term, trunc, info = calm_env.step(method.act(obs, info).astype(np.float32))
        if term or trunc or info["targets_reached"] >= 4:
            break
    assert info["targets_reached"] >= 4 and not info["crashed"]


def test_registered_as_a_method(calm_env):
    assert METHODS["PID"].family == "model-free"
    m = build_method("PID", calm_env, E1, 0, get_preset("smoke"))
    assert isinstance(m, PIDMethod) and m.trains_by == "timesteps"
    assert m.fit_timesteps(100) == [] and m.transitions == 0 and m.env is calm_env
