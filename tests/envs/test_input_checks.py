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


# ------------------------------------------------------------- reset options and actions
@pytest.fixture(scope="module", params=sa_envs.ENV_IDS)
def any_env(request):
    """Every registered env, built once per ID (the checks below fail before any physics)."""
    env = gym.make(request.param)
    env.reset(seed=0)
    yield env
    env.close()


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ("string", r"reset options must be a dict \(or None\), got str 'string'"),
        ([("start", 1)], r"got list \[\('start', 1\)\]"),
        (3, "got int 3"),
        ({"bogus": 1, 2: 0}, r"unknown reset option\(s\) \['bogus', 2\]; accepted: \["),
    ],
)
def test_every_env_names_bad_reset_options(any_env, options, named):
    """A string gave a message about dict updates (QuadX) or was taken as key letters."""
    with pytest.raises(ValueError, match=named):
        any_env.reset(seed=0, options=options)


@pytest.mark.parametrize(
    ("action", "named"),
    [
        (None, r"action must have shape \(\d,\) \[.*\], got None$"),
        ("go", r"got str 'go'$"),
        (["a", "b"], r"got list \['a', 'b'\]$"),
        ({"thrust": 1.0}, r"got dict \{'thrust': 1.0\}$"),
        (0.5, r"got \(\)$"),  # a number: its shape, as for any wrong shape
        ([0.1] * 7, r"got \(7,\)$"),
    ],
)
def test_every_env_names_a_bad_action(any_env, action, named):
    """``None`` or a string used to say "got shape ()"."""
    with pytest.raises(ValueError, match=named):
        any_env.step(action)


QUADX_IDS = [e for e in sa_envs.ENV_IDS if "QuadX" in e]
ASV_IDS = [e for e in sa_envs.ENV_IDS if "ASV" in e]
_INDEX_CASES = [
    (1.5, "must be a name in .* or an integer index, got 1.5 \\(float\\)"),
    (True, "got True \\(bool\\)"),
    (np.float64(1.0), "got np.float64\\(1.0\\) \\(float64\\)|got 1.0 \\(float64\\)"),
    ("1", "unknown {what} '1'"),
    ("hurricane", "unknown {what} 'hurricane'"),
]


@pytest.mark.parametrize(("value", "named"), _INDEX_CASES)
@pytest.mark.parametrize(
    ("env_id", "key"), [(QUADX_IDS[0], "condition"), (ASV_IDS[0], "sea_state")]
)
def test_a_condition_index_is_an_integer_or_a_name(env_id, key, value, named):
    """QuadX took 1.5 and True as condition 1 (``int()``) and raised KeyError for an
    unknown name; the boat did the same with ``sea_state``."""
    env = gym.make(env_id)
    try:
        with pytest.raises(ValueError, match=named.format(what=key)):
            env.reset(seed=0, options={key: value})
        n = len(env.unwrapped.conditions)
        for index in (-1, n):
            with pytest.raises(ValueError, match=rf"{key} index {index} out of range \[0, {n}\)"):
                env.reset(seed=0, options={key: index})
        _, info = env.reset(seed=0, options={key: np.int64(n - 1)})  # numpy's are integers
        assert info["latent"] == n - 1
        name = env.unwrapped.conditions.names[1]
        _, info = env.reset(seed=0, options={key: name})
        assert info["latent"] == 1 and info["latent_name"] == name
    finally:
        env.close()


@pytest.mark.parametrize("value", [1.5, True, "hurricane", 3])
def test_quadx_initial_condition_is_checked_at_construction(value):
    from sa_envs.quadx.env import QuadXGatesWindEnv

    with pytest.raises(ValueError, match="condition"):
        QuadXGatesWindEnv("E1", initial_condition=value)
