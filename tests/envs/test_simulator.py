"""The privileged simulator (sa_envs.core.simulator): exact rollouts, an undisturbed env, a
nominal world that differs only in the hidden condition."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import sa_envs  # noqa: F401
from sa_envs.core.simulator import simulator_of

IDS = ("sa_envs/UGV-Terrain-D3-v0", "sa_envs/QuadX-GatesWind-E3-v0", "sa_envs/ASV-LakeWaves-v0")


def _actions(env, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    sp = env.action_space
    return rng.uniform(sp.low, sp.high, size=(n, sp.shape[0])).astype(np.float32)


def _stream(env, actions, plan_at=(), bare_restore_at=()):
    """States after each action; at the steps in ``plan_at`` three random 6-step rollouts
    run first (one of them blind), at ``bare_restore_at`` a bare pybullet save/restore."""
    sim = simulator_of(env)
    out = []
    for k, a in enumerate(actions):
        if k in plan_at:
            seqs = np.stack([_actions(env, 6, seed=100 + k + i) for i in range(3)])
            sim.rollout(seqs)
            sim.rollout(seqs[:1], blind=True)
        if k in bare_restore_at:
            sid = sim.client.saveState()
            sim.client.restoreState(stateId=sid)
            sim.client.removeState(sid)
        out.append(env.step(a)[4]["state"])
    return np.array(out)


@pytest.mark.parametrize("env_id", IDS)
def test_rollout_is_the_envs_own_next_states(env_id):
    env = gym.make(env_id)
    env.reset(seed=3)
    for a in _actions(env, 4, seed=1):
        env.step(a)
    sim = simulator_of(env)
    acts = _actions(env, 5, seed=2)
    rolled = sim.rollout(acts[None].astype(np.float64))[0]
    np.testing.assert_array_equal(rolled[0], sim.state())
    after = np.array([env.step(a)[4]["state"] for a in acts])
    np.testing.assert_array_equal(rolled[1:], after)  # bit for bit, every step
    env.close()


@pytest.mark.parametrize("env_id", ["sa_envs/UGV-Terrain-D4-v0", "sa_envs/ASV-LakeWaves-v0"])
def test_planning_leaves_the_stream_bit_identical(env_id):
    env = gym.make(env_id)
    acts = _actions(env, 25)
    _, info = env.reset(seed=5)
    if env_id.startswith("sa_envs/UGV"):  # the blind rollouts change the wheels' friction
        assert (info["wheel_latents"] != simulator_of(env).nominal_condition).all()
    plain = _stream(env, acts)
    env.reset(seed=5)
    planned = _stream(env, acts, plan_at=(0, 3, 10, 11, 20))
    np.testing.assert_array_equal(planned, plain)
    env.close()


def test_quadrotor_planning_is_a_bare_restore():
    """On PyFlyt a restore refreshes pybullet's link frames (see the module docstring): the
    planned stream is the stream with a bare save / restore at the same steps, bit for bit,
    and it moves by little from the stream without any (1.6e-2 at most here, on the body
    rates, under random commands)."""
    env = gym.make("sa_envs/QuadX-GatesWind-E3-v0")
    acts = _actions(env, 25)
    at = (0, 3, 10, 11, 20)
    env.reset(seed=5)
    bare = _stream(env, acts, bare_restore_at=at)
    env.reset(seed=5)
    planned = _stream(env, acts, plan_at=at)
    np.testing.assert_array_equal(planned, bare)
    env.reset(seed=5)
    plain = _stream(env, acts)
    assert 0 < np.abs(planned - plain).max() < 5e-2
    env.close()


def test_snapshot_is_exact_after_a_long_detour():
    env = gym.make("sa_envs/UGV-Terrain-D3-v0")
    acts = _actions(env, 20)
    env.reset(seed=7)
    ref = [env.step(a)[4]["state"] for a in acts]
    env.reset(seed=7)
    sim = simulator_of(env)
    with sim.detour():
        for a in _actions(env, 10, seed=9):
            sim.step(np.array([1.0, 1.5]) * a / np.abs(a).max())
    np.testing.assert_array_equal([env.step(a)[4]["state"] for a in acts], ref)


@pytest.mark.parametrize(
    "env_id, nominal, other",
    [
        ("sa_envs/QuadX-GatesWind-E3-v0", {"condition": "nominal"}, {"condition": "thermal_3.0"}),
        ("sa_envs/ASV-LakeWaves-v0", {"sea_state": "calm"}, {"sea_state": "high_waves"}),
    ],
)
def test_blind_differs_only_in_the_condition(env_id, nominal, other):
    """Under the nominal condition the blind rollout is the true one, bit for bit; under
    another it is not; and the env keeps its own condition afterwards."""
    env = gym.make(env_id)
    acts = _actions(env, 8, seed=4)[None].astype(np.float64)
    for options, same in ((nominal, True), (other, False)):
        env.reset(seed=11, options=options)
        sim = simulator_of(env)
        before = env.unwrapped.active_condition if hasattr(env.unwrapped, "active_condition") \
            else env.unwrapped.schedule.active  # fmt: skip
        true, blind = sim.rollout(acts), sim.rollout(acts, blind=True)
        assert np.array_equal(true, blind) == same
        after = env.unwrapped.active_condition if hasattr(env.unwrapped, "active_condition") \
            else env.unwrapped.schedule.active  # fmt: skip
        assert after == before
    env.close()


def test_ugv_blind_puts_the_nominal_surface_under_every_wheel():
    env = gym.make("sa_envs/UGV-Terrain-D4-v0")
    env.reset(seed=2)
    u = env.unwrapped
    sim = simulator_of(env)
    counts = np.bincount(u.terrain.patches.ravel(), minlength=len(u.conditions))
    assert sim.nominal_condition == int(np.argmax(counts))
    friction = {c.params["friction"] for c in u.conditions}
    seen = []
    with sim.detour(), sim.nominal():
        for _ in range(3):
            sim.step(np.array([0.5, 0.0]))
            seen.append(u.sim.wheel_latents.copy())
            robot = u.sim.robot
            info = [u.sim.client.getDynamicsInfo(robot.body, j)[1] for j in robot.wheels]
            assert set(info) <= friction
            nominal_friction = u.conditions[sim.nominal_condition].params["friction"]
            np.testing.assert_allclose(info, nominal_friction)
    np.testing.assert_array_equal(seen, np.full((3, 4), sim.nominal_condition))
    assert u.sim.surface_override is None


def test_released_snapshot_is_refused():
    env = gym.make("sa_envs/UGV-Terrain-D1-v0")
    env.reset(seed=0)
    sim = simulator_of(env)
    snap = sim.snapshot()
    sim.release(snap)
    sim.release(snap)  # twice is fine
    with pytest.raises(ValueError, match="released"):
        sim.restore(snap)
    with pytest.raises(ValueError, match=r"\[B, H, a\]"):
        sim.rollout(np.zeros((3, 2)))


def test_before_reset_there_is_nothing_to_snapshot():
    env = gym.make("sa_envs/UGV-Terrain-D1-v0")
    with pytest.raises(RuntimeError, match="reset"):
        simulator_of(env).snapshot()
