"""Behaviour of ``sa_agents.situation.regression`` that its mutation run found unpinned.

The argument names in the input checks' messages, the tolerances of the symmetry check (one
case just inside and one just outside each), the ``nu`` and ``n_inputs`` boundaries with their
messages, both paths of ``from_data`` against a hand computation, the cast of ``M`` to float64,
the save/load round trip through ``state``/``from_state``, and the MNIW math against
independent references (the batch posterior in plain numpy, the predictive against
``scipy.stats.multivariate_t``, the evidence of two sequential updates equal to the batch one).
Mutant numbers refer to ``xǁMatrixNormalInverseWishartǁ<method>__mutmut_N``.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy import stats
from scipy.special import multigammaln

from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW


def _raises(message: str):
    """``pytest.raises(ValueError)`` matching the whole ``message`` exactly."""
    return pytest.raises(ValueError, match="^" + re.escape(message) + "$")


def _mniw(n_inputs: int = 2, q: int = 2, nu: float = 5.0) -> MNIW:
    p = n_inputs + 1
    return MNIW(np.zeros((p, q)), np.eye(p), nu, np.eye(q), n_inputs)


def _random_mniw(rng, n_inputs: int = 2, q: int = 2, nu: float = 5.5) -> MNIW:
    p = n_inputs + 1
    A, B = rng.normal(size=(p, p)), rng.normal(size=(q, q))
    return MNIW(rng.normal(size=(p, q)), A @ A.T + np.eye(p), nu, B @ B.T + np.eye(q), n_inputs)


def _with_asymmetry(base: np.ndarray, eps: float) -> np.ndarray:
    """``base`` with ``eps`` added to its (0, 1) entry only."""
    s = base.copy()
    s[0, 1] += eps
    return s


# --- __init__: M ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "M, message",
    [
        (np.zeros((3, 2)), "M must have shape (2, q), got (3, 2)"),
        (np.zeros((1, 2)), "M must have shape (2, q), got (1, 2)"),
        (np.zeros(2), "M must have shape (2, q), got (2,)"),
        (np.zeros((2, 2, 1)), "M must have shape (2, q), got (2, 2, 1)"),
    ],
)
def test_init_rejects_an_M_of_the_wrong_shape_with_its_message(M, message):
    """__init__ 6 (``and``: a 2-D M with the wrong rows, a 1-D M with the right length),
    14-17 (the message and its row count n_inputs + 1)."""
    with _raises(message):
        MNIW(M, np.eye(2), 5.0, np.eye(2), 1)


def test_init_rejects_a_non_finite_M_by_its_message():
    """__init__ 41-44."""
    M = np.zeros((2, 2))
    M[1, 0] = np.nan
    with _raises("M has non-finite entries"):
        MNIW(M, np.eye(2), 5.0, np.eye(2), 1)
    M[1, 0] = -np.inf
    with _raises("M has non-finite entries"):
        MNIW(M, np.eye(2), 5.0, np.eye(2), 1)


def test_init_casts_M_to_float64():
    """__init__ 3, 5 (no dtype=float64: an integer M stays integer)."""
    model = MNIW(np.array([[1, 0], [0, 2], [3, -1]]), np.eye(3), 5.0, np.eye(2), 2)
    assert model.M.dtype == np.float64
    np.testing.assert_array_equal(model.M, [[1.0, 0.0], [0.0, 2.0], [3.0, -1.0]])
    loc = model.predictive(np.array([2.0, 1.0, 0.0, 0.0]))[1]
    assert loc.dtype == np.float64
    np.testing.assert_array_equal(loc, [5.0, 1.0])


# --- __init__: V and Psi, argument names in the messages ------------------------------------


@pytest.mark.parametrize(
    "V, message",
    [
        (np.ones(2), "V must be 2-D, got shape (2,)"),
        (np.eye(3), "V must have 2 columns, got shape (3, 3)"),
        (np.eye(1), "V must have 2 columns, got shape (1, 1)"),
        (np.diag([1.0, np.nan]), "V has non-finite entries (NaN or inf)"),
        (np.ones((3, 2)), "V must be square and symmetric"),
        (np.array([[1.0, 0.5], [0.0, 1.0]]), "V must be square and symmetric"),
        (np.diag([1.0, -1.0]), "V must be positive definite"),
        (np.zeros((2, 2)), "V must be positive definite"),
    ],
)
def test_init_names_V_in_its_messages(V, message):
    """__init__ 21 (no column check), 22, 26, 27 (the name), 45, 46 (the loop's name),
    50 (``and``), 51 (shape[1] != shape[1]: a non-square V), 65, 67 (the messages)."""
    with _raises(message):
        MNIW(np.zeros((2, 2)), V, 5.0, np.eye(2), 1)


@pytest.mark.parametrize(
    "Psi, message",
    [
        (np.ones(2), "Psi must be 2-D, got shape (2,)"),
        (np.eye(3), "Psi must have 2 columns, got shape (3, 3)"),
        (np.diag([np.inf, 1.0]), "Psi has non-finite entries (NaN or inf)"),
        (np.ones((3, 2)), "Psi must be square and symmetric"),
        (np.array([[1.0, 0.0], [0.5, 1.0]]), "Psi must be square and symmetric"),
        (np.diag([-1.0, 1.0]), "Psi must be positive definite"),
    ],
)
def test_init_names_Psi_in_its_messages(Psi, message):
    """__init__ 30 (no column check), 31, 35-37 (the name), 47-49 (the loop's name),
    50, 51, 65, 67."""
    with _raises(message):
        MNIW(np.zeros((2, 2)), np.eye(2), 5.0, Psi, 1)


# --- __init__: symmetry tolerances ------------------------------------------------------------


@pytest.mark.parametrize("which", ["V", "Psi"])
def test_symmetry_rtol_is_1e_8_of_the_entry(which):
    """__init__ 61 (rtol dropped: 1e-5), 62 (atol 1e-8), 63 (rtol ~1).

    Off-diagonal 0.5: the tolerance is 1e-12 + 1e-8 * 0.5, about 5e-9.
    """
    base = np.array([[1.0, 0.5], [0.5, 1.0]])

    def build(A):
        if which == "V":
            return MNIW(np.zeros((2, 2)), A, 5.0, np.eye(2), 1)
        return MNIW(np.zeros((2, 2)), np.eye(2), 5.0, A, 1)

    inside = build(_with_asymmetry(base, 4e-9))
    kept = getattr(inside, which)
    assert kept[0, 1] == kept[1, 0] == 0.5 * (0.5 + (0.5 + 4e-9))
    for eps in (6e-9, 1e-6, 0.1):
        with _raises(f"{which} must be square and symmetric"):
            build(_with_asymmetry(base, eps))


@pytest.mark.parametrize("which", ["V", "Psi"])
def test_symmetry_atol_is_1e_12(which):
    """__init__ 62 (atol dropped: 1e-8), 64 (atol ~1): a zero off-diagonal pair, where only
    atol counts."""

    def build(A):
        if which == "V":
            return MNIW(np.zeros((2, 2)), A, 5.0, np.eye(2), 1)
        return MNIW(np.zeros((2, 2)), np.eye(2), 5.0, A, 1)

    build(_with_asymmetry(np.eye(2), 0.9e-12))
    for eps in (1.5e-12, 5e-9, 0.5):
        with _raises(f"{which} must be square and symmetric"):
            build(_with_asymmetry(np.eye(2), eps))


# --- __init__: the nu boundary ----------------------------------------------------------------


def test_init_nu_must_exceed_q_minus_one_exactly():
    """__init__ 71 (``or``: inf and a too-small finite nu accepted), 73 (>=), 74 (q + 1),
    75 (q - 2), 76-78 (the message and its number)."""
    for nu in (1.0, 0.5, -3.0, np.inf, -np.inf, np.nan):
        with _raises(f"nu must exceed q - 1 = 1, got {float(nu)}"):
            _mniw(2, 2, nu)
    just_above = float(np.nextafter(1.0, 2.0))
    assert _mniw(2, 2, just_above).nu == just_above
    assert _mniw(2, 2, 2.0).nu == 2.0
    assert _mniw(2, 2, 3.0).nu == 3.0
    with _raises("nu must exceed q - 1 = 2, got 2.0"):
        _mniw(1, 3, 2)
    assert _mniw(1, 3, 2.5).nu == 2.5


# --- from_data --------------------------------------------------------------------------------


def _data(rng, n: int = 12, n_inputs: int = 2, q: int = 2, scale: float = 0.3) -> np.ndarray:
    """Inputs of small scale (so the mean diagonal of Z'Z/n and of dZ'dZ/m is below 1: the
    1e-12 floor of the ridge is not replaced by 1), targets linear in them plus noise."""
    Zin = scale * rng.normal(size=(n, n_inputs))
    B = rng.normal(size=(n_inputs, q))
    Y = Zin @ B + 0.5 + 0.2 * rng.normal(size=(n, q))
    return np.hstack([Zin, Y])


def _pooled_by_hand(X, n_inputs, strength=20.0, nu=None, min_variance=1e-6):
    n = len(X)
    Z = np.hstack([X[:, :n_inputs], np.ones((n, 1))])
    Y = X[:, n_inputs:]
    p, q = Z.shape[1], Y.shape[1]
    G = Z.T @ Z / n
    assert np.mean(np.diag(G)) < 1.0
    ridge = 1e-3 * np.mean(np.diag(G)) * np.eye(p)
    M = np.linalg.solve(G + ridge, Z.T @ Y / n)
    var = np.mean((Y - Z @ M) ** 2, axis=0) + min_variance
    nu = 3.0 * q + 1.0 if nu is None else nu
    return M, np.linalg.inv(strength * (G + ridge)), nu, np.diag(var) * (nu - q - 1.0)


def _differences_by_hand(X, n_inputs, strength=20.0, nu=None, min_variance=1e-6):
    n = len(X)
    Zin, Y = X[:, :n_inputs], X[:, n_inputs:]
    Z = np.hstack([Zin, np.ones((n, 1))])
    p, q = Z.shape[1], Y.shape[1]
    dZ, dY = Zin[1:] - Zin[:-1], Y[1:] - Y[:-1]
    m = n - 1
    Gd = dZ.T @ dZ / m
    assert np.mean(np.diag(Gd)) < 1.0
    slopes = np.linalg.solve(Gd + 1e-3 * np.mean(np.diag(Gd)) * np.eye(p - 1), dZ.T @ dY / m)
    intercept = (Y - Zin @ slopes).mean(axis=0)
    M = np.vstack([slopes, intercept])
    r = Y - Z @ M
    var = 0.5 * np.mean((r[1:] - r[:-1]) ** 2, axis=0) + min_variance
    G = Z.T @ Z / n
    ridge = 1e-3 * np.mean(np.diag(G)) * np.eye(p)
    nu = 3.0 * q + 1.0 if nu is None else nu
    return M, np.linalg.inv(strength * (G + ridge)), nu, np.diag(var) * (nu - q - 1.0)


def _assert_model(model, want, n_inputs):
    M, V, nu, Psi = want
    np.testing.assert_allclose(model.M, M, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(model.V, V, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(model.Psi, Psi, rtol=1e-10, atol=1e-15)
    assert model.nu == nu
    assert model.n_inputs == n_inputs


def test_from_data_defaults_are_pooled_least_squares_strength_20_and_nu_3q_plus_1():
    """from_data 1 (strength 21), 2 (min_variance ~1), 3 (differences=True), 39, 40, 48
    (the ridge 1e-3 * max(mean diag, 1e-12)), 50 (``or``: differences on n >= 3), 124
    (G - ridge), 127 (Y + Z M), 143, 144 (nu 3q + 1), 171 (nu - q - 2)."""
    X = _data(np.random.default_rng(0))
    prior = MNIW.from_data(X, 2)
    _assert_model(prior, _pooled_by_hand(X, 2), 2)
    assert prior.nu == 7.0
    # the defaults are the values spelt out
    explicit = MNIW.from_data(X, 2, strength=20.0, min_variance=1e-6, differences=False)
    for a in ("M", "V", "Psi"):
        np.testing.assert_array_equal(getattr(prior, a), getattr(explicit, a))


def test_from_data_passes_strength_floor_and_nu_through():
    """from_data 139 (nu always the default), 146 (float(None)), 171."""
    X = _data(np.random.default_rng(1), n=9, n_inputs=3, q=1)
    prior = MNIW.from_data(X, 3, strength=2.5, nu=7.5, min_variance=0.01)
    _assert_model(prior, _pooled_by_hand(X, 3, 2.5, 7.5, 0.01), 3)
    assert prior.nu == 7.5
    assert MNIW.from_data(X, 3, nu=4).nu == 4.0


@pytest.mark.parametrize("n", [3, 4, 15])
def test_from_data_differences_path_against_a_hand_computation(n):
    """from_data 51 (n > 3), 52 (n >= 4), 67 (Gd times m), 70, 71, 79 (the ridge of the
    differences), 88 (Gd - rd), 89 (dZ'dY times m), 102 (Y + Z M), 104-106, 117 (the
    variance: half the mean squared successive difference of the residuals plus the floor)."""
    X = _data(np.random.default_rng(2 + n), n=n)
    prior = MNIW.from_data(X, 2, strength=3.0, differences=True, min_variance=1e-4)
    _assert_model(prior, _differences_by_hand(X, 2, strength=3.0, min_variance=1e-4), 2)


def test_from_data_differences_needs_three_samples_else_pools():
    X = _data(np.random.default_rng(7), n=2)
    _assert_model(MNIW.from_data(X, 2, differences=True), _pooled_by_hand(X, 2), 2)


def test_from_data_differences_recovers_slopes_that_situation_offsets_bias_in_pooling():
    """Three situations held 20 steps each, whose offsets grow with the inputs' level: pooled
    least squares absorbs the offsets into the slope, the differences cancel them but at the
    two switches."""
    rng = np.random.default_rng(8)
    block = np.repeat(np.arange(3), 20)
    Zin = 0.5 * block + 0.5 * rng.normal(size=60)
    Y = 2.0 * Zin + 3.0 * block
    X = np.column_stack([Zin, Y])
    pooled = MNIW.from_data(X, 1).M[0, 0]
    differences = MNIW.from_data(X, 1, differences=True).M[0, 0]
    assert abs(pooled - 2.0) > 1.0
    assert abs(differences - 2.0) < 0.3


def test_from_data_n_inputs_must_be_strictly_inside_the_width():
    """from_data 15 (1 < n_inputs), 16 (0 <= n_inputs), 17 (n_inputs <= width), 19, 20."""
    X = np.random.default_rng(3).normal(size=(6, 4))
    for bad in (0, -1, 4, 5):
        with _raises(f"n_inputs must be in (0, 4), got {bad}"):
            MNIW.from_data(X, bad)
    assert MNIW.from_data(X, 1).M.shape == (2, 3)
    assert MNIW.from_data(X, 3).M.shape == (4, 1)


def test_from_data_names_X_in_its_messages():
    """from_data 6, 10, 11."""
    with _raises("X must be 2-D, got shape (5,)"):
        MNIW.from_data(np.zeros(5), 1)
    with _raises("X has non-finite entries (NaN or inf)"):
        MNIW.from_data(np.array([[0.0, 1.0], [np.nan, 2.0], [1.0, 1.0]]), 1)


def test_from_data_needs_two_samples():
    with _raises("from_data needs at least 2 samples, got 1"):
        MNIW.from_data(np.zeros((1, 3)), 1)
    with _raises("from_data needs at least 2 samples, got 0"):
        MNIW.from_data(np.zeros((0, 3)), 1)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"nu": np.inf}, "nu must be finite and exceed q + 1 = 3 so E[Sigma] exists, got inf"),
        ({"nu": np.nan}, "nu must be finite and exceed q + 1 = 3 so E[Sigma] exists, got nan"),
        ({"strength": 0.0}, "strength must be positive and finite, got 0.0"),
        ({"strength": -1.0}, "strength must be positive and finite, got -1.0"),
        ({"strength": np.inf}, "strength must be positive and finite, got inf"),
        ({"min_variance": 0.0}, "min_variance must be positive and finite, got 0.0"),
        ({"min_variance": -1.0}, "min_variance must be positive and finite, got -1.0"),
        ({"min_variance": np.nan}, "min_variance must be positive and finite, got nan"),
    ],
)
def test_from_data_rejects_bad_settings_by_name(kwargs, message):
    """Each setting is checked by name before any computation (once a non-finite nu failed
    as "Psi has non-finite entries", strength 0 as numpy's bare "Singular matrix", a negative
    min_variance as "Psi must be positive definite"), as ``NormalWishart.from_data`` does."""
    with _raises(message):
        MNIW.from_data(_data(np.random.default_rng(4)), 2, **kwargs)


def test_from_data_nu_boundary_is_q_plus_one():
    """from_data 147 (<), 148 (q - 1), 149 (q + 2), 150-152 (the message)."""
    X = _data(np.random.default_rng(4))
    for nu in (3.0, 2.0, 1.5, 0.0):
        with _raises(f"nu must be finite and exceed q + 1 = 3 so E[Sigma] exists, got {nu}"):
            MNIW.from_data(X, 2, nu=nu)
    just_above = float(np.nextafter(3.0, 4.0))
    assert MNIW.from_data(X, 2, nu=just_above).nu == just_above
    for nu in (3.5, 4.0):
        prior = MNIW.from_data(X, 2, nu=nu)
        _assert_model(prior, _pooled_by_hand(X, 2, nu=nu), 2)


# --- update / predictive: messages ------------------------------------------------------------


@pytest.mark.parametrize(
    "x, message",
    [
        (np.zeros((1, 4)), "x must be a 1-D vector, got shape (1, 4)"),
        (np.zeros(5), "x must have length 4, got 5"),
        (np.zeros(3), "x must have length 4, got 3"),
        (np.array([0.0, np.inf, 0.0, 0.0]), "x has non-finite entries (NaN or inf)"),
    ],
)
@pytest.mark.parametrize("method", ["update", "predictive", "logpdf"])
def test_update_and_predictive_name_x_in_their_messages(method, x, message):
    """update 3, 4, 6-9; predictive 3, 4, 6-9 (the name "x" and the length dim)."""
    with _raises(message):
        getattr(_mniw(2, 2), method)(x)


@pytest.mark.parametrize(
    "X, message",
    [
        (np.zeros(4), "X must be 2-D, got shape (4,)"),
        (np.zeros((3, 3)), "X must have 4 columns, got shape (3, 3)"),
        (np.zeros((3, 5)), "X must have 4 columns, got shape (3, 5)"),
        (np.zeros((0, 3)), "X must have 4 columns, got shape (0, 3)"),
        (np.array([[0.0, 0.0, np.nan, 0.0]]), "X has non-finite entries (NaN or inf)"),
    ],
)
@pytest.mark.parametrize("method", ["split", "update_batch", "log_marginal_likelihood"])
def test_split_checks_X_for_the_batch_methods(method, X, message):
    """split 3 (no column check), 4, 8, 9 (the name)."""
    with _raises(message):
        getattr(_mniw(2, 2), method)(X)


def test_split_gives_regressors_with_a_constant_and_targets():
    X = np.arange(8.0).reshape(2, 4)
    Z, Y = _mniw(2, 2).split(X)
    np.testing.assert_array_equal(Z, [[0.0, 1.0, 1.0], [4.0, 5.0, 1.0]])
    np.testing.assert_array_equal(Y, [[2.0, 3.0], [6.0, 7.0]])


def test_no_rows_leave_the_prior_and_have_evidence_zero():
    """log_marginal_likelihood 6 (1.0 for no rows)."""
    prior = _random_mniw(np.random.default_rng(5))
    empty = np.zeros((0, 4))
    assert prior.update_batch(empty) is prior
    lml = prior.log_marginal_likelihood(empty)
    assert lml == 0.0 and isinstance(lml, float)


# --- the MNIW math against independent references -------------------------------------------


def _batch_posterior(prior: MNIW, X: np.ndarray):
    """M_n = (Z'Z + K0)^-1 (Z'Y + K0 M0) etc., with K0 = V0^-1, in plain numpy."""
    Z = np.hstack([X[:, : prior.n_inputs], np.ones((len(X), 1))])
    Y = X[:, prior.n_inputs :]
    K0 = np.linalg.inv(prior.V)
    Kn = Z.T @ Z + K0
    Mn = np.linalg.solve(Kn, Z.T @ Y + K0 @ prior.M)
    Psin = prior.Psi + Y.T @ Y + prior.M.T @ K0 @ prior.M - Mn.T @ Kn @ Mn
    return Mn, np.linalg.inv(Kn), prior.nu + len(X), Psin


def test_sequential_and_batch_updates_equal_the_batch_formula():
    rng = np.random.default_rng(6)
    prior = _random_mniw(rng)
    X = rng.normal(size=(7, 4))
    Mn, Vn, nun, Psin = _batch_posterior(prior, X)
    seq = prior
    for x in X:
        seq = seq.update(x)
    for post in (seq, prior.update_batch(X)):
        np.testing.assert_allclose(post.M, Mn, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(post.V, Vn, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(post.Psi, Psin, rtol=1e-9, atol=1e-12)
        assert post.nu == nun == 12.5
        assert post.n_inputs == 2


def _scipy_predictive(model: MNIW, x: np.ndarray):
    z = np.append(x[: model.n_inputs], 1.0)
    q = model.M.shape[1]
    df = model.nu - q + 1.0
    shape = model.Psi * (1.0 + z @ model.V @ z) / df
    return stats.multivariate_t(loc=model.M.T @ z, shape=shape, df=df)


def test_predictive_and_logpdf_match_scipy_multivariate_t():
    rng = np.random.default_rng(7)
    model = _random_mniw(rng, 2, 2, 4.5)
    x = rng.normal(size=4)
    df, loc, shape = model.predictive(x)
    ref = _scipy_predictive(model, x)
    assert df == 3.5
    np.testing.assert_allclose(loc, ref.loc, rtol=1e-12)
    np.testing.assert_allclose(shape, ref.shape, rtol=1e-12)
    assert model.logpdf(x) == pytest.approx(ref.logpdf(x[2:]), rel=1e-11)
    # the targets of x are ignored by predictive
    x2 = x.copy()
    x2[2:] = [100.0, -7.0]
    for a, b in zip(model.predictive(x2), (df, loc, shape), strict=True):
        np.testing.assert_array_equal(a, b)


def test_evidence_is_the_chain_of_scipy_predictives_and_splits_over_updates():
    rng = np.random.default_rng(8)
    prior = _random_mniw(rng, 2, 2, 5.5)
    X = rng.normal(size=(6, 4))
    chain, post = 0.0, prior
    for x in X:
        chain += _scipy_predictive(post, x).logpdf(x[2:])
        post = post.update(x)
    batch = prior.log_marginal_likelihood(X)
    assert batch == pytest.approx(chain, rel=1e-10)
    two = prior.log_marginal_likelihood(X[:2]) + prior.update_batch(X[:2]).log_marginal_likelihood(
        X[2:]
    )
    assert batch == pytest.approx(two, rel=1e-10)
    # the closed form with scipy's multivariate gamma
    Mn, Vn, nun, Psin = _batch_posterior(prior, X)
    n, q = X.shape[0], 2
    closed = (
        -0.5 * n * q * np.log(np.pi)
        + multigammaln(nun / 2.0, q)
        - multigammaln(prior.nu / 2.0, q)
        + 0.5 * prior.nu * np.linalg.slogdet(prior.Psi)[1]
        - 0.5 * nun * np.linalg.slogdet(Psin)[1]
        + 0.5 * q * (np.linalg.slogdet(Vn)[1] - np.linalg.slogdet(prior.V)[1])
    )
    assert batch == pytest.approx(closed, rel=1e-10)


# --- state / from_state / repr ----------------------------------------------------------------


def test_state_holds_every_field_under_its_key():
    """state 2-5 (the key "kind" and its value)."""
    rng = np.random.default_rng(9)
    model = _random_mniw(rng).update_batch(rng.normal(size=(3, 4)))
    meta, arrays = model.state()
    assert meta == {"kind": "matrix_normal_inverse_wishart", "nu": 8.5, "n_inputs": 2}
    assert sorted(arrays) == ["M", "Psi", "V"]
    for key in arrays:
        np.testing.assert_array_equal(arrays[key], getattr(model, key))
    back = MNIW.from_state(meta, arrays)
    for key in arrays:
        np.testing.assert_array_equal(getattr(back, key), getattr(model, key))
    assert (back.nu, back.n_inputs, back.dim) == (8.5, 2, 4)
    x = rng.normal(size=4)
    assert back.logpdf(x) == model.logpdf(x)


def test_repr_names_the_shape_and_nu():
    """__repr__ 1."""
    assert repr(_mniw(2, 2, 5.5)) == "MatrixNormalInverseWishart(p=3, q=2, nu=5.5)"
    assert repr(_mniw(3, 1, 4.0)) == "MatrixNormalInverseWishart(p=4, q=1, nu=4)"
