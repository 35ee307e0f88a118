"""The quadrotor's hover thrust holds its altitude (0.31, the constant before, climbed)."""

from __future__ import annotations

import numpy as np
import pytest
from hover_thrust import calm_env, hover_drift  # benchmarks/ (pytest pythonpath)

from sa_envs.quadx.explorer import HOVER_THRUST

SEEDS = (0, 1, 2, 3)  # the seeds HOVER_THRUST was bisected on


@pytest.fixture(scope="module")
def env():
    e = calm_env("E1")
    yield e
    e.close()


def test_the_hover_thrust_holds_altitude_for_three_seconds(env):
    drifts = [hover_drift(env, HOVER_THRUST, s) for s in SEEDS]
    assert not any(d.ended for d in drifts)
    # on average over the motor noise: no climb, no sink (0.31 climbs 2.5 m in these 3 s,
    # 0.300 gains 0.06 m/s)
    assert abs(np.mean([d.dvz for d in drifts])) < 0.02
    assert abs(np.mean([d.dz for d in drifts])) < 0.1
    assert max(d.max_dev for d in drifts) < 0.4  # each seed, whatever its noise did


def test_a_thrust_off_by_one_percent_drifts_out_of_those_bounds(env):
    up = [hover_drift(env, HOVER_THRUST * 1.01, s) for s in SEEDS[:2]]
    assert np.mean([d.dz for d in up]) > 0.3
