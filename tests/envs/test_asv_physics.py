"""Physics of the surface vessel: JONSWAP waves, dispersion, buoyancy (Archimedes), the
vectorized hull wrench against a point-by-point reference, and free floating in calm water."""

import numpy as np
import pytest
from asv_physics import draft_check, hs_check
from scipy.integrate import quad
from scipy.spatial.transform import Rotation

from sa_envs.asv.env import SEA_STATES
from sa_envs.asv.hull import HullModel, HullSpec, mix
from sa_envs.asv.waves import GRAVITY, SeaState, WaveField, draw_components, jonswap

WAVY = [SeaState(**c.params) for c in SEA_STATES if c.params["hs"] > 0]


@pytest.mark.parametrize("gamma", [1.0, 3.3, 7.0])
def test_asv_jonswap_spectrum_integrates_to_hs(gamma):
    """DNV normalisation A_gamma = 1 - 0.287 ln(gamma) gives m0 ~= Hs^2/16 within a few %."""
    hs, tp = 0.45, 2.8
    m0, _ = quad(lambda w: jonswap(np.array([w]), hs, tp, gamma)[0], 0.05, 60.0, limit=400)
    assert 4 * np.sqrt(m0) == pytest.approx(hs, rel=0.03)
    # The peak sits at wp.
    w = np.linspace(0.5, 10, 20001)
    assert w[np.argmax(jonswap(w, hs, tp, gamma))] == pytest.approx(2 * np.pi / tp, rel=1e-3)


@pytest.mark.parametrize("sea", WAVY, ids=lambda s: f"hs{s.hs}")
def test_asv_components_reproduce_hs_and_dispersion(sea):
    comps = draw_components(sea, np.random.default_rng(0), n=24)
    assert comps.significant_height == pytest.approx(sea.hs, rel=1e-9)
    np.testing.assert_allclose(comps.omega**2, GRAVITY * comps.k, rtol=1e-12)  # deep water
    wp = 2 * np.pi / sea.tp
    assert comps.omega.min() >= 0.6 * wp and comps.omega.max() <= 2.5 * wp
    # Surface elevation sampled over a long record at one point: 4 * std ~= Hs.
    t = np.arange(0.0, 3000.0, 0.2)
    eta = np.array([comps.height(np.array([1.3]), np.array([-0.7]), ti)[0] for ti in t[::5]])
    assert 4 * eta.std() == pytest.approx(sea.hs, rel=0.12)


def test_asv_single_component_travels_at_deep_water_phase_speed():
    comps = draw_components(SeaState(hs=0.3, tp=2.0, spread_deg=0.0), np.random.default_rng(3), n=1)
    c = GRAVITY / comps.omega[0]  # omega / k with k = omega^2 / g
    th = comps.direction[0]
    x0 = np.linspace(-5, 5, 11)
    y0 = np.zeros_like(x0)
    for t in (0.7, 3.1):
        moved = comps.height(x0 + c * t * np.cos(th), y0 + c * t * np.sin(th), t)
        np.testing.assert_allclose(moved, comps.height(x0, y0, 0.0), atol=1e-12)


def test_asv_wave_field_matches_reference_and_time_derivative():
    rng = np.random.default_rng(7)
    comps = [draw_components(s, rng) for s in WAVY]
    field = WaveField(comps, active=1, ramp_s=0.0)
    xy = rng.uniform(-10, 10, (30, 2))
    t, dt = 4.2, 1e-3
    h, vel, acc = field.sample(xy, t)
    # cos/sin are taken in float32 (see WaveField.sample): micrometre-level agreement.
    np.testing.assert_allclose(h, comps[1].height(xy[:, 0], xy[:, 1], t), atol=1e-6)
    dhdt = (field.sample(xy, t + dt)[0] - field.sample(xy, t - dt)[0]) / (2 * dt)
    np.testing.assert_allclose(vel[:, 2], dhdt, atol=5e-4)
    dudt = (field.sample(xy, t + dt)[1] - field.sample(xy, t - dt)[1])[:, :2] / (2 * dt)
    np.testing.assert_allclose(acc, dudt, atol=5e-4)
    assert np.abs(acc).max() > 0.1
    assert np.abs(vel[:, 2]).max() > 0.1
    # Horizontal orbital speed of a unidirectional component: a w cos(phase) along its heading.
    one = draw_components(SeaState(hs=0.2, tp=2.0, spread_deg=0.0), rng, n=1)
    _, v1, _ = WaveField([one], 0).sample(xy, t)
    heading = np.array([np.cos(one.direction[0]), np.sin(one.direction[0])])
    np.testing.assert_allclose(v1[:, :2], np.outer(v1[:, :2] @ heading, heading), atol=1e-9)
    speed = one.amplitude[0] * one.omega[0]
    assert np.abs(v1[:, :2] @ heading).max() <= speed * (1 + 1e-6)


def test_asv_wave_field_ramps_variance_between_states():
    rng = np.random.default_rng(1)
    comps = [draw_components(s, rng) for s in WAVY]
    field = WaveField(comps, active=0, ramp_s=1.0)
    field.set_active(1)
    field.advance(0.5)
    np.testing.assert_allclose(field.weights, [0.5, 0.5])
    # Mid-ramp the vertical water velocity includes the growth/decay of the amplitudes.
    xy = rng.uniform(-5, 5, (10, 2))
    t, dt = 3.0, 1e-4
    h1, v1, _ = field.sample(xy, t)
    field.advance(dt)
    h2 = field.sample(xy, t + dt)[0]
    np.testing.assert_allclose(v1[:, 2], (h2 - h1) / dt, atol=5e-3)
    field.advance(0.6)
    np.testing.assert_allclose(field.weights, [0.0, 1.0])
    np.testing.assert_allclose(
        field.sample(xy, t)[0], comps[1].height(xy[:, 0], xy[:, 1], t), atol=1e-6
    )
    with pytest.raises(ValueError):
        WaveField(comps, 0, ramp_s=-1.0)


def _reference_wrench(model: HullModel, pos, rot, lin, ang, waves, t, cmd):
    """The hull model written plainly, one sample point at a time, in the world frame."""
    spec = model.spec
    arms = model.points @ rot.T
    pts = arms + pos
    force, torque = np.zeros(3), np.zeros(3)
    nx, ny = spec.samples_x, spec.samples_y
    for i in range(model.n_hull):
        h, vw, aw = waves.sample(pts[i : i + 1, :2], t)
        d = float(np.clip(h[0] - pts[i, 2], 0.0, spec.pontoon_height))
        rel = rot.T @ (lin + np.cross(ang, arms[i]) - vw[0])
        area = np.array(
            [
                spec.pontoon_width / ny * d / nx,
                spec.pontoon_length / nx * d / ny,
                model.column_area * min(d / spec.wet_depth, 1.0),
            ]
        )
        drag = -(
            np.asarray(spec.linear_damping) * area * rel
            + 0.5 * spec.water_density * np.asarray(spec.drag_coeff) * area * np.abs(rel) * rel
        )
        volume = model.column_area * d
        f = rot @ drag + [0.0, 0.0, spec.water_density * GRAVITY * volume]
        f += spec.water_density * volume * np.array([aw[0, 0], aw[0, 1], 0.0])  # Froude-Krylov
        force += f
        torque += np.cross(arms[i] + [0.0, 0.0, d / 2], f)
    for j in range(2):
        i = model.n_hull + j
        h = waves.sample(pts[i : i + 1, :2], t)[0]
        immersion = np.clip((h[0] - pts[i, 2]) / spec.prop_immersion, 0.0, 1.0)
        scale = spec.thrust_max * (1.0 if cmd[j] >= 0 else spec.reverse_ratio)
        f = rot[:, 0] * scale * cmd[j] * immersion
        force += f
        torque += np.cross(arms[i], f)
    return force, torque


def test_asv_vectorized_wrench_equals_point_by_point_reference():
    rng = np.random.default_rng(5)
    model = HullModel()
    waves = WaveField([draw_components(s, rng) for s in WAVY], active=1, ramp_s=0.0)
    for _ in range(8):
        rot = Rotation.from_euler("xyz", rng.normal(0, 0.2, 3)).as_matrix()
        pos = np.array([*rng.normal(0, 3, 2), 0.14 + 0.05 * rng.normal()])
        lin, ang, cmd = rng.normal(0, 1, 3), rng.normal(0, 1, 3), rng.uniform(-1, 1, 2)
        t = float(rng.uniform(0, 20))
        w = model.wrench(pos, rot, lin, ang, waves, t, model.thrust_command(cmd))
        f, tq = _reference_wrench(model, pos, rot, lin, ang, waves, t, cmd)
        np.testing.assert_allclose(w.force, f, atol=1e-9)
        np.testing.assert_allclose(w.torque, tq, atol=1e-9)


def test_asv_hull_mass_properties_and_archimedes_draft():
    spec = HullSpec()
    assert spec.mass == pytest.approx(28.0)
    # Draft from Archimedes: rho * A_wp * T = m.
    assert spec.static_draft == pytest.approx(28.0 / (1000 * 2 * 1.30 * 0.24))
    inertia = spec.inertia()
    assert np.all(inertia > 0) and inertia[2] == pytest.approx(inertia[0] + inertia[1], rel=0.1)
    # At the static draft, level and at rest in still water, buoyancy exactly carries the weight.
    model = HullModel(spec)
    still = WaveField([draw_components(SeaState(hs=0.0, tp=1.0), np.random.default_rng(0))], 0)
    pos = np.array([0.0, 0.0, model.keel_offset - spec.static_draft])
    w = model.wrench(pos, np.eye(3), np.zeros(3), np.zeros(3), still, 0.0, np.zeros(2))
    np.testing.assert_allclose(w.force, [0.0, 0.0, spec.mass * GRAVITY], atol=1e-9)
    np.testing.assert_allclose(w.torque, 0.0, atol=1e-9)
    np.testing.assert_allclose(w.depth, spec.static_draft, atol=1e-12)


def test_asv_differential_mixing_turns_left_on_positive_yaw():
    np.testing.assert_allclose(mix(0.5, 0.2), [0.3, 0.7])
    np.testing.assert_allclose(mix(1.0, 1.0), [0.0, 1.0])
    model = HullModel()
    still = WaveField([draw_components(SeaState(hs=0.0, tp=1.0), np.random.default_rng(0))], 0)
    pos = np.array([0.0, 0.0, model.keel_offset - model.spec.static_draft])
    w = model.wrench(
        pos, np.eye(3), np.zeros(3), np.zeros(3), still, 0.0, model.thrust_command(mix(0.0, 1.0))
    )
    assert w.torque[2] > 0  # counter-clockwise yaw moment


def test_asv_floats_at_archimedes_draft_and_rights_itself_in_calm_water():
    """Dropped 6 cm high with 10 deg roll and 5 deg pitch, it settles at T = m/(rho A_wp)."""
    d = draft_check(seconds=10.0)
    assert d.archimedes == pytest.approx(HullSpec().static_draft)
    assert d.keel_depth == pytest.approx(d.archimedes, abs=5e-4)
    assert d.max_tilt_deg < 0.2  # upright
    assert d.max_rate < 0.01  # at rest


def test_asv_hs_check_matches_requested_heights():
    for h in hs_check(record_s=1500.0):
        assert h.components == pytest.approx(h.requested, rel=1e-9)
        assert h.spectrum == pytest.approx(h.requested, rel=0.03)
        assert h.record == pytest.approx(h.requested, rel=0.1)


def test_asv_thrust_is_lost_when_the_props_leave_the_water():
    model = HullModel()
    still = WaveField([draw_components(SeaState(hs=0.0, tp=1.0), np.random.default_rng(0))], 0)
    thrust = model.thrust_command(mix(1.0, 0.0))
    np.testing.assert_allclose(thrust, [30.0, 30.0])
    np.testing.assert_allclose(model.thrust_command(mix(-1.0, 0.0)), [-18.0, -18.0])
    floating = np.array([0.0, 0.0, model.keel_offset - model.spec.static_draft])
    w = model.wrench(floating, np.eye(3), np.zeros(3), np.zeros(3), still, 0.0, thrust)
    np.testing.assert_allclose(w.thrust, thrust)  # props 7.5 cm deep: fully immersed
    lifted = floating + [0.0, 0.0, 0.2]
    w = model.wrench(lifted, np.eye(3), np.zeros(3), np.zeros(3), still, 0.0, thrust)
    np.testing.assert_allclose(w.thrust, 0.0)
    np.testing.assert_allclose(w.force, 0.0)  # out of the water: no buoyancy, no drag
