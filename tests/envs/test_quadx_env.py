"""QuadX gates under switching wind: API contract, determinism, wind wiring, dynamics effects."""

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest
from PyFlyt.gym_envs.quadx_envs.quadx_gates_env import QuadXGatesEnv
from quadx_wind_effects import measure_scenario

import sa_envs
from sa_envs.core.state import QUADX_STATE_LAYOUT
from sa_envs.quadx.env import DEFAULT_DRAG_SCALE, GATE_URDF, QuadXGatesWindEnv
from sa_envs.quadx.explorer import HOVER_THRUST
from sa_envs.quadx.scenarios import SCENARIOS

IDS = [f"sa_envs/QuadX-GatesWind-{s}-v0" for s in ("E1", "E2", "E3")]
HOVER = np.array([0.0, 0.0, 0.0, HOVER_THRUST], dtype=np.float32)
RAW_DRAG = 0.5 * 1.225 * 3.0 * 4.0e-4  # PyFlyt cf2x.yaml: 0.5 * rho * Cd * A


@pytest.fixture
def make():
    envs = []

    def _make(scenario="E2", **kwargs):
        env = QuadXGatesWindEnv(scenario, **kwargs)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()


def test_ids_registered_and_spaces():
    assert all(i in sa_envs.ENV_IDS for i in IDS)
    for env_id in IDS:
        env = gym.make(env_id)
        try:
            assert env.observation_space.shape == (15,)
            assert env.observation_space.dtype == np.float32
            assert env.action_space.dtype == np.float32
            np.testing.assert_allclose(env.action_space.high, [np.pi, np.pi, np.pi, 0.8], rtol=1e-6)
            obs, info = env.reset(seed=1)
            assert obs.dtype == np.float32 and obs in env.observation_space
            assert env.unwrapped.state_layout is QUADX_STATE_LAYOUT
            for key in (
                "state",
                "latent",
                "latent_name",
                "env_complete",
                "collision",
                "out_of_bounds",
                "num_targets_reached",
            ):
                assert key in info
            assert info["state"].dtype == np.float64 and info["state"].shape == (12,)
            np.testing.assert_allclose(obs[:12], info["state"], rtol=1e-6, atol=1e-6)
            obs, reward, term, trunc, info = env.step(HOVER)
            assert isinstance(reward, float) and obs in env.observation_space
            assert info["latent_name"] == env.unwrapped.conditions[info["latent"]].name
        finally:
            env.close()
    assert os.path.isfile(GATE_URDF)


def test_gymnasium_and_sb3_check_env(make):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check(make("E3"))
        sb3_check(make("E3"))


def _rollout(env, seed, n, rng_seed=0):
    rng = np.random.default_rng(rng_seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    latents = [info["latent"]]
    for _ in range(n):
        a = env.action_space.low + rng.random(4) * (env.action_space.high - env.action_space.low)
        a[:3] *= 0.05
        a[3] = HOVER_THRUST + 0.05 * (a[3] / 0.8 - 0.5)
        obs, _, term, trunc, info = env.step(a.astype(np.float32))
        out.append(obs)
        latents.append(info["latent"])
        if term or trunc:
            break
    return np.array(out), latents, env.switch_steps


def test_seeded_determinism_including_schedule(make):
    a, b = make("E3"), make("E3")
    obs_a, lat_a, sw_a = _rollout(a, seed=7, n=120)
    obs_b, lat_b, sw_b = _rollout(b, seed=7, n=120)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert lat_a == lat_b and sw_a == sw_b and len(sw_a) >= 1
    # and again on the same env (a second reset with the same seed)
    obs_c, lat_c, _ = _rollout(a, seed=7, n=120)
    np.testing.assert_array_equal(obs_a, obs_c)
    assert lat_a == lat_c
    # a different seed gives a different episode
    obs_d, lat_d, sw_d = _rollout(b, seed=8, n=120)
    assert (len(obs_d) != len(obs_a)) or not np.array_equal(obs_d, obs_a) or sw_d != sw_a


@pytest.mark.parametrize("scenario", ["E1", "E2", "E3"])
def test_switches_inside_stated_intervals(make, scenario):
    low, high = SCENARIOS[scenario].interval
    env = make(scenario)
    segments = []
    for seed in range(4):
        _, info = env.reset(seed=seed)
        latents = [info["latent"]]
        done = False
        while not done:
            _, _, term, trunc, info = env.step(HOVER)
            latents.append(info["latent"])
            done = term or trunc
        # latents[t] (t >= 1) is the condition that acted during step t
        steps = latents[1:]
        changes = [t for t in range(1, len(steps)) if steps[t] != steps[t - 1]]
        assert changes == env.switch_steps[: len(changes)]
        bounds = [0, *changes]
        segments += [b - a for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        assert latents[0] == steps[0]  # reset reports the condition of the first step
        assert len(steps) - bounds[-1] <= high  # the unfinished last segment
        assert all(steps[t] != steps[t - 1] for t in changes)
        if len(segments) >= 8:
            break
    assert len(segments) >= 4
    assert all(low <= s <= high for s in segments), segments


def test_each_condition_changes_dynamics_measurably():
    for scenario in ("E1", "E2", "E3"):
        rows = measure_scenario(scenario, DEFAULT_DRAG_SCALE, seeds=range(2), steps=30)
        raw = measure_scenario(scenario, 1.0, seeds=range(1), steps=30)
        assert rows[0].delta_norm == 0.0
        for row, row_raw in zip(rows[1:], raw[1:], strict=True):
            assert row.delta_norm > 0.15, row
            assert row.separation > 0.75, row
            assert row.delta_norm > 3 * row_raw.delta_norm  # the drag scale amplifies it
        by_name = {r.condition: r.mean_acc - rows[0].mean_acc for r in rows}
        if scenario == "E1":
            assert by_name["thermal_3.0"][2] > 0.5
        if scenario == "E2":
            assert by_name["gradient_2.0@10m_from180"][1] > 0.1  # blows north (+y)
            d = by_name["gradient_5.0@5m_from45"]
            assert d[0] < -0.3 and d[1] < -0.3  # from the north-east, blows south-west
        if scenario == "E3":
            assert by_name["gradient_5.0@10m_from270"][0] > 0.15  # blows east
            assert by_name["gradient_5.0@3m_from90"][0] < -0.5  # blows west
            assert by_name["thermal_3.0"][2] > 0.5


def test_wind_registered_again_after_reset(make):
    env = make("E2", switch_interval=(1000, 1000))
    strong = env.conditions.id_of("gradient_5.0@5m_from45")
    for episode in range(3):
        _, info = env.reset(seed=None if episode else 3, options={"condition": strong})
        assert env.env.wind_field is env._wind
        # the wind already acts in the settle steps, then keeps pushing south-west
        assert info["state"][6] < 0 or info["state"][7] < 0
        for _ in range(10):
            _, _, _, _, info = env.step(HOVER)
        assert info["latent"] == strong
        assert np.hypot(info["state"][6], info["state"][7]) > 0.5, (episode, info["state"])
    _, info = env.reset(seed=3, options={"condition": "nominal"})
    for _ in range(10):
        _, _, _, _, info = env.step(HOVER)
    assert np.hypot(info["state"][6], info["state"][7]) < 1e-6  # calm air: no drift


def test_drag_scale(make):
    env = make("E1")
    env.reset(seed=0)
    assert env.env.drones[0].body.drag_consts[0, 0] == pytest.approx(DEFAULT_DRAG_SCALE * RAW_DRAG)
    env_raw = make("E1", drag_scale=1.0)
    env_raw.reset(seed=0)
    env_raw.reset(seed=1)  # scaled once per Aviary, never compounded
    assert env_raw.env.drones[0].body.drag_consts[0, 0] == pytest.approx(RAW_DRAG)
    with pytest.raises(ValueError):
        make("E1", drag_scale=-1.0)


def test_bad_input(make):
    env = make("E1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0, 0.3], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, dtype=np.float32))
    with pytest.raises(TypeError):
        QuadXGatesWindEnv("E1", wind_speed=3.0)
    with pytest.raises(TypeError):
        gym.make(IDS[0], not_a_kwarg=1)
    with pytest.raises(ValueError):
        QuadXGatesWindEnv("E9")
    with pytest.raises(ValueError):
        QuadXGatesWindEnv("E1", switch_interval=(5, 2))
    with pytest.raises(ValueError, match="unknown condition 'hurricane'"):
        env.reset(seed=0, options={"condition": "hurricane"})


def test_out_of_box_actions_are_clipped(make):
    a, b = make("E1"), make("E1")
    a.reset(seed=5)
    b.reset(seed=5)
    for _ in range(5):
        obs_a, *_ = a.step(np.array([10.0, -10.0, 0.0, 5.0], dtype=np.float32))
        obs_b, *_ = b.step(np.array([np.pi, -np.pi, 0.0, 0.8], dtype=np.float32))
    np.testing.assert_array_equal(obs_a, obs_b)


def test_two_envs_side_by_side(make):
    """Gate colouring goes through each env's own pybullet client, not the global one."""
    a = make("E1")
    a.reset(seed=0)
    b = make("E2")
    b.reset(seed=0)
    a.close()
    obs, info = b.reset(seed=1)
    for _ in range(3):
        obs, *_ = b.step(HOVER)
    assert np.all(np.isfinite(obs))


def test_rgb_array_render(make):
    env = make("E1", render_mode="rgb_array", render_resolution=(48, 64))
    env.reset(seed=0)
    env.step(HOVER)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8


class _PyFlytGates(QuadXGatesEnv):
    """PyFlyt's gates env as shipped (camera on), with the URDF path and gate colouring fixed."""

    def __init__(self):
        super().__init__(angle_representation="euler")
        self.gate_obj_dir = GATE_URDF

    def _colour_all(self, gate, rgba):
        for i in range(self.env.getNumJoints(gate)):
            self.env.changeVisualShape(gate, linkIndex=i, rgbaColor=rgba)

    def colour_dead_gate(self, gate):
        self._colour_all(gate, (1, 0, 0, 1))

    def colour_first_gate(self):
        self._colour_all(self.gates[0], (0, 1, 0, 1))

    def colour_other_gate(self):
        for gate in self.gates[1:]:
            self._colour_all(gate, (1, 1, 0, 1))


def test_calm_raw_drag_reproduces_pyflyt_gates_task(make):
    """Nominal wind at drag_scale=1 is PyFlyt's task: same states, gates, rewards, endings.

    Seed 12: on seed 11 PyFlyt ends the episode at step 1 with a false floor-gate "crash"
    (see ``test_no_false_crash_at_the_first_step``), which this env does not copy."""
    ours = make("E1", drag_scale=1.0, initial_condition="nominal", switch_interval=(1000, 1000))
    ref = _PyFlytGates()
    try:
        obs, _ = ours.reset(seed=12)
        ref_obs, _ = ref.reset(seed=12)
        np.testing.assert_allclose(np.asarray(ref.targets), np.asarray(ours.targets))
        rng = np.random.default_rng(0)
        for _ in range(60):
            a = np.array([*(rng.normal(size=3) * 0.3), 0.33 + 0.05 * rng.normal()])
            a32 = a.astype(np.float32)
            obs, r, term, trunc, info = ours.step(a32)
            ref_obs, ref_r, ref_term, ref_trunc, ref_info = ref.step(a32.astype(np.float64))
            np.testing.assert_allclose(obs[:12], ref_obs["attitude"][:12], rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(obs[12:], ref_obs["target_deltas"][0], rtol=1e-5, atol=1e-5)
            assert r == pytest.approx(ref_r) and (term, trunc) == (ref_term, ref_trunc)
            assert info["env_complete"] == ref_info["env_complete"]
            if term or trunc:
                break
    finally:
        ref.close()


def test_no_false_crash_at_the_first_step(make):
    """PyFlyt 0.29.0 counts a gate resting on the floor as a crash: 27 of 200 E3 seeds ended
    at step 1 with -100 while the drone hovered at z = 0.97. Only the drone's own contacts
    count here; a real crash (thrust cut, drone hits the floor) still does."""
    env = make("E3")
    hover = np.array([0.0, 0.0, 0.0, 0.3], dtype=np.float32)
    ended = []
    for seed in range(200):
        env.reset(seed=seed)
        _, r, term, _, info = env.step(hover)
        if term or info["collision"] or info["crashed"]:
            ended.append(seed)
    assert ended == []
    env.reset(seed=5)  # the reproduction: floor contact with gate body 3
    assert env.unwrapped.env.contact_array[env.unwrapped.env.planeId].any()
    assert not env.unwrapped.drone_contact()
    for t in range(100):  # noqa: B007  (t is read after the loop)
        _, r, term, _, info = env.step(np.zeros(4, dtype=np.float32))
        if term:
            break
    assert (term, info["collision"], info["crashed"], r) == (True, True, True, -100.0)
    assert info["state"][11] < 0.05 and t == 21  # fell from 1 m in 22 steps (seeded, E3 wind)


def test_unknown_reset_option_raises_naming_it(make):
    """PyFlyt ignored any option it did not know; a typo ("conditon") went unnoticed."""
    env = make("E1")
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['conditon'\].*condition"):
        env.reset(seed=0, options={"conditon": 1})
    _, info = env.reset(seed=0, options={"condition": 1})
    assert info["latent"] == 1


def test_reset_prints_nothing(make, capfd):
    """pybullet printed ``argv[0]=`` and PyFlyt an escape sequence at every reset."""
    env = make("E1")
    capfd.readouterr()
    env.reset(seed=0)
    env.reset(seed=1)
    out, _ = capfd.readouterr()
    assert out == ""
    print("still here")  # stdout is restored afterwards
    assert capfd.readouterr().out == "still here\n"


def test_passing_the_last_gate_completes_the_episode(make):
    """PyFlyt's rule coloured the "next" gate after the last one (IndexError), so any run
    that flew the whole course crashed: the last gate now ends the episode with +100."""
    env = make("E1", num_targets=2)
    env.reset(seed=0)
    env.targets, env.gates = env.targets[-1:], env.gates[-1:]
    env.reward, env.termination, env.truncation = -0.1, False, False
    env.dis_error_scalar = 0.0  # inside the last gate's reach sphere
    env.compute_term_trunc_reward()
    assert env.info["env_complete"] and env.termination and env.gates == []
    assert env.reward == pytest.approx(99.9)
