"""Exact behaviour of ``sa_agents.wrappers`` that the mutation run found unpinned (issue 14).

``identifier_defaults`` turning a preset's ``targets`` / ``state_entries`` into the
identifier's ``select`` and ``n_inputs`` is checked on presets made up here (on the ground
robot's real state layout), so the expected columns follow from the featurizer's layout
alone and not from the platform's tuned presets (registered for a renamed copy of the
platform, so the ground robot's own presets stay as they are):
``x = [f(s_prev) (16 columns), a (2), f(s) (16)]``, angles as (sin, cos) pairs.
"""

from __future__ import annotations

import pytest

import sa_envs
from sa_agents.situation import TransitionFeaturizer
from sa_agents.situation.config import FilterConfig, PaperConfig
from sa_agents.situation.presets import identifier_presets, register_identifier_presets
from sa_agents.situation.regressor_features import RegressorFeaturizer
from sa_agents.wrappers import identifier_defaults, make_situation_env

UGV = "sa_envs/UGV-Terrain-D1-v0"
PLATFORM = sa_envs.platform_for(UGV)
FEAT = TransitionFeaturizer(PLATFORM.state_layout, PLATFORM.action_dim)
NAMES = FEAT.state_feature_names
NI = FEAT.input_dim  # 16 state features + 2 actions


def _made_up(**presets) -> object:
    p = PLATFORM.with_(name="ugv-made-up-presets")
    register_identifier_presets(p, {"paper": PaperConfig(tau=80.0), **presets}, replace=True)
    return p


def col(name: str) -> int:
    return NAMES.index(name)


def test_the_featurizer_layout_these_tests_assume():
    assert (FEAT.state_feature_dim, NI, FEAT.dim) == (16, 18, 34)
    assert NAMES[:7] == (
        "sin_roll",
        "cos_roll",
        "sin_pitch",
        "cos_pitch",
        "sin_yaw",
        "cos_yaw",
        "vx",
    )
    assert col("wz") == 11


def test_targets_select_every_input_and_only_the_targets_changes():
    p = _made_up(t=PaperConfig(targets=("vx", "wz"), hazard_lambda=5.0))
    got = identifier_defaults(p, "t")
    want = PaperConfig(
        targets=("vx", "wz"), hazard_lambda=5.0, select=(*range(18), NI + 6, NI + 11), n_inputs=18
    )
    assert got == want
    # the platform's preset itself is not changed
    assert identifier_presets(p)["t"] == PaperConfig(targets=("vx", "wz"), hazard_lambda=5.0)
    assert identifier_defaults(p, "t") == got


def test_state_entries_keep_those_entries_on_both_sides_and_every_action():
    p = _made_up(e=PaperConfig(state_entries=("yaw", "vx")))
    kept = [col("sin_yaw"), col("cos_yaw"), col("vx")]
    assert kept == [4, 5, 6]
    got = identifier_defaults(p, "e")
    assert got.select == (4, 5, 6, 16, 17, NI + 4, NI + 5, NI + 6) and got.n_inputs is None
    assert got == PaperConfig(state_entries=("yaw", "vx"), select=got.select)


def test_entries_and_targets_together_regress_the_targets_on_the_kept_entries():
    p = _made_up(te=PaperConfig(state_entries=("roll", "wz"), targets=("wz",), tau=2.0))
    got = identifier_defaults(p, "te")
    assert (got.select, got.n_inputs, got.tau) == ((0, 1, 11, 16, 17, NI + 11), 5, 2.0)
    assert got.own_settings() == PaperConfig(tau=2.0, select=got.select, n_inputs=5).own_settings()


def test_a_preset_without_targets_or_entries_is_passed_through():
    cfg = PaperConfig(hazard_lambda=7.0, min_support=3)
    p = _made_up(plain=cfg)
    assert identifier_defaults(p, "plain") is cfg
    assert (cfg.select, cfg.n_inputs) == (None, None)


@pytest.mark.parametrize("training", [False, True])
def test_make_situation_env_passes_the_training_mode_to_a_new_identifier(training):
    env = make_situation_env(UGV, training=training)
    try:
        assert env.identifier.training is training
    finally:
        env.close()


def test_a_regressors_preset_selects_the_regressor_columns_and_the_targets():
    """``inputs="regressors"`` (the ground robot's default filter preset): the config's
    featurizer has the platform's regressors, the inputs are exactly the regressor columns of
    ``x = [f(s_prev) (16), a (2), r (15), f(s) (16)]`` and the targets the named entries of
    f(s); a preset saying ``inputs="state"`` keeps the plain layout (mutation run at
    a5b6980: ``== "regressors"`` spelled otherwise survived)."""
    p = _made_up(filter=FilterConfig(inputs="regressors", targets=("torque_left",)))
    got = identifier_defaults(p, "filter")
    assert got.inputs == "regressors"
    feat = got.featurizer(p)
    assert type(feat) is RegressorFeaturizer
    n_r = PLATFORM.regressors.dim
    assert feat.regressor_columns == list(range(NI, NI + n_r))
    torque = NI + n_r + NAMES.index("torque_left")
    assert got.select == (*range(NI, NI + n_r), torque)
    assert got.n_inputs == n_r
    plain = identifier_defaults(
        _made_up(filter=FilterConfig(inputs="state", targets=("torque_left",))), "filter"
    )
    assert type(plain.featurizer(p)) is TransitionFeaturizer and plain.n_inputs == NI
    assert plain.select == (*range(NI), NI + NAMES.index("torque_left"))


def test_make_situation_env_passes_env_kwargs_to_gym_make():
    """``make_situation_env``'s ``env_kwargs`` reach ``gym.make`` (dropping them survived the
    exhaustive run: ``make_situation_env`` 4): the wrapped env truncates at the step limit
    asked for, not at the registered one."""
    env = make_situation_env(UGV, env_kwargs={"max_episode_steps": 3}, training=False)
    assert env.spec.max_episode_steps == 3
    env.reset(seed=0)
    env.action_space.seed(0)
    flags = [env.step(env.action_space.sample())[3] for _ in range(3)]
    env.close()
    assert flags == [False, False, True]
