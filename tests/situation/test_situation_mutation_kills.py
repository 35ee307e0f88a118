"""Exact behaviour of ``sa_agents.situation`` that the mutation run found unpinned (issue 14).

One test per surviving mutant of the measured subset (``results/mutation/``): the index a
gross outlier reports, the F1 of a detector that found nothing, the default symbol size of
the filter identifier, episode boundaries reaching every EM fit of ``select_regimes``, the
oracle's column checks and ``select``, its normalised MSE, and the synthetic streams that
other tests are tuned on.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.situation.bocd import MultivariateBOCD
from sa_agents.situation.config import FilterConfig
from sa_agents.situation.metrics import changepoint_f1
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.oracle import (
    ceiling_report,
    fit_oracle,
    normalized_mse,
    oracle_identifier,
)
from sa_agents.situation.switching_em import fit_switching_regression, select_regimes
from sa_agents.situation.synthetic import dynamics_stream, realistic_series, switching_linear_system


def test_a_gross_outlier_reports_the_index_of_the_last_absorbed_observation():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 2))
    det = MultivariateBOCD(NormalWishart.from_data(X), hazard_lambda=50.0)
    steps = [det.update(x) for x in X[:5]]
    assert [s.t for s in steps] == [0, 1, 2, 3, 4]
    out = det.update(np.array([1e6, 0.0]))
    assert out.outlier and out.t == 4 and not out.changepoint
    assert det.update(X[5]).t == 5  # the outlier took no index


def test_f1_is_zero_when_nothing_detected_matches():
    assert changepoint_f1([10, 40], [25], margin=5) == {
        "precision": 0.0, "recall": 0.0, "f1": 0.0, "tp": 0.0
    }  # fmt: skip
    assert changepoint_f1([10], [12], margin=5)["f1"] == 1.0


def test_the_filter_identifiers_symbol_is_one_entry_per_possible_situation():
    assert FilterConfig().symbol_dim() == 8  # default max_situations
    assert FilterConfig(symbol="onehot", max_situations=3).symbol_dim() == 3


def test_select_regimes_fits_every_candidate_with_the_episode_boundaries():
    sysm = switching_linear_system(n=600, seed=3)
    ep = np.repeat(np.arange(6), 100)
    got = select_regimes(sysm.X, sysm.n_inputs, candidates=(2,), episodes=ep, restarts=1)
    want = fit_switching_regression(sysm.X, sysm.n_inputs, 2, episodes=ep, seed=2)
    blind = fit_switching_regression(sysm.X, sysm.n_inputs, 2, seed=2)
    assert got.bic == want.bic and np.array_equal(got.labels, want.labels)
    assert got.bic != blind.bic  # the boundaries change the fit: the case is not trivial


@pytest.fixture(scope="module")
def system():
    """Read-only: a seeded switching system and its label-fitted oracle."""
    train = switching_linear_system(n=900, seed=0)
    test = switching_linear_system(n=300, seed=1)
    return train, test, fit_oracle(train.X, train.labels, train.n_inputs)


def test_the_oracle_filter_checks_the_number_of_columns(system):
    train, _, oracle = system
    d = train.X.shape[1]
    with pytest.raises(ValueError, match=f"^X must have {d} columns, got shape \\(5, {d - 1}\\)$"):
        oracle.filter(train.X[:5, :-1])


def test_the_ceiling_reports_mse_divided_by_each_targets_own_test_variance(system):
    train, test, oracle = system
    rep = ceiling_report(train.X, train.labels, test.X, test.labels, train.n_inputs)
    Y = test.X[:, train.n_inputs :]
    var = Y.var(axis=0)
    assert var.min() < 1.0  # a floor of 1 would change the numbers: not trivial
    assert rep["mse_pooled"] == normalized_mse(oracle.predict(test.X), Y, var)
    assert rep["mse_pooled"] == float(np.mean(((oracle.predict(test.X) - Y) ** 2).mean(0) / var))


def test_the_oracle_identifier_sees_only_the_selected_columns(system):
    train, test, _ = system
    d = train.X.shape[1]
    noisy = np.hstack([train.X, np.random.default_rng(1).normal(size=(len(train.X), 1))])
    picked = oracle_identifier(noisy, train.labels, d + 1, train.n_inputs, select=list(range(d)))
    plain = oracle_identifier(train.X, train.labels, d, train.n_inputs)
    extra = np.random.default_rng(2).normal(size=(len(test.X), 1))
    for x, x1 in zip(test.X[:120], np.hstack([test.X, extra])[:120], strict=True):
        a, b = plain.step(x), picked.step(x1)
        assert a.id == b.id and np.array_equal(a.posterior, b.posterior)


def test_dynamics_stream_offsets_of_its_three_regimes():
    s = dynamics_stream(seed=0)
    np.testing.assert_array_equal(s.offsets, [[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])


def test_realistic_series_levels_spikes_and_trend_are_as_seeded():
    levels = realistic_series("levels", seed=0)
    y = levels.y
    assert levels.changepoints == [150, 320, 400, 610, 780] and y.shape == (1000,)
    assert int(np.isnan(y).sum()) == 30
    # the 1 % spikes add +-U(5, 15): pinned through the series' seeded sums
    assert float(np.nansum(y)) == pytest.approx(LEVELS_SUM, rel=1e-12)
    assert float(np.nansum(np.abs(y))) == pytest.approx(LEVELS_ABS_SUM, rel=1e-12)
    trend = realistic_series("trend", seed=0)
    assert trend.changepoints == [120, 260, 390] and trend.y.shape == (500,)
    assert float(np.nansum(trend.y)) == pytest.approx(TREND_SUM, rel=1e-12)
    with pytest.raises(ValueError, match=re.escape("unknown series kind 'x'")):
        realistic_series("x")


LEVELS_SUM = 563.484926122616
LEVELS_ABS_SUM = 1710.123071946486
TREND_SUM = -3.1018987211065223


def test_the_untied_m_step_is_per_regime_least_squares():
    from sa_agents.situation.switching_em import _m_step

    rng = np.random.default_rng(4)
    Z = np.hstack([rng.normal(size=(60, 2)), np.ones((60, 1))])
    labels = np.repeat([0, 1], 30)
    Y = rng.normal(size=(60, 2))
    gamma = np.eye(2)[labels]
    coefs, covs = _m_step(Z, Y, gamma, False, 0.0, np.zeros((2, 2)), 0.0)
    for k in range(2):
        Zk, Yk = Z[labels == k], Y[labels == k]
        want = np.linalg.lstsq(Zk, Yk, rcond=None)[0]
        np.testing.assert_allclose(coefs[k], want, rtol=1e-10, atol=1e-12)
        R = Yk - Zk @ want
        np.testing.assert_allclose(covs[k], R.T @ R / 30, rtol=1e-9)


def _dyn(**kw):
    from sa_agents.situation.dynamics_identifier import DynamicsIdentifier

    return DynamicsIdentifier(6, 3, **kw)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"hazard_lambda": 1.0}, "hazard_lambda must be finite > 1.0, got 1.0"),
        ({"novelty": float("nan")}, "novelty must be finite, got nan"),
        ({"stickiness": -0.5}, "stickiness must be finite >= 0.0, got -0.5"),
        ({"n_situations": 9}, "n_situations must be in [1, max_situations=8]"),
        ({"prior_strength": 0.0}, "prior_strength must be finite > 0.0, got 0.0"),
    ],
    ids=["hazard", "novelty", "stickiness", "n_situations", "prior_strength"],
)
def test_dynamics_identifier_settings_are_checked_with_their_bound(kw, message):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        _dyn(**kw)


def test_dynamics_identifier_reset_answer_and_its_detectors_run_length_cap():
    ident = _dyn(n_situations=8, max_run_length=17, warmup=40)  # n_situations may equal the max
    start = ident.reset_step()
    assert (start.id, start.distance, start.changepoint, start.run_length) == (-1, np.inf, False, 0)
    for x in np.random.default_rng(0).normal(size=(45, 6)):
        ident.step(x)
    assert ident.detector is not None and ident.detector.max_run_length == 17


def test_a_dynamics_identifier_file_without_its_config_is_named_invalid(tmp_path):
    from sa_agents.situation.dynamics_identifier import FORMAT, VERSION, DynamicsIdentifier
    from sa_agents.util import save_npz_atomic

    path = save_npz_atomic(tmp_path / "x.npz", {"format": FORMAT, "version": VERSION, "dim": 6}, {})
    with pytest.raises(ValueError, match=f"^{re.escape(f'{path} is not a valid')} .*'config'$"):
        DynamicsIdentifier.load(path)


def test_a_library_without_its_arrays_names_the_missing_ones():
    from sa_agents.situation.dynamics_library import ARRAY_KEYS, DynamicsLibrary
    from sa_agents.situation.regression import MatrixNormalInverseWishart

    sysm = switching_linear_system(n=200, seed=0)
    prior = MatrixNormalInverseWishart.from_data(sysm.X, sysm.n_inputs)
    with pytest.raises(
        ValueError, match=f"^{re.escape(f'library arrays lack {list(ARRAY_KEYS)}')}$"
    ):
        DynamicsLibrary.from_arrays(prior, {})


def test_mniw_from_data_takes_two_samples_and_its_differenced_intercept_is_the_mean_residual():
    from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW

    sysm = switching_linear_system(n=300, seed=2)
    ni = sysm.n_inputs
    assert MNIW.from_data(sysm.X[:2], ni).dim == sysm.X.shape[1]
    with pytest.raises(ValueError, match="^from_data needs at least 2 samples, got 1$"):
        MNIW.from_data(sysm.X[:1], ni)
    prior = MNIW.from_data(sysm.X, ni, differences=True)
    Z, Y = sysm.X[:, :ni], sysm.X[:, ni:]
    np.testing.assert_allclose(prior.M[-1], np.mean(Y - Z @ prior.M[:-1], axis=0), atol=1e-12)


def test_switching_stream_of_one_segment_is_one_situation():
    from sa_agents.situation.synthetic import switching_stream

    s = switching_stream(d=3, seed=0, n_segments=1)
    assert len(np.unique(s.labels)) == 1 and len(s.X) == len(s.labels)
