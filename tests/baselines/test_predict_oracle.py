"""``SA-PETS-oracle``: SA-PETS with the label-fitted filter, frozen, in ``predict``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import sa_envs  # noqa: F401
from baselines.compare.presets import PRESETS
from baselines.compare.streams import exploratory_stream as _stream
from baselines.compare.streams import stream_oracle
from baselines.compare.validation import check_methods
from baselines.methods import METHODS, build_method
from sa_agents.pets.buffer import annotate_situations
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.oracle import (
    OracleDynamicsIdentifier,
    oracle_identifier,
    oracle_identifier_for,
)
from sa_agents.wrappers import SituationObservationWrapper

E3 = "sa_envs/QuadX-GatesWind-E3-v0"
SMOKE = PRESETS["smoke"]


def test_oracle_method_is_listed_and_predict_accepts_it():
    assert METHODS["SA-PETS-oracle"].family == "model-based"
    check_methods("predict", ["SA-PETS-oracle", "SA-PETS", "PETS"])


def test_oracle_symbols_are_the_label_fitted_filters_posterior_and_stay_frozen():
    env = gym.make(E3)
    method = build_method("SA-PETS-oracle", env, E3, 0, SMOKE)
    agent = method.agent
    ident = agent.identifier
    assert isinstance(ident, OracleDynamicsIdentifier) and isinstance(ident, DynamicsIdentifier)
    assert not ident.training
    # the training stream of predict, seed 0: the oracle's entries are its labels' models
    train = _stream(E3, SMOKE.predict_train_steps, 1, SMOKE)
    n_entries = len(np.unique(train.latents))
    assert len(ident.library) == n_entries
    agent.train_passive(train, fit=False)
    assert not ident.training and len(ident.library) == n_entries  # nothing learned
    ident.set_training(True)
    assert not ident.training
    # on a held-out stream (predict's test stream), the same oracle built by hand on the
    # same labelled stream gives the same symbols and ids
    probe = SituationObservationWrapper(gym.make(E3), preset="filter")
    cfg = probe.identifier.config.own_settings()
    feat = probe.featurizer
    probe.close()
    X = np.array([feat(s, a, s2) for s, a, s2 in zip(train.states, train.actions,
                                                      train.next_states, strict=True)])  # fmt: skip
    sel, ni = cfg.pop("select"), cfg.pop("n_inputs")
    ref = oracle_identifier(X, train.latents, X.shape[1], ni, select=sel, **cfg)
    test = _stream(E3, SMOKE.predict_test_steps, 500, SMOKE)
    got, _ = annotate_situations(test, agent.layout, identifier=ident)
    want, _ = annotate_situations(test, agent.layout, identifier=ref)
    assert np.array_equal(got.symbols, want.symbols)
    assert np.array_equal(got.situation_ids, want.situation_ids)
    # the posterior-weighted one-hot: entries beyond the labels stay 0, rows sum to <= 1
    sym = got.symbols
    assert sym.shape[1] == ident.symbol_dim and np.all(sym[:, n_entries:] == 0)
    assert np.all(sym >= 0) and np.all(sym.sum(axis=1) <= 1 + 1e-12)
    known = got.situation_ids >= 0
    assert known.any()
    assert np.array_equal(np.argmax(sym[known], axis=1), got.situation_ids[known])
    env.close()


def test_oracle_identifier_for_checks_its_inputs():
    with pytest.raises(ValueError, match="at least 2"):
        stream_oracle(E3, 1, 0, SMOKE)
    with pytest.raises(ValueError, match="at least 2"):
        oracle_identifier_for(E3, _stream(E3, 1, 0, SMOKE))
    unlabelled = _stream(E3, 20, 0, SMOKE)
    unlabelled.latents[5] = -1  # a step without info["latent"]
    with pytest.raises(ValueError, match="info\\['latent'\\]"):
        oracle_identifier_for(E3, unlabelled)
    with pytest.raises(ValueError, match="labels must have length"):
        oracle_identifier(np.zeros((10, 4)), np.zeros(9, dtype=int), 4, 2)


def test_predict_reports_the_per_target_and_variance_normalized_mse():
    from baselines.compare.experiments import Job, predict
    from baselines.compare.experiments.prediction import _delta_variance

    rows = predict(Job("predict", "SA-PETS-oracle", E3, 0), SMOKE)
    got = {r["metric"]: r["value"] for r in rows}
    targets = ("x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz")
    per_dim = np.array([got[f"mse_{t}"] for t in targets])
    assert got["mse"] == pytest.approx(per_dim.mean(), rel=1e-5)
    test = _stream(E3, SMOKE.predict_test_steps, 500, SMOKE)
    layout = sa_envs.platform_for(E3).state_layout
    d = test.next_states - test.states
    ang = list(layout.angles)
    d[:, ang] = np.arctan2(np.sin(d[:, ang]), np.cos(d[:, ang]))
    var = d.var(axis=0)[layout.indices(*targets)]
    np.testing.assert_allclose(_delta_variance(layout, targets, test), var, rtol=1e-12)
    assert got["mse_normalized"] == pytest.approx(np.mean(per_dim / var), rel=1e-9)
    assert 0 <= got["test_nmi"] <= 1 and got["situations"] >= 1
