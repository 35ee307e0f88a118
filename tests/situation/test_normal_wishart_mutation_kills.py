"""Behaviour of ``sa_agents.situation.normal_wishart`` that its mutation run found unpinned.

The argument names in the input checks' messages, the tolerances of the symmetry check (one
case just inside and one just outside each), the ``nu`` and sample-count boundaries with their
messages, the ``"sample"`` path of ``from_data`` against a hand computation, ``logpdf``'s cast
to float64 and its shape check, and the save/load round trip through ``state``/``from_state``.
Mutant numbers refer to ``xǁNormalWishartǁ<method>__mutmut_N``.
"""

from __future__ import annotations

import re
from fractions import Fraction

import numpy as np
import pytest

from sa_agents.situation.normal_wishart import NormalWishart


def _raises(message: str):
    """``pytest.raises(ValueError)`` matching the whole ``message`` exactly."""
    return pytest.raises(ValueError, match="^" + re.escape(message) + "$")


def _nw(d: int = 3, kappa: float = 1.0, nu: float = 5.0) -> NormalWishart:
    return NormalWishart(np.zeros(d), kappa, nu, np.eye(d))


# --- __init__: argument names in the messages -------------------------------------------------


@pytest.mark.parametrize(
    "mu, message",
    [
        (np.zeros((3, 1)), "mu must be a 1-D vector, got shape (3, 1)"),
        (np.array([0.0, np.nan, 0.0]), "mu has non-finite entries (NaN or inf)"),
    ],
)
def test_init_names_mu_in_its_messages(mu, message):
    """__init__ 3, 6, 7."""
    with _raises(message):
        NormalWishart(mu, 1.0, 5.0, np.eye(3))


@pytest.mark.parametrize(
    "scale, message",
    [
        (np.ones(3), "scale must be 2-D, got shape (3,)"),
        (np.eye(3)[:, :2], "scale must have 3 columns, got shape (3, 2)"),
        (np.diag([1.0, np.inf, 1.0]), "scale has non-finite entries (NaN or inf)"),
    ],
)
def test_init_names_scale_in_its_messages(scale, message):
    """__init__ 13, 17, 18."""
    with _raises(message):
        NormalWishart(np.zeros(3), 1.0, 5.0, scale)


def test_init_positive_definite_message_is_exact():
    """__init__ 43."""
    with _raises("scale must be positive definite"):
        NormalWishart(np.zeros(2), 1.0, 5.0, np.diag([1.0, -1.0]))


# --- __init__: symmetry tolerances ------------------------------------------------------------


def _with_asymmetry(base: np.ndarray, eps: float) -> np.ndarray:
    """``base`` with ``eps`` added to its (0, 1) entry only."""
    s = base.copy()
    s[0, 1] += eps
    return s


def test_symmetry_rtol_is_1e_8_of_the_entry():
    """__init__ 26 (rtol dropped: 1e-5), 27 (atol 1e-8), 28 (rtol ~1), 38 (message).

    Off-diagonal 0.5, |scale| max 1: the tolerance is 1e-10 + 1e-8 * 0.5 = 5.1e-9.
    """
    base = np.array([[1.0, 0.5], [0.5, 1.0]])
    inside = NormalWishart(np.zeros(2), 1.0, 5.0, _with_asymmetry(base, 4e-9))
    np.testing.assert_array_equal(inside.scale[0, 1], inside.scale[1, 0])
    assert inside.scale[0, 1] == 0.5 * (0.5 + (0.5 + 4e-9))
    with _raises("scale must be symmetric"):
        NormalWishart(np.zeros(2), 1.0, 5.0, _with_asymmetry(base, 6e-9))
    with _raises("scale must be symmetric"):  # a big asymmetry between two nonzero entries
        NormalWishart(np.zeros(2), 1.0, 5.0, _with_asymmetry(base, 0.1))


def test_symmetry_atol_is_1e_10_when_the_scale_is_at_most_one():
    """__init__ 27 (atol dropped: 1e-8), 35 (max(2, ...): 2e-10).

    A zero off-diagonal pair, so only atol counts; |scale| max 1 gives atol 1e-10.
    """
    base = np.eye(2)
    NormalWishart(np.zeros(2), 1.0, 5.0, _with_asymmetry(base, 0.9e-10))
    with _raises("scale must be symmetric"):
        NormalWishart(np.zeros(2), 1.0, 5.0, _with_asymmetry(base, 1.5e-10))
    with _raises("scale must be symmetric"):
        NormalWishart(np.zeros(2), 1.0, 5.0, _with_asymmetry(base, 5e-9))


def test_symmetry_atol_grows_with_the_largest_entry():
    """__init__ 29 (atol divided by max|scale| instead of multiplied).

    |scale| max 100: atol = 1e-8, so 9e-9 on a zero pair is accepted, 1.1e-8 rejected.
    """
    base = 100.0 * np.eye(2)
    NormalWishart(np.zeros(2), 1.0, 5.0, _with_asymmetry(base, 9e-9))
    with _raises("scale must be symmetric"):
        NormalWishart(np.zeros(2), 1.0, 5.0, _with_asymmetry(base, 1.1e-8))


# --- __init__: the nu boundary ----------------------------------------------------------------


def test_init_nu_must_exceed_d_minus_one_exactly():
    """__init__ 57 (nu >= d - 1), 58 (nu > d + 1), 61, 62 (the number in the message)."""
    with _raises("nu must exceed d - 1 = 2 for a proper predictive, got 2.0"):
        NormalWishart(np.zeros(3), 1.0, 2.0, np.eye(3))
    just_above = float(np.nextafter(2.0, 3.0))
    assert NormalWishart(np.zeros(3), 1.0, just_above, np.eye(3)).nu == just_above
    assert NormalWishart(np.zeros(3), 1.0, 3.0, np.eye(3)).nu == 3.0
    with _raises("nu must exceed d - 1 = 0 for a proper predictive, got -0.5"):
        NormalWishart(np.zeros(1), 1.0, -0.5, np.eye(1))


# --- expected_covariance ----------------------------------------------------------------------


def test_expected_covariance_needs_nu_above_d_plus_one():
    """expected_covariance 1 (<), 2 (d - 1), 3 (d + 2), 4-7 (message)."""
    with _raises("E[Sigma] is infinite for nu <= d + 1"):
        _nw(3, nu=4.0).expected_covariance()
    with _raises("E[Sigma] is infinite for nu <= d + 1"):
        _nw(3, nu=3.0).expected_covariance()
    just_above = float(np.nextafter(4.0, 5.0))
    np.testing.assert_array_equal(
        _nw(3, nu=just_above).expected_covariance(), np.eye(3) / (just_above - 4.0)
    )
    np.testing.assert_array_equal(_nw(3, nu=4.5).expected_covariance(), 2.0 * np.eye(3))
    np.testing.assert_array_equal(_nw(3, nu=5.0).expected_covariance(), np.eye(3))


# --- from_data --------------------------------------------------------------------------------


def test_from_data_names_X_in_its_messages():
    """from_data 14, 18, 19."""
    with _raises("X must be 2-D, got shape (5,)"):
        NormalWishart.from_data(np.zeros(5))
    with _raises("X has non-finite entries (NaN or inf)"):
        NormalWishart.from_data(np.array([[0.0, 1.0], [np.nan, 2.0], [1.0, 1.0]]))


def test_from_data_takes_two_samples_but_not_one():
    """from_data 21 (n <= 2), 22 (n < 3), 23 (message)."""
    X = np.array([[0.0, 1.0], [2.0, -1.0]])
    prior = NormalWishart.from_data(X)
    np.testing.assert_array_equal(prior.mu, [1.0, 0.0])
    # one successive difference (2, -2): variances 0.5 * 4 = 2, times nu - d - 1 = 7 - 3 = 4
    np.testing.assert_allclose(prior.scale, (2.0 + 1e-6) * 4.0 * np.eye(2), rtol=1e-14)
    with _raises("from_data needs at least 2 samples, got 1"):
        NormalWishart.from_data(X[:1])
    with _raises("from_data needs at least 2 samples, got 0"):
        NormalWishart.from_data(np.zeros((0, 2)))


def test_from_data_uses_an_explicit_nu():
    """from_data 26 (nu always 3d + 1), 33 (float(None))."""
    X = np.random.default_rng(0).normal(size=(10, 3))
    prior = NormalWishart.from_data(X, nu=7.5)
    assert prior.nu == 7.5
    default = NormalWishart.from_data(X)
    assert default.nu == 10.0
    # the same E[Sigma] whatever nu: the scale is E[Sigma] (nu - d - 1)
    np.testing.assert_allclose(prior.scale, default.scale * 3.5 / 6.0, rtol=1e-14)


def test_from_data_nu_boundary_is_d_plus_one():
    """from_data 34 (<), 35 (d - 1), 36 (d + 2), 37-39 (message)."""
    X = np.random.default_rng(1).normal(size=(8, 3))
    with _raises("from_data needs a finite nu > d + 1 = 4 so E[Sigma] exists, got 4.0"):
        NormalWishart.from_data(X, nu=4)
    with _raises("from_data needs a finite nu > d + 1 = 4 so E[Sigma] exists, got 3.0"):
        NormalWishart.from_data(X, nu=3.0)
    just_above = float(np.nextafter(4.0, 5.0))
    assert NormalWishart.from_data(X, nu=just_above).nu == just_above
    assert NormalWishart.from_data(X, nu=4.5).nu == 4.5
    assert NormalWishart.from_data(X, nu=5.0).nu == 5.0


@pytest.mark.parametrize("nu", [np.inf, np.nan])
def test_from_data_rejects_a_non_finite_nu_by_name(nu):
    """A nu of inf or NaN used to pass the bound and fail later as a non-finite scale."""
    X = np.random.default_rng(1).normal(size=(8, 3))
    with _raises(f"from_data needs a finite nu > d + 1 = 4 so E[Sigma] exists, got {nu}"):
        NormalWishart.from_data(X, nu=nu)


@pytest.mark.parametrize("scale_from", ["differences", "sample"])
def test_from_data_checks_shrinkage_and_floor_on_either_path(scale_from):
    """The default path ignores shrinkage, but a shrinkage of 7 is still a caller's mistake;
    a zero or negative floor would make the scale singular on either path."""
    X = np.random.default_rng(1).normal(size=(8, 3))
    with _raises("shrinkage must be in [0, 1], got 7.0"):
        NormalWishart.from_data(X, shrinkage=7.0, scale_from=scale_from)
    with _raises("shrinkage must be in [0, 1], got nan"):
        NormalWishart.from_data(X, shrinkage=float("nan"), scale_from=scale_from)
    for outside in (np.nextafter(1.0, 2.0), np.nextafter(0.0, -1.0)):  # the bounds exactly
        with _raises(f"shrinkage must be in [0, 1], got {outside}"):
            NormalWishart.from_data(X, shrinkage=outside, scale_from=scale_from)
    for bad in (0.0, -1e-3, float("inf")):
        with _raises(f"min_variance must be positive and finite, got {bad}"):
            NormalWishart.from_data(X, min_variance=bad, scale_from=scale_from)
    for edge in (0.0, 1.0):
        NormalWishart.from_data(X, shrinkage=edge, scale_from=scale_from)


def test_restored_prior_computes_the_same_densities_from_a_slightly_asymmetric_scale():
    """The Cholesky factor is that of the stored (symmetrised) scale, so state() and
    from_state() round-trip the densities exactly, not to the asymmetry's 1e-8."""
    d = 3
    rng = np.random.default_rng(5)
    A = rng.normal(size=(d, d))
    scale = A @ A.T + d * np.eye(d)
    scale[0, 1] += 5e-9 * abs(scale[0, 1])  # inside the symmetry tolerance
    nw = NormalWishart(np.zeros(d), 0.5, 6.0, scale)
    back = NormalWishart.from_state(*nw.state())
    x = rng.normal(size=(4, d))
    np.testing.assert_array_equal(back.logpdf(x), nw.logpdf(x))
    assert back.log_normalizer() == nw.log_normalizer()
    sym = 0.5 * (scale + scale.T)
    np.testing.assert_array_equal(nw._chol, np.linalg.cholesky(sym))


def test_from_data_sample_scale_uses_the_given_shrinkage_and_floor():
    """from_data 68 (shrinkage not passed: 0.1), 69 (min_variance not passed: 1e-6)."""
    rng = np.random.default_rng(2)
    X = rng.normal(size=(6, 3)) @ np.array([[1.0, 0.4, 0.0], [0.0, 1.0, 0.7], [0.0, 0.0, 1.0]])
    prior = NormalWishart.from_data(
        X, kappa=0.25, nu=8.0, shrinkage=0.3, min_variance=0.01, scale_from="sample"
    )
    C = X - X.mean(axis=0)
    S = C.T @ C / 6.0
    cov = 0.7 * S + 0.3 * np.diag(np.diag(S)) + 0.01 * np.eye(3)
    np.testing.assert_allclose(prior.scale, cov * (8.0 - 3.0 - 1.0), rtol=1e-12)
    np.testing.assert_allclose(prior.mu, X.mean(axis=0), rtol=1e-14)
    assert prior.kappa == 0.25
    # the default shrinkage of from_data is 1 (diagonal), not shrunk_covariance's 0.1
    diag = NormalWishart.from_data(X, nu=8.0, scale_from="sample")
    np.testing.assert_allclose(
        diag.scale, (np.diag(np.diag(S)) + 1e-6 * np.eye(3)) * 4.0, rtol=1e-12
    )


# --- update / update_batch / log_marginal_likelihood: messages --------------------------------


@pytest.mark.parametrize(
    "x, message",
    [
        (np.zeros((1, 3)), "x must be a 1-D vector, got shape (1, 3)"),
        (np.zeros(4), "x must have length 3, got 4"),
        (np.array([0.0, np.inf, 0.0]), "x has non-finite entries (NaN or inf)"),
    ],
)
def test_update_names_x_in_its_messages(x, message):
    """update 3, 8, 9."""
    with _raises(message):
        _nw(3).update(x)


@pytest.mark.parametrize(
    "X, message",
    [
        (np.zeros(3), "X must be 2-D, got shape (3,)"),
        (np.zeros((4, 2)), "X must have 3 columns, got shape (4, 2)"),
        (np.zeros((0, 2)), "X must have 3 columns, got shape (0, 2)"),
        (np.array([[0.0, 0.0, np.nan]]), "X has non-finite entries (NaN or inf)"),
    ],
)
def test_update_batch_and_evidence_check_X(X, message):
    """update_batch 3 (no column check), 4, 8, 9; log_marginal_likelihood 4, 8, 9."""
    with _raises(message):
        _nw(3).update_batch(X)
    with _raises(message):
        _nw(3).log_marginal_likelihood(X)


def test_update_batch_of_no_rows_is_the_prior_itself():
    prior = _nw(3)
    assert prior.update_batch(np.zeros((0, 3))) is prior


# --- logpdf -----------------------------------------------------------------------------------


def test_logpdf_casts_its_input_to_float64():
    """logpdf 3, 5 (no dtype=float64): inputs that only the cast makes numeric float64.

    Float32 and integer input alone do not tell: numpy promotes them to float64 against the
    float64 mean. Fractions (object dtype), numeric strings and an extended long double do.
    """
    rng = np.random.default_rng(3)
    A = rng.normal(size=(3, 3))
    nw = NormalWishart(rng.normal(size=3), 0.7, 6.5, A @ A.T + 3.0 * np.eye(3))
    ref = np.array([[0.5, -1.25, 2.0], [1.0, 0.0, -3.0]])
    want = nw.logpdf(ref)
    assert want.dtype == np.float64
    # exact rationals: without the cast an object array reaches np.linalg.solve and fails
    fractions = [[Fraction(1, 2), Fraction(-5, 4), Fraction(2)], [Fraction(1), 0, Fraction(-3)]]
    np.testing.assert_array_equal(nw.logpdf(fractions), want)
    assert nw.logpdf(fractions[0]) == want[0]
    # numeric strings convert only through the cast
    np.testing.assert_array_equal(nw.logpdf([["0.5", "-1.25", "2"], ["1", "0", "-3"]]), want)
    # float32 and integer input give exactly the float64 result
    np.testing.assert_array_equal(nw.logpdf(ref.astype(np.float32)), want)
    ints = np.array([[1, 0, -3], [2, 1, 0]])
    np.testing.assert_array_equal(nw.logpdf(ints), nw.logpdf(ints.astype(np.float64)))
    if np.finfo(np.longdouble).eps < np.finfo(np.float64).eps:  # an extended long double
        got = nw.logpdf(ref.astype(np.longdouble))
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize(
    "shape, message",
    [
        ((2, 2, 3), "x must have shape (3,) or (n, 3), got (2, 2, 3)"),
        ((1, 1, 1, 3), "x must have shape (3,) or (n, 3), got (1, 1, 1, 3)"),
        ((2, 2), "x must have shape (3,) or (n, 3), got (2, 2)"),
        ((4,), "x must have shape (3,) or (n, 3), got (4,)"),
        ((), "x must have shape (3,) or (n, 3), got ()"),
    ],
)
def test_logpdf_rejects_other_shapes_with_its_message(shape, message):
    """logpdf 6 (``and``), 11 (ndim > 3)."""
    with _raises(message):
        _nw(3).logpdf(np.zeros(shape))


def test_logpdf_accepts_one_vector_and_a_batch():
    nw = _nw(3)
    one = nw.logpdf(np.zeros(3))
    batch = nw.logpdf(np.zeros((2, 3)))
    assert np.ndim(one) == 0 and batch.shape == (2,)
    np.testing.assert_array_equal(batch, [one, one])


# --- state / from_state -----------------------------------------------------------------------


def _posterior() -> NormalWishart:
    rng = np.random.default_rng(4)
    A = rng.normal(size=(3, 3))
    prior = NormalWishart(rng.normal(size=3), 0.7, 5.5, A @ A.T + np.eye(3))
    return prior.update_batch(rng.normal(size=(4, 3)))


def test_state_holds_every_field_under_its_key():
    """state 1-12."""
    nw = _posterior()
    meta, arrays = nw.state()
    assert meta == {"kind": "normal_wishart", "kappa": 4.7, "nu": 9.5}
    assert sorted(arrays) == ["mu", "scale"]
    np.testing.assert_array_equal(arrays["mu"], nw.mu)
    np.testing.assert_array_equal(arrays["scale"], nw.scale)


def test_from_state_restores_every_field_exactly():
    """from_state 1-16 (a hand-written state and a round trip through ``state``)."""
    mu = np.array([0.5, -1.0])
    scale = np.array([[2.0, 0.3], [0.3, 1.5]])
    nw = NormalWishart.from_state(
        {"kind": "normal_wishart", "kappa": 0.4, "nu": 3.5}, {"mu": mu, "scale": scale}
    )
    np.testing.assert_array_equal(nw.mu, mu)
    np.testing.assert_array_equal(nw.scale, scale)
    assert (nw.kappa, nw.nu) == (0.4, 3.5)

    orig = _posterior()
    back = NormalWishart.from_state(*orig.state())
    np.testing.assert_array_equal(back.mu, orig.mu)
    np.testing.assert_array_equal(back.scale, orig.scale)
    assert (back.kappa, back.nu, back.dim) == (orig.kappa, orig.nu, orig.dim)
    x = np.array([[0.1, -0.2, 0.3], [1.0, 2.0, -1.0]])
    np.testing.assert_array_equal(back.logpdf(x), orig.logpdf(x))
    assert back.log_normalizer() == orig.log_normalizer()
    assert repr(back) == repr(orig) == "NormalWishart(d=3, kappa=4.7, nu=9.5)"
