"""The worlds: D1-D4 noise and difficulty order, and the Inspection World's waypoint-3 trap."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from ugv_probe import pursuit_action

import sa_envs  # noqa: F401  (registers the IDs)
from sa_envs.ugv.surfaces import TERRAIN_CLASSES
from sa_envs.ugv.worlds import (
    DIFFICULTY_PARAMS,
    INSPECTION_WAYPOINTS,
    MESA_CENTER,
    TRACK,
    build_world,
)

WP = INSPECTION_WAYPOINTS


def test_difficulty_worlds_use_the_papers_noise_parameters():
    got = {
        k: (p.scale, p.octaves, p.persistence, p.lacunarity) for k, p in DIFFICULTY_PARAMS.items()
    }
    assert got == {
        "D1": (50, 4, 0.4, 1.5),
        "D2": (45, 4, 0.43, 1.6),
        "D3": (50, 5, 0.6, 7),
        "D4": (45, 7, 0.65, 9),
    }


def test_difficulty_worlds_get_steeper_and_rougher():
    p90 = [np.percentile(build_world(d).slopes, 90) for d in ("D1", "D2", "D3", "D4")]
    assert np.all(np.diff(p90) > 1.5)
    # roughness: how much the height changes from one 0.25 m cell to the next, beyond the slope
    rough = [np.abs(np.diff(build_world(d).heights, 2, axis=1)).mean() for d in ("D1", "D4")]
    assert rough[1] > 3 * rough[0]


def test_terrain_seed_redraws_the_world():
    a, b = build_world("D1", 0), build_world("D1", 1)
    assert not np.array_equal(a.heights, b.heights)
    assert not np.array_equal(a.patches, b.patches)
    env = gym.make("sa_envs/UGV-Terrain-D1-v0", terrain_seed=1)
    assert env.unwrapped.terrain is b
    env.close()


def test_worlds_are_cached_and_read_only():
    t = build_world("D2")
    assert build_world("D2") is t
    with pytest.raises(ValueError):
        t.heights[0, 0] = 1.0


def test_every_world_has_several_surface_classes():
    for name in ("InspectionWorld", "D1", "D2", "D3", "D4"):
        counts = np.bincount(build_world(name).patches.ravel(), minlength=len(TERRAIN_CLASSES))
        assert (counts > 0).sum() >= 4, name


def test_inspection_world_relief_and_slopes():
    t = build_world("InspectionWorld")
    s = t.slopes
    assert 8.5 <= np.ptp(t.heights) <= 11.5
    assert 6.0 <= np.median(s) <= 8.0
    assert 15.5 <= np.percentile(s, 90) <= 19.5


def test_inspection_world_waypoint_3_sits_above_a_steep_slippery_bank():
    t = build_world("InspectionWorld")
    below = [WP[2] + f * (WP[1] - WP[2]) for f in np.linspace(0.25, 0.65, 9)]
    assert np.mean([t.slope_at(p) for p in below]) > 20.0
    leaves = TERRAIN_CLASSES.id_of("wet_leaves")
    assert all(t.patch_at(p) == leaves for p in [WP[2], *below])
    assert TERRAIN_CLASSES[leaves].params["friction"] < np.tan(np.radians(20.0))
    assert t.height_at(WP[2]) - t.height_at(WP[1]) > 3.0


def pursue(env, path, max_steps, options=None, reach=0.8):
    """Pursue the points of ``path`` in turn; returns the last info and closest approach to WP3."""
    _, info = env.reset(seed=0, options=options)
    k, closest = 0, np.inf
    for _ in range(max_steps):
        s = info["state"]
        while k < len(path) - 1 and np.linalg.norm(path[k] - s[:2]) < reach:
            k += 1
        _, _, term, trunc, info = env.step(pursuit_action(s, path[k]))
        closest = min(closest, float(np.linalg.norm(info["state"][:2] - WP[2])))
        if term or trunc:
            break
    return info, closest


@pytest.fixture(scope="module")
def inspection():
    env = gym.make("sa_envs/UGV-InspectionWorld-v0")
    yield env
    env.close()


def test_driving_straight_at_waypoint_3_slips(inspection):
    heading = np.arctan2(*(WP[2] - WP[1])[::-1])
    info, closest = pursue(inspection, [WP[2]], 600, {"start": [*WP[1], heading]})
    assert closest > 4.0  # 60 s of trying never gets near it
    assert not info["flipped"]


def test_the_mission_can_be_completed_by_going_round(inspection):
    """Up the concrete track on the mesa's east side, then along the rim to waypoint 3."""
    route = [WP[0], *TRACK, WP[2], MESA_CENTER + [4.0, 4.0], WP[3], WP[4]]
    info, _ = pursue(inspection, route, 3000)
    assert info["success"] and info["waypoints_reached"] == len(WP)
    assert not info["timeout"] and not info["flipped"]


def test_waypoint_rewards_are_sparse(inspection):
    _, info = inspection.reset(seed=0)
    assert info["waypoints_reached"] == 0 and info["waypoint_index"] == 0
    np.testing.assert_allclose(info["goal"], WP[0])
    rewards = [inspection.step(np.zeros(2, np.float32))[1] for _ in range(5)]
    assert rewards == [0.0] * 5


def test_inspection_world_rejects_a_goal_option(inspection):
    with pytest.raises(ValueError, match="waypoint"):
        inspection.reset(seed=0, options={"goal": [0.0, 0.0]})


@pytest.mark.parametrize("world", ["D1", "D2", "D3", "D4"])
def test_patches_take_40_steps_to_cross_at_1_m_s(world):
    """Of the distance a straight drive covers, at least 85 % lies in runs of one surface of
    4 m or more (40 control steps at 1 m/s); the rest is corners and the staircase of a
    boundary met at a glancing angle."""
    from ugv_effects import patch_run_lengths

    runs = patch_run_lengths(build_world(world))
    assert len(runs) > 100
    assert runs[runs >= 4.0].sum() / runs.sum() >= 0.85
