"""Exact behaviour of ``sa_agents.situation`` that the mutation run at 4c712f5 found unpinned.

One test per surviving mutant of the sample of 100 (``results/mutation/survivors.md``, the
section for 4c712f5): the uncapped run lengths of the offline segmentation, the parameter
names in the identifier's errors, the log-MGF symbol's expected noise, the newest vectors
kept by the buffer, ``end_run`` before the prior exists, the library's length check,
``load_identifier``'s training flag, the symbol size of the paper identifier's encodings,
the step that a zero-likelihood error names, the online filter's fallback, the settings
reaching the oracle identifier, the EM's iteration count and its single-regime fit, the
synthetic stream's default length and the dtype of a restored symbol.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import invwishart

from sa_agents.situation import SituationIdentifier, TransitionFeaturizer
from sa_agents.situation.bocd import MultivariateBOCD
from sa_agents.situation.config import PaperConfig
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.dynamics_library import DynamicsLibrary
from sa_agents.situation.hmm import OnlineFilter, forward_filter
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.oracle import oracle_identifier
from sa_agents.situation.registry import load_identifier
from sa_agents.situation.switching_em import fit_switching_regression
from sa_agents.situation.synthetic import switching_linear_system
from sa_agents.situation.tracker import SituationTracker
from sa_envs.core import GROUND_STATE_LAYOUT


def _small_identifier(**kw) -> DynamicsIdentifier:
    """A 3-entry vector (2 regressors, 1 target) with the prior built after 4 vectors."""
    return DynamicsIdentifier(3, 2, warmup=4, refit_every=0, **kw)


def test_offline_segmentation_has_no_run_length_cap():
    # 400 rows of one regime: the MAP path is a single segment. With the online detector's
    # cap of 300 run lengths the Viterbi path would have to start a segment within the last
    # 300 rows.
    rng = np.random.default_rng(3)
    X = rng.normal(size=(400, 1))
    det = MultivariateBOCD(NormalWishart.from_data(X), hazard_lambda=60.0)
    assert det.max_run_length == 300
    assert det.segment(X) == []


@pytest.mark.parametrize("name", ["merge_below", "unknown_penalty"])
def test_a_negative_penalty_is_rejected_by_its_own_name(name):
    with pytest.raises(ValueError) as err:
        _small_identifier(**{name: -1.0})
    assert str(err.value) == f"{name} must be finite >= 0.0, got -1.0"


def test_the_logmgf_symbol_uses_the_inverse_wishart_mean_noise():
    rng = np.random.default_rng(0)
    n = 120
    Z = rng.normal(size=(n, 2))
    labels = (np.arange(n) >= 60).astype(int)
    y = Z @ np.array([0.5, -0.3]) + np.where(labels == 1, 2.0, 0.0) + 0.3 * rng.normal(size=n)
    X = np.column_stack([Z, y])
    ident = oracle_identifier(X, labels, 3, 2, symbol="logmgf")
    lib = ident.library
    t = 0.1  # the symbol's direction, the same in every output
    for k, e in enumerate(lib.entries):
        assert e.nu > 3.0  # nu - q - 1 > 1: the floor of the denominator is not reached
        mean_noise = invwishart(df=e.nu, scale=e.Psi).mean()  # Psi / (nu - q - 1)
        want = lib.biases()[k].sum() * t + 0.5 * t * t * float(np.sum(mean_noise))
        assert ident.symbol_of(k) == pytest.approx([want], rel=1e-12, abs=1e-15)


def test_the_buffer_keeps_the_newest_vectors_when_full():
    ident = _small_identifier(buffer_size=5)
    rows = [np.array([i, 2.0 * i + 1.0, 0.5 * i]) for i in range(12)]
    for r in rows:
        ident.step(r)
    np.testing.assert_array_equal(np.array(ident._buffer), np.array(rows[-5:]))
    assert ident._buffer_episodes == [0] * 5


def test_end_run_before_the_prior_exists_creates_nothing():
    ident = _small_identifier()
    ident.step(np.array([0.0, 1.0, 2.0]))
    assert ident.end_run() is None


def test_library_arrays_of_unequal_lengths_are_rejected_with_a_message():
    ident = _small_identifier()
    rng = np.random.default_rng(1)
    for r in rng.normal(size=(30, 3)):
        ident.step(r)
    ident.library.add_run(rng.normal(size=(20, 3)))
    arrays = ident.library.to_arrays()
    arrays["entry_support"] = arrays["entry_support"][:0]
    with pytest.raises(ValueError, match="^library arrays have inconsistent lengths$"):
        DynamicsLibrary.from_arrays(ident.prior, arrays)


def test_load_identifier_loads_a_filter_identifier_in_training_when_asked(tmp_path):
    ident = _small_identifier()
    for r in np.random.default_rng(2).normal(size=(10, 3)):
        ident.step(r)
    path = ident.save(tmp_path / "ident.npz")
    assert load_identifier(path, training=True).training is True
    assert load_identifier(path).training is False


@pytest.mark.parametrize(
    "settings, dim",
    [
        ({"symbol": "logmgf_multi"}, 4),  # n_directions defaults to 4
        ({"symbol": "logmgf_multi", "symbol_kwargs": {"n_directions": 3}}, 3),
        ({"symbol": "onehot"}, 16),  # max_situations defaults to 16
        ({"symbol": "logmgf"}, 1),
    ],
)
def test_symbol_dim_of_the_paper_identifier_follows_its_encoding(settings, dim):
    assert PaperConfig(**settings).symbol_dim() == dim
    assert SituationIdentifier(5, **settings).symbol_dim == dim


def test_a_zero_likelihood_error_names_the_first_such_step():
    L = np.zeros((5, 2))
    L[3] = -np.inf
    L[4] = -np.inf
    with pytest.raises(FloatingPointError, match="^step 3: every situation gives the data"):
        forward_filter(L, np.eye(2))


def test_an_unexplained_step_keeps_the_online_filters_prediction():
    f = OnlineFilter(switch_prob=0.1)
    np.testing.assert_allclose(f.step([-np.inf, -np.inf]), [0.5, 0.5])  # fresh: uniform
    f.reset()
    np.testing.assert_allclose(f.step([0.0, np.log(3.0)]), [0.25, 0.75])
    # stay with 0.9, switch with 0.1: [0.9 * 0.25 + 0.1 * 0.75, 0.9 * 0.75 + 0.1 * 0.25]
    np.testing.assert_allclose(f.step([-np.inf, -np.inf]), [0.3, 0.7], rtol=1e-12)


def test_the_oracle_identifier_takes_the_settings_it_is_given():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(60, 3))
    labels = np.repeat([0, 1], 30)
    ident = oracle_identifier(
        X, labels, 3, 2, hazard_lambda=77.0, max_situations=5, symbol="onehot", confirm=7
    )
    c = ident.config
    assert (c.hazard_lambda, c.max_situations, c.symbol, c.confirm) == (
        77.0,
        5,
        "onehot",
        7,
    )
    assert ident.symbol_dim == 5 and ident.symbol_of(1).tolist() == [0, 1, 0, 0, 0]


def _switching_rows(n=200):
    rng = np.random.default_rng(5)
    Z = rng.normal(size=(n, 2))
    y = Z @ np.array([1.0, -0.5]) + 0.1 * rng.normal(size=n)
    return np.column_stack([Z, y])


def test_em_runs_exactly_the_iterations_asked_for_without_convergence():
    fit = fit_switching_regression(_switching_rows(), 2, 2, iterations=3, tol=0.0)
    assert fit.iterations == 3


def test_em_accepts_a_single_regime():
    X = _switching_rows()
    fit = fit_switching_regression(X, 2, 1, iterations=5)
    assert len(fit.library) == 1
    np.testing.assert_array_equal(fit.responsibilities, np.ones((len(X), 1)))
    np.testing.assert_array_equal(fit.transition, [[1.0]])
    with pytest.raises(ValueError, match="n_regimes must be >= 1, got 0"):
        fit_switching_regression(X, 2, 0)


def test_the_switching_linear_system_has_3000_rows_by_default():
    s = switching_linear_system()
    assert s.X.shape == (3000, 6) and s.labels.shape == (3000,)
    np.testing.assert_array_equal(s.episodes, np.arange(3000) // 400)


def test_a_restored_symbol_is_float64_whatever_it_was_given_as():
    tracker = SituationTracker(
        TransitionFeaturizer(GROUND_STATE_LAYOUT, 2), SituationIdentifier(26, symbol="onehot")
    )
    tracker.restore(1, [0, 1, 0])
    assert tracker.current.symbol.dtype == np.float64
    assert tracker.current.symbol.tolist() == [0.0, 1.0, 0.0]
