"""Inputs checked where they enter the envs: constructor arguments that used to fail deep
inside numpy or pybullet, and client start-up output."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import sa_envs  # noqa: F401  (registers the IDs)
from sa_envs.core.bullet import BulletSim, quiet_stdout


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True, None])
def test_ugv_rejects_a_bad_terrain_seed_at_construction(seed):
    """``terrain_seed=-1`` failed 14 frames deep in numpy."""
    with pytest.raises(ValueError, match="terrain_seed must be an integer >= 0"):
        gym.make("sa_envs/UGV-Terrain-D1-v0", terrain_seed=seed)


def test_ugv_accepts_numpy_integer_terrain_seed():
    env = gym.make("sa_envs/UGV-Terrain-D1-v0", terrain_seed=np.int64(3))
    env.close()


def test_bullet_client_creation_prints_nothing(capfd):
    capfd.readouterr()
    sim = BulletSim(0.01)
    sim.close()
    assert capfd.readouterr().out == ""


def test_quiet_stdout_restores_stdout_after_an_error(capfd):
    with pytest.raises(RuntimeError), quiet_stdout():
        print("hidden")
        raise RuntimeError
    print("shown")
    assert capfd.readouterr().out == "shown\n"
