"""Exact behaviour of ``RegressorFeaturizer`` and of ``IdentifierConfig.featurizer`` (the
featurizer a platform's identifier config reads; issue 14: mutants that survived the suite).

The small layout: state ``[x, th, v, y, phi]`` with positions ``x, y`` and angles
``th, phi``, so ``f(s) = [sin th, cos th, v, sin phi, cos phi]``; a 2-D action; and two
regressors that use the action, ``r = [a0 * v - v_prev, a1 ** 2]``, inserted before ``f(s)``:
``x_t = [f(s_prev); a; r; f(s)]``, 5 + 2 + 2 + 5 = 14 entries.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

import sa_envs
from sa_agents.situation.config import FilterConfig, PaperConfig
from sa_agents.situation.features import TransitionFeaturizer
from sa_agents.situation.regressor_features import RegressorFeaturizer
from sa_envs.core.regressors import TransitionRegressors
from sa_envs.core.state import StateLayout

LAYOUT = StateLayout(names=("x", "th", "v", "y", "phi"), position=(0, 3), angles=(1, 4))
S_PREV = np.array([10.0, 0.3, 1.5, -4.0, -1.2])
S_NOW = np.array([11.0, 0.5, 2.5, -3.0, 2.0])
ACTION = [0.25, -0.75]
D1 = "sa_envs/UGV-Terrain-D1-v0"
ASV = "sa_envs/ASV-LakeWaves-v0"


def _action_regressors(s_prev: np.ndarray, a: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.stack([a[:, 0] * s[:, 2] - s_prev[:, 2], a[:, 1] ** 2], axis=1)


REGRESSORS = TransitionRegressors(("a0_v_minus_v_prev", "a1_squared"), _action_regressors)


def _f(s: np.ndarray) -> list[float]:
    return [math.sin(s[1]), math.cos(s[1]), s[2], math.sin(s[4]), math.cos(s[4])]


def _expected(action=ACTION) -> list[float]:
    r = [action[0] * S_NOW[2] - S_PREV[2], action[1] ** 2]  # 0.25 * 2.5 - 1.5, 0.5625
    return [*_f(S_PREV), *action, *r, *_f(S_NOW)]


def _feat() -> RegressorFeaturizer:
    return RegressorFeaturizer(TransitionFeaturizer(LAYOUT, 2), REGRESSORS)


def test_call_gives_the_hand_computed_vector_with_action_regressors():
    """The regressors see the action. Kills ``RegressorFeaturizer.assemble_transition`` 11
    (the regressors called with ``None`` for the action)."""
    feat = _feat()
    assert (feat.input_dim, feat.dim, feat.regressor_columns) == (9, 14, [7, 8])
    x = feat(S_PREV, ACTION, S_NOW)
    assert x.dtype == np.float64 and x.shape == (14,)
    np.testing.assert_allclose(x, _expected(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(x[7:9], [-0.875, 0.5625], rtol=0, atol=1e-15)
    f_prev, f_s = feat.state_features(S_PREV), feat.state_features(S_NOW)
    a = np.array(ACTION)
    y = feat.assemble_transition(f_prev, a, f_s, S_PREV, S_NOW)
    np.testing.assert_array_equal(y, x)


def test_call_flattens_a_row_shaped_action():
    """A (1, 2) action is flattened, not rejected.
    Kills ``RegressorFeaturizer.__call__`` 8 (``reshape(None)`` keeps the 2-D shape)."""
    x = _feat()(S_PREV, np.array([ACTION]), S_NOW)
    np.testing.assert_allclose(x, _expected(), rtol=0, atol=1e-15)


def test_call_rejects_a_complex_action_instead_of_dropping_its_imaginary_part():
    """Kills ``RegressorFeaturizer.__call__`` 10, 12 (``dtype=None`` / no dtype: the complex
    action would pass with its imaginary part dropped and only a ``ComplexWarning``)."""
    with pytest.raises(TypeError, match="complex"):
        _feat()(S_PREV, [0.25 + 1.0j, -0.75], S_NOW)


def test_call_rejects_a_wrong_length_action_naming_the_action():
    """Kills ``RegressorFeaturizer.__call__`` 15 (the message names ``XXactionXX``)."""
    with pytest.raises(ValueError, match=re.escape("action must have length 2, got 3")):
        _feat()(S_PREV, [0.1, 0.2, 0.3], S_NOW)


def test_init_type_error_messages_name_the_type_given():
    """Kills ``RegressorFeaturizer.__init__`` 3 (``NoneType`` named), 5 (message None) and 6
    (``<class 'NoneType'>`` named)."""
    base = TransitionFeaturizer(LAYOUT, 2)
    with pytest.raises(
        TypeError, match=re.escape("base must be a TransitionFeaturizer, got str")
    ) as err:
        RegressorFeaturizer("base", REGRESSORS)
    assert str(err.value) == "base must be a TransitionFeaturizer, got str"
    with pytest.raises(TypeError) as err:
        RegressorFeaturizer(base, ("r0", "r1"))
    assert str(err.value) == "regressors must be TransitionRegressors, got tuple"


def test_featurizer_rejects_a_non_platform_naming_its_type():
    """Kills ``featurizer_for`` 2 (message None) and 3 (``NoneType`` named)."""
    for cfg in (PaperConfig(), FilterConfig(inputs="regressors")):
        with pytest.raises(TypeError) as err:
            cfg.featurizer(D1)
        assert str(err.value) == "platform must be a Platform, got str"


def test_featurizer_uses_the_action_dim_given():
    """``action_dim`` overrides the platform's (2 for the ground robot); ``inputs=
    "regressors"`` adds the platform's regressors.
    Kills ``featurizer_for`` 6 (the override ignored)."""
    ugv = sa_envs.platform_for(D1)
    assert ugv.action_dim == 2
    plain = PaperConfig().featurizer(ugv, 3)
    assert type(plain) is TransitionFeaturizer and plain.action_dim == 3
    assert plain.input_dim == 16 + 3
    with_r = FilterConfig(inputs="regressors").featurizer(ugv, 3)
    assert type(with_r) is RegressorFeaturizer and with_r.action_dim == 3
    assert with_r.input_dim == 16 + 3 + 15
    assert with_r.regressors is ugv.regressors
    assert PaperConfig().featurizer(ugv).action_dim == 2
    assert FilterConfig(inputs="regressors").featurizer(ugv).input_dim == 16 + 2 + 15
    assert PaperConfig().featurizer(sa_envs.platform_for(ASV), 1).action_dim == 1


def test_featurizer_passes_the_action_dim_on_and_keeps_the_settings():
    """Kills ``split_settings`` 4 (``None`` passed) and 7 (``action_dim`` left out)."""
    ugv = sa_envs.platform_for(D1)
    cfg = FilterConfig(inputs="regressors", n_inputs=15)
    feat = cfg.featurizer(ugv, action_dim=3)
    assert type(feat) is RegressorFeaturizer and feat.action_dim == 3
    assert cfg.n_inputs == 15 and cfg.inputs == "regressors"
    plain = FilterConfig(n_inputs=4).featurizer(ugv, action_dim=5)
    assert type(plain) is TransitionFeaturizer and plain.action_dim == 5


def test_featurizer_without_a_platform_needs_a_layout_and_an_action_dim():
    feat = PaperConfig().featurizer(None, 2, LAYOUT)
    assert type(feat) is TransitionFeaturizer and (feat.action_dim, feat.dim) == (2, 12)
    msg = "a featurizer needs a platform, or a state layout and action_dim"
    for args in ((None, None, LAYOUT), (None, 2), (None,)):
        with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
            PaperConfig().featurizer(*args)
    msg = "inputs='regressors' needs a platform that declares regressors"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        FilterConfig(inputs="regressors").featurizer(None, 2, LAYOUT)


def test_the_regressor_featurizer_needs_a_platform_that_declares_regressors():
    asv = sa_envs.platform_for(ASV)
    assert asv.regressors is None
    with pytest.raises(ValueError, match="^platform 'asv' declares no regressors$"):
        FilterConfig(inputs="regressors").featurizer(asv)
