"""Physics sanity of the Jackal on synthetic terrain: friction, slopes, tipping."""

from __future__ import annotations

import numpy as np
import pytest
from ugv_effects import maneuver_effect, plane
from ugv_probe import drive

from sa_envs.core.state import UGV_STATE_LAYOUT
from sa_envs.ugv.robot import (
    NO_LOAD_WHEEL_SPEED,
    STALL_TORQUE,
    TRACK,
    WHEEL_RADIUS,
    WHEELBASE,
    motor_torque_limit,
    wheel_targets,
)
from sa_envs.ugv.sim import UGVSim
from sa_envs.ugv.surfaces import TERRAIN_CLASSES
from sa_envs.ugv.terrain import Terrain


def slip(moved: np.ndarray, rim: float) -> float:
    return 1.0 - moved[0] / rim


def test_low_friction_patch_moves_less_and_slips_more():
    # same command on a 10 deg climb: wet leaves (mu 0.25) against concrete (mu 0.9)
    grip_moved, grip_rim, grip = drive(plane(10, "concrete"))
    slick_moved, slick_rim, slick = drive(plane(10, "wet_leaves"))
    grip.close(), slick.close()
    assert grip_moved[0] > 1.7  # ~1 m/s for 2 s, minus the start
    assert slick_moved[0] < 0.75 * grip_moved[0]
    assert slip(slick_moved, slick_rim) > slip(grip_moved, grip_rim) + 0.2


def test_friction_matters_even_on_flat_ground():
    grip_moved, grip_rim, grip = drive(plane(0, "concrete"))
    slick_moved, slick_rim, slick = drive(plane(0, "wet_leaves"))
    grip.close(), slick.close()
    assert slick_moved[0] < grip_moved[0] - 0.05  # traction-limited acceleration
    assert slip(slick_moved, slick_rim) > slip(grip_moved, grip_rim)


def test_steep_slope_slows_the_robot():
    flat, _, a = drive(plane(0, "grass"))
    steep, _, b = drive(plane(25, "grass"))
    a.close(), b.close()
    assert steep[0] < 0.5 * flat[0]


def test_beyond_traction_the_robot_slides_back():
    moved, _, sim = drive(plane(30, "grass"))  # tan(30 deg) = 0.58 > grass's 0.45
    sim.close()
    assert moved[0] < 0.0


# beyond the tipping angle (~55 deg) the robot slides (tan > mu) and rolls over at some
# point of the slide: at 60 deg on mu 0.9 it is still sliding upright (51 deg) after 3 s
@pytest.mark.parametrize("slope, tips", [(40, False), (65, True)])
def test_tipping_on_a_side_slope_is_detected(slope, tips):
    # facing +x on a slope rising along +y: the slope acts across the track
    _, _, sim = drive(plane(slope, "concrete", along_y=True), v=0.0, seconds=3.0)
    assert sim.flipped() is tips
    sim.close()


def test_surface_is_applied_per_wheel():
    # left half concrete, right half wet leaves: each wheel gets the friction under it
    t = plane(0, "concrete")
    patches = t.patches.copy()
    patches[: patches.shape[0] // 2] = TERRAIN_CLASSES.id_of("wet_leaves")  # y < 0
    sim = UGVSim(Terrain(t.heights, patches, t.cell))
    sim.reset(np.zeros(2), 0.0)
    sim.step(0.0, 0.0)
    names = [TERRAIN_CLASSES[i].name for i in sim.wheel_latents]
    assert names == ["concrete", "wet_leaves", "concrete", "wet_leaves"]  # FL, FR, RL, RR
    frictions = [sim.client.getDynamicsInfo(sim.robot.body, j)[1] for j in sim.robot.wheels]
    assert frictions == pytest.approx([0.9, 0.25, 0.9, 0.25])
    sim.close()


# ------------------------------------------------ motors, proprioception, surfaces
MASS, G = 17.0, 9.81
WHEEL_LOAD = MASS * G / 4  # N, flat ground


def test_motor_line_and_speed_limit():
    w0 = NO_LOAD_WHEEL_SPEED
    assert w0 == pytest.approx(2.0 / 0.098)
    lim = motor_torque_limit(np.array([0.0, w0 / 2, w0 / 2, -w0 / 2, 1.5 * w0]),
                             np.array([5.0, w0, 1.0, -w0, 2 * w0]))  # fmt: skip
    # from rest: stall; driving at half the no-load speed: half; braking: stall; beyond: 0
    np.testing.assert_allclose(lim, [STALL_TORQUE, STALL_TORQUE / 2, STALL_TORQUE,
                                     STALL_TORQUE / 2, 0.0])  # fmt: skip
    assert np.abs(wheel_targets(5.0, 0.0)).max() == pytest.approx(w0)  # clipped to no-load


def test_state_reports_encoder_speeds_and_torques():
    sim = UGVSim(plane(0, "concrete"))
    sim.reset(np.zeros(2), 0.0)
    motors = UGV_STATE_LAYOUT.indices(*UGV_STATE_LAYOUT.names[12:])
    rows = []
    for _ in range(40):
        sim.step(0.5, 0.0)
        s = sim.state()
        assert s.shape == (UGV_STATE_LAYOUT.size,)
        np.testing.assert_array_equal(s[motors], [*sim.motors.wheel_speed, *sim.motors.effort])
        rows.append(s[motors])
    sim.close()
    wl, wr, tl, tr = np.mean(rows[10:], axis=0)
    np.testing.assert_allclose([wl, wr], 0.5 / WHEEL_RADIUS, rtol=0.01)  # 5.10 rad/s
    # rolling on concrete: C_rr N r per wheel, two wheels a side: 0.12 N m
    rolling = 2 * 0.015 * WHEEL_LOAD * WHEEL_RADIUS
    assert 0.0 < tl < 3 * rolling and 0.0 < tr < 3 * rolling


@pytest.mark.parametrize("surface", ["concrete", "gravel", "wet_leaves"])
def test_turn_on_the_spot_takes_the_coulomb_skid_torque(surface):
    """Turning on the spot in steady state, the yaw moments of the skid forces balance when
    each wheel skids at atan(a / b) off its rolling direction (a half wheelbase, b half
    track), so each motor pushes mu N r a / sqrt(a^2 + b^2), plus the rolling resistance
    C_rr N r: concrete 2.17, gravel 1.56, wet leaves 0.79 N m a wheel. The 15 % tolerance
    covers Bullet's stick-slip in the turn (yaw rate std ~0.5 rad/s)."""
    a, b = WHEELBASE / 2, TRACK / 2
    p = TERRAIN_CLASSES[TERRAIN_CLASSES.id_of(surface)].params
    per_wheel = (
        WHEEL_LOAD * WHEEL_RADIUS * (p["friction"] * a / np.hypot(a, b) + p["rolling_resistance"])
    )
    e = maneuver_effect(surface, 0.0, "turn on the spot")
    assert e.mean["effort"] == pytest.approx(2 * per_wheel, rel=0.15)


def test_turning_resistance_follows_friction():
    effort = {s: maneuver_effect(s, 0.0, "turn on the spot").mean["effort"]
              for s in TERRAIN_CLASSES.names}  # fmt: skip
    order = ["concrete", "gravel", "grass", "wet_leaves"]  # friction 0.9 > 0.6 > 0.45 > 0.25
    assert [effort[s] for s in order] == sorted(effort[s] for s in order)[::-1]
    assert effort["concrete"] > 3 * effort["wet_leaves"]


def test_slip_grows_as_friction_falls_uphill():
    slip = {s: maneuver_effect(s, 15.0, "straight 1.0").mean["slip"]
            for s in TERRAIN_CLASSES.names}  # fmt: skip
    assert slip["wet_leaves"] > 1.0  # tan(15 deg) = 0.27 > 0.25: slides back
    assert slip["wet_leaves"] > slip["mud"] > slip["grass"] > slip["concrete"]
    assert slip["gravel"] < slip["grass"]


def _climb(surface: str, v: float) -> tuple[float, float, float]:
    """(forward speed, wheel speed, torque per wheel) up 15 deg, steps 15-50."""
    sim = UGVSim(plane(15.0, surface))
    sim.reset(np.zeros(2), 0.0)
    rows = []
    for _ in range(50):
        sim.step(v, 0.0)
        rows.append([sim.state()[6], sim.motors.wheel_speed.mean(), sim.motors.effort.mean() / 2])
    sim.close()
    return tuple(np.mean(rows[15:], axis=0))


def test_mud_uphill_runs_into_the_torque_limit():
    """Up 15 deg at 1 m/s mud needs (sin 15 + 0.30 cos 15) m g r / 4 = 2.2 N m a wheel, more
    than the motor line leaves near 1 m/s (2.0 N m), so the wheels slow until the two meet;
    concrete needs 1.1 N m and keeps the commanded speed; at 0.5 m/s mud is within the line."""
    v, wheel, torque = _climb("mud", 1.0)
    assert torque == pytest.approx(STALL_TORQUE * (1 - wheel / NO_LOAD_WHEEL_SPEED), rel=0.05)
    assert wheel < 0.97 / WHEEL_RADIUS and v < 0.93
    v_c, wheel_c, torque_c = _climb("concrete", 1.0)
    assert v_c > 0.97 and torque_c < 0.7 * STALL_TORQUE * (1 - wheel_c / NO_LOAD_WHEEL_SPEED)
    _, wheel_slow, torque_slow = _climb("mud", 0.5)
    assert wheel_slow == pytest.approx(0.5 / WHEEL_RADIUS, rel=0.05)
    assert torque_slow < 0.8 * STALL_TORQUE * (1 - wheel_slow / NO_LOAD_WHEEL_SPEED)
