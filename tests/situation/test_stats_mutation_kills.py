"""Behaviour of ``sa_agents.situation.stats`` that its mutation run found unpinned.

``shrunk_covariance``: its defaults (shrinkage 0.1, floor 1e-6) against a hand computation,
the name ``X`` in the shape message, the one-sample boundary and the zero-sample message,
the closed ends of ``shrinkage``'s interval and the open one of ``min_variance`` with their
messages. ``student_t_logpdf``: a scalar for one vector, an array for a batch, values against
``scipy.stats.multivariate_t``. Mutant numbers refer to ``x_<function>__mutmut_N``.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy import stats as sps

from sa_agents.situation.stats import shrunk_covariance, student_t_logpdf


def _raises(message: str):
    """``pytest.raises(ValueError)`` matching the whole ``message`` exactly."""
    return pytest.raises(ValueError, match="^" + re.escape(message) + "$")


_X = np.array([[1.0, 2.0], [3.0, 0.0], [2.0, 4.0]])
# Hand computation for _X: mean (2, 2); centred rows (-1, 0), (1, -2), (0, 2);
# MLE S = [[2, -2], [-2, 8]] / 3.
_S = np.array([[2.0, -2.0], [-2.0, 8.0]]) / 3.0


# --- shrunk_covariance ------------------------------------------------------------------------


def test_shrunk_covariance_defaults_are_a_tenth_and_1e_6():
    """Default shrinkage 0.1 and floor 1e-6 (mutants 1, 2)."""
    expected = np.array(
        [[2.0 / 3.0 + 1e-6, -0.9 * 2.0 / 3.0], [-0.9 * 2.0 / 3.0, 8.0 / 3.0 + 1e-6]]
    )
    np.testing.assert_allclose(shrunk_covariance(_X), expected, rtol=1e-13, atol=0.0)


def test_shrunk_covariance_explicit_arguments_match_the_formula():
    """``(1 - a) S + a diag(S) + m I`` on a 3 x 2 X."""
    a, m = 0.25, 0.5
    expected = (1 - a) * _S + a * np.diag(np.diag(_S)) + m * np.eye(2)
    out = shrunk_covariance(_X, shrinkage=a, min_variance=m)
    assert out.shape == (2, 2)
    assert out.dtype == np.float64
    np.testing.assert_allclose(out, expected, rtol=1e-13, atol=0.0)


@pytest.mark.parametrize(
    "X, message",
    [
        (np.array([1.0, 2.0, 3.0]), "X must be 2-D, got shape (3,)"),
        (np.array([[1.0, np.inf]]), "X has non-finite entries (NaN or inf)"),
    ],
)
def test_shrunk_covariance_names_X_in_its_messages(X, message):
    """The input check names the argument ``X`` (mutants 5, 9, 10)."""
    with _raises(message):
        shrunk_covariance(X)


def test_shrunk_covariance_rejects_zero_samples_with_its_message():
    """Zero rows (but columns) raise "need at least one sample" (mutants 11, 14, 15, 16)."""
    with _raises("need at least one sample"):
        shrunk_covariance(np.zeros((0, 3)))


def test_shrunk_covariance_accepts_zero_columns():
    """Rows but no columns: an empty (0, 0) covariance, not the sample error (mutant 11)."""
    out = shrunk_covariance(np.zeros((2, 0)))
    assert out.shape == (0, 0)


def test_shrunk_covariance_accepts_one_sample():
    """One sample: S = 0, so the result is the floor times the identity (mutants 12, 13)."""
    out = shrunk_covariance(np.array([[5.0, -1.0, 2.0]]), shrinkage=0.3, min_variance=0.01)
    np.testing.assert_array_equal(out, 0.01 * np.eye(3))


def test_shrunk_covariance_shrinkage_zero_is_accepted():
    """``shrinkage = 0`` (closed lower end): S plus the floor (mutant 19)."""
    out = shrunk_covariance(_X, shrinkage=0.0, min_variance=1e-3)
    np.testing.assert_allclose(out, _S + 1e-3 * np.eye(2), rtol=1e-13, atol=0.0)


def test_shrunk_covariance_shrinkage_one_is_accepted():
    """``shrinkage = 1`` (closed upper end) gives the diagonal only."""
    out = shrunk_covariance(_X, shrinkage=1.0, min_variance=1e-3)
    np.testing.assert_allclose(out, np.diag(np.diag(_S)) + 1e-3 * np.eye(2), rtol=1e-13, atol=0)


@pytest.mark.parametrize("shrinkage", [1.5, 1.0000001, -1e-9])
def test_shrunk_covariance_rejects_shrinkage_outside_unit_interval(shrinkage):
    """Just above 1, well above 1 and just below 0 raise, with the value (mutants 21, 22)."""
    with _raises(f"shrinkage must be in [0, 1], got {shrinkage}"):
        shrunk_covariance(_X, shrinkage=shrinkage)


@pytest.mark.parametrize("min_variance", [0.0, -1.0, float("nan"), float("inf")])
def test_shrunk_covariance_rejects_non_positive_or_non_finite_min_variance(min_variance):
    """A zero, negative or non-finite floor raises, with the value (mutants 23, 25). NaN
    and inf were accepted once and gave an all-NaN or all-inf covariance."""
    with _raises(f"min_variance must be positive and finite, got {min_variance}"):
        shrunk_covariance(_X, min_variance=min_variance)


def test_shrunk_covariance_smallest_positive_floor_is_accepted():
    out = shrunk_covariance(_X, shrinkage=0.0, min_variance=5e-324)
    np.testing.assert_allclose(out, _S, rtol=1e-13, atol=0.0)


# --- student_t_logpdf -------------------------------------------------------------------------


def _t_args():
    rng = np.random.default_rng(0)
    d = 3
    A = rng.standard_normal((d, d))
    shape = A @ A.T + d * np.eye(d)
    loc = rng.standard_normal(d)
    return d, 4.5, loc, shape


def test_student_t_logpdf_one_vector_gives_a_scalar():
    """A 1-D ``x`` gives a 0-d value, not a length-1 array (mutants 49, 51)."""
    d, df, loc, shape = _t_args()
    x = np.array([0.3, -1.0, 2.0])
    out = student_t_logpdf(x, df, loc, np.linalg.cholesky(shape))
    assert np.ndim(out) == 0
    ref = sps.multivariate_t(loc=loc, shape=shape, df=df).logpdf(x)
    assert out == pytest.approx(float(ref), rel=1e-12)


def test_student_t_logpdf_batch_gives_an_array_matching_scipy():
    """A (n, d) ``x`` gives shape (n,), each value equal to scipy's."""
    d, df, loc, shape = _t_args()
    x = np.random.default_rng(1).standard_normal((5, d))
    out = student_t_logpdf(x, df, loc, np.linalg.cholesky(shape))
    assert out.shape == (5,)
    ref = sps.multivariate_t(loc=loc, shape=shape, df=df).logpdf(x)
    np.testing.assert_allclose(out, ref, rtol=1e-12)


def test_student_t_logpdf_batch_of_one_keeps_its_axis():
    """A (1, d) ``x`` gives shape (1,), not a scalar."""
    d, df, loc, shape = _t_args()
    out = student_t_logpdf(np.zeros((1, d)), df, loc, np.linalg.cholesky(shape))
    assert out.shape == (1,)
