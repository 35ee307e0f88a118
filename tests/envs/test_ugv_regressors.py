"""The ground robot's inverse-dynamics regressors and the featurizer that carries them."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import sa_envs
from sa_agents.situation.config import FilterConfig, PaperConfig
from sa_agents.situation.features import TransitionFeaturizer
from sa_agents.situation.presets import identifier_presets, register_identifier_presets
from sa_agents.situation.regressor_features import RegressorFeaturizer
from sa_agents.wrappers import identifier_defaults
from sa_envs.core.regressors import TransitionRegressors
from sa_envs.core.state import UGV_STATE_LAYOUT
from sa_envs.ugv.regressors import SKID_STEER_EFFORT

D1 = "sa_envs/UGV-Terrain-D1-v0"


def _state(**entries: float) -> np.ndarray:
    s = np.zeros(UGV_STATE_LAYOUT.size)
    for name, v in entries.items():
        s[UGV_STATE_LAYOUT.index(name)] = v
    return s


S_PREV = _state(vx=0.5, wz=0.1, torque_left=0.3, torque_right=0.4)
S_NOW = _state(
    x=3.0, roll=-0.2, pitch=0.1, yaw=1.0, vx=0.7, wz=0.3,
    wheel_speed_left=2.0, wheel_speed_right=4.0, torque_left=1.5, torque_right=2.5,
)  # fmt: skip
ACTION = np.array([0.8, 0.4])


def test_skid_steer_regressors_by_hand():
    r = SKID_STEER_EFFORT(S_PREV, ACTION, S_NOW)
    mean, diff = 3.0, 2.0
    expected = [
        math.sin(0.1), math.sin(-0.2), math.cos(-0.2) * math.cos(0.1),
        mean, diff, 0.7 - 0.5, 0.3 - 0.1, 0.7, 0.3,
        math.tanh(mean / 0.3), math.tanh(diff / 0.3),
        math.tanh(mean / 1.0), math.tanh(diff / 1.0),
        math.tanh(mean / 3.0), math.tanh(diff / 3.0),
    ]  # fmt: skip
    np.testing.assert_allclose(r, expected, rtol=0, atol=1e-15)
    assert SKID_STEER_EFFORT.names[9:11] == ("coulomb_mean_0.3", "coulomb_diff_0.3")
    assert SKID_STEER_EFFORT.dim == len(SKID_STEER_EFFORT.names) == 15


def test_regressors_batch_equals_rows_and_reject_bad_input():
    rng = np.random.default_rng(0)
    S, S2 = rng.normal(size=(5, 16)), rng.normal(size=(5, 16))
    A = rng.normal(size=(5, 2))
    batch = SKID_STEER_EFFORT(S, A, S2)
    rows = np.array([SKID_STEER_EFFORT(S[i], A[i], S2[i]) for i in range(5)])
    np.testing.assert_array_equal(batch, rows)
    with pytest.raises(ValueError, match="as many rows"):
        SKID_STEER_EFFORT(S, A[:3], S2)
    bad = S2.copy()
    bad[2, UGV_STATE_LAYOUT.index("pitch")] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        SKID_STEER_EFFORT(S, A, bad)
    wrong = TransitionRegressors(("a", "b"), lambda s_prev, a, s: s[:, :3])
    with pytest.raises(ValueError, match=r"shape \(5, 3\), expected \(5, 2\)"):
        wrong(S, A, S2)
    with pytest.raises(ValueError, match="unique"):
        TransitionRegressors(("a", "a"), lambda s_prev, a, s: s[:, :2])


def test_regressor_featurizer_layout():
    base = TransitionFeaturizer(UGV_STATE_LAYOUT, 2)
    feat = RegressorFeaturizer(base, SKID_STEER_EFFORT)
    x, xb = feat(S_PREV, ACTION, S_NOW), base(S_PREV, ACTION, S_NOW)
    ni = base.input_dim  # 16 state features + 2 actions
    assert (ni, feat.input_dim, feat.dim) == (18, 33, 49)
    np.testing.assert_array_equal(x[:ni], xb[:ni])
    np.testing.assert_array_equal(x[ni:33], SKID_STEER_EFFORT(S_PREV, ACTION, S_NOW))
    np.testing.assert_array_equal(x[33:], xb[ni:])
    assert feat.regressor_columns == list(range(18, 33))
    assert feat.names[18] == "sin_pitch" and feat.names[33] == base.names[18]
    sel = feat.dynamics_selection(("torque_left", "torque_right"))
    assert sel == list(range(33)) + [33 + 14, 33 + 15]
    assert [feat.names[c] for c in sel[33:]] == ["torque_left", "torque_right"]
    assert feat.previous_columns(("torque_left",)) == [14]
    assert feat.names[14] == "torque_left_prev"
    with pytest.raises(ValueError, match="action"):
        feat(S_PREV, np.zeros(3), S_NOW)
    with pytest.raises(ValueError):
        feat(S_PREV, ACTION, S_NOW[:12])
    with pytest.raises(TypeError, match="TransitionFeaturizer"):
        RegressorFeaturizer(lambda *a: None, SKID_STEER_EFFORT)


def test_ugv_filter_preset_is_inverse_dynamics_and_paper_preset_unchanged():
    platform = sa_envs.platform_for(D1)
    cfg = identifier_defaults(D1, "filter")
    assert cfg.inputs == "regressors" and cfg.n_inputs == 15
    feat = cfg.featurizer(platform)
    assert isinstance(feat, RegressorFeaturizer) and feat.regressors is SKID_STEER_EFFORT
    names = [feat.names[c] for c in cfg.select]
    assert names == [*SKID_STEER_EFFORT.names, "torque_left", "torque_right"]
    # the paper's 26-D situation vector: 12 pose/velocity entries (angles as sin, cos) twice
    # and the two commands, from the plain featurizer, no motor readings, no regressors
    paper = identifier_defaults(D1, "paper")
    plain = paper.featurizer(platform)
    assert type(plain) is TransitionFeaturizer and paper.inputs == "state"
    paper_names = [plain.names[c] for c in paper.select]
    assert len(paper_names) == 26 and paper_names[:3] == [
        "sin_roll_prev",
        "cos_roll_prev",
        "sin_pitch_prev",
    ]
    assert not any("torque" in n or "wheel" in n for n in paper_names)


def test_platform_rejects_unknown_or_unsupported_inputs():
    ugv = sa_envs.platform_for(D1)
    presets = dict(identifier_presets(ugv))
    msg = "inputs must be one of ('state', 'regressors'), got 'pixels'"
    for kind in (PaperConfig, FilterConfig):
        with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
            kind(inputs="pixels")
    # the ground robot's presets on a copy of it without regressors (the filter reads them)
    bare = ugv.with_(name="ugv-without-regressors", regressors=None)
    msg = "ugv-without-regressors: filter: inputs='regressors' needs the platform's regressors"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier_presets(bare, presets, replace=True)
    assert "filter" not in identifier_presets(bare)  # nothing registered
    with pytest.raises(ValueError, match="^platform 'asv' declares no regressors$"):
        FilterConfig(inputs="regressors").featurizer(
            sa_envs.platform_for("sa_envs/ASV-LakeWaves-v0")
        )
    assert identifier_presets(ugv) == presets  # the ground robot's own presets are kept


def test_wrapper_filter_preset_on_the_ground_robot():
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from sa_agents.wrappers import SituationObservationWrapper

    env = SituationObservationWrapper(gym.make(D1), preset="filter")
    assert isinstance(env.tracker.featurizer, RegressorFeaturizer)
    assert env.identifier.dim == 49
    check_env(env, skip_render_check=True)
    sb3_check_env(env)
    obs, _ = env.reset(seed=3)
    shape = obs.shape
    for _ in range(30):
        obs, *_ = env.step(np.array([0.8, 0.6]))
        assert obs.shape == shape and env.observation_space.contains(obs)
    env.close()


def _drive(surface: str, seed: int, steps: int = 150) -> tuple[np.ndarray, ...]:
    """(s_prev, a, s) of the ground explorer's commands on a flat plane of one surface."""
    from ugv_effects import plane

    from sa_envs.core.explorer import GroundExplorer
    from sa_envs.ugv.sim import UGVSim

    sim, policy, rng = UGVSim(plane(0.0, surface)), GroundExplorer(), np.random.default_rng(seed)
    sim.reset(np.zeros(2), 0.0)
    s = sim.state()
    rows = []
    for _ in range(steps):
        a = policy(s, {}, rng)
        sim.step(*a)
        s2 = sim.state()
        rows.append((s, a, s2))
        s = s2
    sim.close()
    return tuple(np.array(c) for c in zip(*rows, strict=True))


def test_inverse_dynamics_models_tell_surfaces_apart_step_by_step():
    """One model per surface fitted on one drive, each step of another drive (other
    commands) scored under every model: the effort-given-motion models name the surface far
    more often than forward models of speed and yaw rate on [f(s_prev), a] do."""
    from sa_agents.situation.oracle import fit_oracle

    surfaces = ("concrete", "grass", "mud", "wet_leaves")
    base = TransitionFeaturizer(UGV_STATE_LAYOUT, 2)
    inverse = RegressorFeaturizer(base, SKID_STEER_EFFORT)
    inv_cols = (
        inverse.regressor_columns + inverse.dynamics_selection(("torque_left", "torque_right"))[-2:]
    )
    fwd_cols = base.dynamics_selection(("vx", "wz"))
    data = {}
    for seed in (0, 1):
        X, y = [], []
        for k, surface in enumerate(surfaces):
            S, A, S2 = _drive(surface, seed)
            X += [inverse(s, a, s2) for s, a, s2 in zip(S, A, S2, strict=True)][10:]
            y += [k] * (len(S) - 10)
        data[seed] = np.array(X), np.array(y)
    X_fwd = {s: np.delete(X, inverse.regressor_columns, axis=1) for s, (X, _) in data.items()}

    def accuracy(X_train, X_test, cols, n_inputs):
        oracle = fit_oracle(X_train[:, cols], data[0][1], n_inputs)
        guess = oracle.labels[oracle.loglik(X_test[:, cols]).argmax(axis=1)]
        return float(np.mean(guess == data[1][1]))

    acc_inverse = accuracy(data[0][0], data[1][0], inv_cols, SKID_STEER_EFFORT.dim)
    acc_forward = accuracy(X_fwd[0], X_fwd[1], fwd_cols, base.input_dim)
    # measured 0.77 against 0.44 (chance 0.25); a filter over steps lifts both
    assert acc_inverse >= 0.75, acc_inverse
    assert acc_inverse >= acc_forward + 0.3, (acc_inverse, acc_forward)


def test_filter_library_round_trip_and_wrong_preset_error(tmp_path):
    """A ground-robot library learned with the filter preset (49-D vectors with the
    regressors) reloads frozen with that preset and gives the same situations on the same
    stream; without a preset it reloads with its own; loading it with the paper preset (34-D
    vectors) says what went wrong."""
    from sa_agents.wrappers import make_situation_env
    from sa_envs.core.explorer import GroundExplorer

    def run(env, steps, seed):
        policy, rng = GroundExplorer(), np.random.default_rng(seed)
        obs, info = env.reset(seed=seed)
        ids, posts = [], []
        for _ in range(steps):
            obs, _, term, trunc, info = env.step(policy(obs, info, rng))
            ids.append(info["situation"]["id"])
            posts.append(np.array(info["situation"]["posterior"]))
            if term or trunc:
                obs, info = env.reset()
        return np.array(ids), np.array(posts)

    env = make_situation_env(D1, preset="filter", training=True)
    run(env, 400, 0)
    path = env.identifier.save(tmp_path / "ugv_filter.npz")
    env.identifier.set_training(False)
    ids_live, post_live = run(env, 60, 7)
    env.close()
    frozen = make_situation_env(D1, library=path, preset="filter")
    assert frozen.identifier.dim == 49 and not frozen.identifier.training
    ids_loaded, post_loaded = run(frozen, 60, 7)
    frozen.close()
    np.testing.assert_array_equal(ids_loaded, ids_live)
    np.testing.assert_allclose(post_loaded, post_live, rtol=0, atol=1e-12)
    # no preset named: the library's own (saved in its metadata) builds its vectors
    again = make_situation_env(D1, library=path)
    assert again.identifier.dim == 49 and isinstance(again.tracker.featurizer, RegressorFeaturizer)
    again.close()
    with pytest.raises(ValueError, match=r"49-D vectors, this env builds 34-D.*preset='paper'"):
        make_situation_env(D1, library=path, preset="paper")
