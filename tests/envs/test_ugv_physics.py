"""Physics sanity of the Jackal on synthetic terrain: friction, slopes, tipping."""

from __future__ import annotations

import numpy as np
import pytest

from sa_envs.ugv.probe import drive, plane
from sa_envs.ugv.sim import UGVSim
from sa_envs.ugv.surfaces import TERRAIN_CLASSES
from sa_envs.ugv.terrain import Terrain


def slip(moved: np.ndarray, rim: float) -> float:
    return 1.0 - moved[0] / rim


def test_low_friction_patch_moves_less_and_slips_more():
    # same command on a 10 deg climb: wet leaves (mu 0.25) against concrete (mu 1.0)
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
    moved, _, sim = drive(plane(20, "mud"))  # tan(20 deg) = 0.36 > mud's 0.35
    sim.close()
    assert moved[0] < 0.0


@pytest.mark.parametrize("slope, tips", [(40, False), (60, True)])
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
    assert frictions == pytest.approx([1.0, 0.25, 1.0, 0.25])
    sim.close()
