"""Wind-field formulas and conventions (no simulation)."""

import math

import numpy as np
import pytest
from PyFlyt.core.abstractions import WindFieldClass

from sa_envs.quadx.scenarios import SCENARIOS
from sa_envs.quadx.wind import (
    CalmAir,
    LogWindGradient,
    SwitchableWind,
    ThermalUpdraft,
    direction_unit_vector,
    log_wind_speed,
    make_field,
    thermal_updraft_speed,
)


@pytest.mark.parametrize(
    ("u_ref", "z_ref", "z0"), [(2.0, 10.0, 0.1), (5.0, 5.0, 0.1), (5.0, 10.0, 0.3), (5.0, 3.0, 0.1)]
)
def test_log_profile_equals_u_ref_at_z_ref(u_ref, z_ref, z0):
    assert log_wind_speed(np.array([z_ref]), u_ref, z_ref, z0)[0] == pytest.approx(u_ref)
    field = LogWindGradient(u_ref=u_ref, z_ref=z_ref, from_deg=123.0, z0=z0)
    v = field(0.0, np.array([[3.0, -2.0, z_ref]]))
    assert np.linalg.norm(v[0]) == pytest.approx(u_ref)
    assert v[0, 2] == 0.0


def test_log_profile_zero_at_and_below_roughness_length_and_increasing():
    z = np.array([-1.0, 0.0, 0.05, 0.1, 0.5, 1.0, 2.0, 10.0])
    u = log_wind_speed(z, 2.0, 10.0, 0.1)
    assert np.all(np.isfinite(u))
    assert np.all(u[:4] == 0.0)
    assert np.all(np.diff(u[3:]) > 0)
    # u(z) = u_ref ln(z/z0) / ln(z_ref/z0) in the log layer
    assert u[5] == pytest.approx(2.0 * math.log(10.0) / math.log(100.0))


@pytest.mark.parametrize(
    ("from_deg", "towards"),
    [(270.0, (1, 0)), (90.0, (-1, 0)), (180.0, (0, 1)), (0.0, (0, -1)), (45.0, (-1, -1))],
)
def test_direction_is_where_the_wind_blows_from(from_deg, towards):
    d = direction_unit_vector(from_deg)
    expected = np.array([*towards, 0.0]) / np.linalg.norm(towards)
    np.testing.assert_allclose(d, expected, atol=1e-12)


def test_thermal_finite_non_negative_near_ground():
    z = np.array([-5.0, -1e-9, 0.0, 1e-12, 1e-6, 0.01, 0.1, 1.0, 5.0, 100.0])
    for strength in (1.0, 3.0):
        w = thermal_updraft_speed(z, strength)
        assert np.all(np.isfinite(w))
        assert np.all(w >= 0.0)
        assert w[2] == 0.0
        assert np.all(np.diff(w[2:]) > 0)
        assert thermal_updraft_speed(np.array([1.0]), strength)[0] == pytest.approx(
            strength * math.log(2.0)
        )
        v = ThermalUpdraft(strength)(0.0, np.column_stack([z, z, z]))
        assert np.all(v[:, :2] == 0.0)
        np.testing.assert_array_equal(v[:, 2], w)


def test_fields_pass_pyflyt_validity_check_and_switch():
    fields = [make_field(dict(c.params)) for c in SCENARIOS["E3"].conditions]
    assert isinstance(fields[0], CalmAir)
    wind = SwitchableWind(fields)
    for k in range(len(fields)):
        wind.active = k
        WindFieldClass._check_wind_field_validity(wind)
    pos = np.array([[0.0, 0.0, 2.0]])
    wind.active = 0
    assert np.all(wind(0.0, pos) == 0.0)
    wind.active = 1  # 5 m/s at 10 m from 270 deg: blows east
    assert wind(0.0, pos)[0, 0] > 0
    wind.active = 3
    assert wind(0.0, pos)[0, 2] > 0


def test_bad_parameters_raise():
    with pytest.raises(ValueError):
        LogWindGradient(u_ref=1.0, z_ref=0.05, from_deg=0.0, z0=0.1)
    with pytest.raises(ValueError):
        LogWindGradient(u_ref=float("nan"), z_ref=10.0, from_deg=0.0)
    with pytest.raises(ValueError):
        ThermalUpdraft(-1.0)
    with pytest.raises(ValueError):
        make_field({"kind": "tornado"})


def test_scenarios_match_the_paper_table():
    assert SCENARIOS["E1"].interval == (15, 45)
    assert SCENARIOS["E2"].interval == (15, 45)
    assert SCENARIOS["E3"].interval == (10, 50)
    assert [len(s.conditions) for s in SCENARIOS.values()] == [2, 3, 4]
    assert all(s.conditions[0].name == "nominal" for s in SCENARIOS.values())


def test_single_point_fast_path_matches_vectorised_formula():
    fields = [
        LogWindGradient(5.0, 10.0, 270.0, 0.3),
        LogWindGradient(2.0, 10.0, 180.0),
        ThermalUpdraft(3.0),
    ]
    for field in fields:
        for z in (-1.0, 0.0, 0.05, 0.3, 1.0, 2.5, 10.0):
            one = field(0.0, np.array([[1.0, 2.0, z]]))
            many = field(0.0, np.array([[1.0, 2.0, z], [0.0, 0.0, 5.0]]))
            assert one.shape == (1, 3)
            np.testing.assert_allclose(one, many[:1], rtol=1e-12, atol=0.0)


def test_e1_keeps_the_papers_wind_type_with_a_stronger_thermal():
    from sa_envs.quadx.scenarios import E1_THERMAL_STRENGTH, PAPER_E1_THERMAL_STRENGTH

    nominal, thermal = SCENARIOS["E1"].conditions
    assert nominal.params["kind"] == "calm"
    assert thermal.params == {"kind": "thermal", "strength": E1_THERMAL_STRENGTH}
    assert (PAPER_E1_THERMAL_STRENGTH, E1_THERMAL_STRENGTH) == (1.0, 3.0)
    # 3.0 at the hover height of 1 m: a 2.1 m/s updraft, E3's thermal
    field = make_field(thermal.params)
    assert field(0.0, np.array([[0.0, 0.0, 1.0]]))[0, 2] == pytest.approx(3.0 * math.log(2.0))
    assert thermal.params == SCENARIOS["E3"].conditions[3].params


def test_e1_thermal_is_detectable_under_a_hover_policy():
    """Altitude hold at 1 m over four switching episodes: the segment-level permutation test
    on the per-step velocity changes finds the thermal (at the paper's 1.0 it did not)."""
    import gymnasium as gym

    import sa_envs  # noqa: F401
    from baselines.validity import permutation_test
    from sa_envs.quadx.explorer import HOVER_THRUST

    env = gym.make("sa_envs/QuadX-GatesWind-E1-v0")
    layout = env.unwrapped.state_layout
    vel = layout.indices("vx", "vy", "vz")
    feats, labels, episodes = [], [], []
    for ep in range(4):
        _, info = env.reset(seed=ep)
        for _ in range(120):
            s = info["state"]
            thrust = HOVER_THRUST + 0.1 * (1.0 - s[layout.index("z")]) - 0.1 * s[vel[2]]
            _, _, term, trunc, info = env.step(np.array([0, 0, 0, thrust], dtype=np.float32))
            if term or trunc:
                break
            feats.append(np.r_[info["state"][vel] - s[vel], info["state"][vel]])
            labels.append(info["latent"])
            episodes.append(ep)
    env.close()
    res = permutation_test(np.array(feats), np.array(labels), np.array(episodes), 199)
    assert res.p_value < 0.01
