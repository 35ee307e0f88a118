"""A library entry is checked whole before anything is stored: a corrupt saved file is
refused by name, never loaded as something else, and a refused entry leaves the library as
it was (three defects found by the library's mutation run)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.situation.library import SituationLibrary
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.regression import MatrixNormalInverseWishart

_MEAN = np.array([0.1, -0.2, 0.3])
_COV = np.array([[1.0, 0.2, 0.0], [0.2, 0.5, 0.1], [0.0, 0.1, 2.0]])


def _reg(nu: float) -> MatrixNormalInverseWishart:
    M = np.array([[1.0, 0.0], [0.5, -0.5]])
    return MatrixNormalInverseWishart(M, np.diag([0.25, 1.0]), nu, np.diag([3.0, 2.0]), 1)


def _cond_lib() -> SituationLibrary:
    return SituationLibrary(3, regression_prior=_reg(9.0))


def test_an_asymmetric_covariance_is_refused_not_read_from_one_triangle():
    # cholesky reads the lower triangle only: before, a file with 50 added above the
    # diagonal loaded, and distances and the symbol used two different covariances
    lib = SituationLibrary(3)
    lib.add(_MEAN, _COV, 7)
    arrays = lib.to_arrays()
    arrays["covariances"][0, 0, 2] += 50.0
    with pytest.raises(ValueError, match="^situation covariance must be symmetric$"):
        SituationLibrary.from_arrays(arrays, 3)


def test_a_covariance_symmetric_to_rounding_is_accepted_and_stored_symmetric():
    lib = SituationLibrary(3)
    cov = _COV.copy()
    cov[0, 1] += 1e-13  # what a float matmul can leave
    sit = lib.add(_MEAN, cov, 7)
    np.testing.assert_array_equal(sit.covariance, sit.covariance.T)
    assert sit.covariance[0, 1] == 0.5 * ((0.2 + 1e-13) + 0.2)


@pytest.mark.parametrize("nu", [3.0, 2.5, 1.5])
def test_a_regression_without_a_noise_covariance_is_refused_and_nothing_is_added(nu):
    # q = 2 outputs: E[Sigma] = Psi / (nu - 3) needs nu > 3. At nu = 3 the entry was added
    # with an inf metric (distance 0 to every point: it matched everything); below, the
    # cache failed after the entry was appended, which stayed at distance 0
    lib = _cond_lib()
    lib.add(_MEAN, _COV, 7, _reg(9.0))
    before = lib.distances(np.ones((2, 3)))
    msg = (
        "a situation's regression needs nu > q + 1 = 3 (a noise covariance to measure "
        f"residuals with), got {nu}"
    )
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        lib.add(_MEAN, _COV, 5, _reg(nu))
    assert len(lib) == 1
    np.testing.assert_array_equal(lib.distances(np.ones((2, 3))), before)
    assert lib._whiteners.shape == (1, 2, 2) and lib._half_logdets.shape == (1,)


def test_the_smallest_regression_nu_above_q_plus_one_is_accepted():
    lib = _cond_lib()
    sit = lib.add(_MEAN, _COV, 5, _reg(np.nextafter(3.0, 4.0)))
    assert np.all(np.isfinite(lib.distances(np.ones((1, 3))))) and sit.support == 5


@pytest.mark.parametrize("support", [0, -5, 2.7, np.nan, np.array([10])])
def test_a_support_that_is_not_a_count_is_refused(support):
    lib = SituationLibrary(3)
    msg = f"situation support must be an integer >= 1, got {support}"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        lib.add(_MEAN, _COV, support)
    assert len(lib) == 0


def test_an_integral_float_support_is_a_count():
    sit = SituationLibrary(3).add(_MEAN, _COV, 4.0)
    assert sit.support == 4 and type(sit.support) is int


@pytest.mark.parametrize("key", ["supports", "reg_nu"])
def test_a_saved_file_with_2d_counts_is_refused(key):
    lib = _cond_lib()
    lib.add(_MEAN, _COV, 7, _reg(9.0))
    arrays = lib.to_arrays()
    arrays[key] = arrays[key].reshape(1, 1)
    with pytest.raises(ValueError, match="^situation arrays have inconsistent shapes$"):
        SituationLibrary.from_arrays(arrays, 3, regression_prior=_reg(9.0))


@pytest.mark.parametrize("support", [-5, 0, 2.7])
def test_a_saved_file_with_a_support_that_is_not_a_count_is_refused(support):
    lib = SituationLibrary(3)
    lib.add(_MEAN, _COV, 7)
    arrays = lib.to_arrays()
    arrays["supports"] = np.array([support])
    with pytest.raises(ValueError, match="^situation support must be an integer >= 1, got"):
        SituationLibrary.from_arrays(arrays, 3)


@pytest.mark.parametrize(
    "floor, msg",
    [
        (-100.0 * np.eye(3), "floor must be positive semi-definite"),
        (np.diag([1.0, -1e-6, 1.0]), "floor must be positive semi-definite"),
        (np.triu(np.ones((3, 3))), "floor must be a square symmetric matrix, got shape (3, 3)"),
    ],
)
def test_a_floor_that_is_not_a_covariance_is_refused(floor, msg):
    # a negative floor made the next closed run fail as "not positive definite"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        SituationLibrary(3, floor=floor)


def test_a_zero_or_singular_floor_is_a_covariance():
    lib = SituationLibrary(3, floor=np.diag([0.0, 0.0, 0.5]))
    sit = lib.add_run(np.random.default_rng(0).normal(size=(10, 3)))
    assert sit.covariance[2, 2] > 0.5 and lib.floor[2, 2] == 0.5


def test_a_saved_prior_of_another_kind_is_refused_and_an_untagged_one_loaded():
    meta, arrays = _reg(9.0).state()
    assert meta["kind"] == "matrix_normal_inverse_wishart"
    del meta["kind"]  # files written before the tag
    assert MatrixNormalInverseWishart.from_state(meta, arrays).nu == 9.0
    msg = "the saved prior is a 'normal_wishart', not a 'matrix_normal_inverse_wishart'"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        MatrixNormalInverseWishart.from_state({**meta, "kind": "normal_wishart"}, arrays)
    nw_meta, nw_arrays = NormalWishart(np.zeros(2), 1.0, 5.0, np.eye(2)).state()
    msg = "the saved prior is a 'matrix_normal_inverse_wishart', not a 'normal_wishart'"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        NormalWishart.from_state({**nw_meta, "kind": "matrix_normal_inverse_wishart"}, nw_arrays)


# ------------------------------------------------ the checks' exact boundaries (mutation run)
def _with_off_diagonal(base: np.ndarray, upper: float) -> np.ndarray:
    m = base.copy()
    m[0, 1] = upper  # m[1, 0] stays
    return m


def _symmetric_zero_entry(upper: float) -> np.ndarray:
    m = _COV.copy()
    m[0, 2] = upper  # m[2, 0] stays 0: rtol scales nothing here
    return m


@pytest.mark.parametrize(
    "cov, symmetric",
    [
        (_with_off_diagonal(_COV, 0.2 * (1 + 0.9e-8)), True),  # within rtol 1e-8 of 0.2
        (_with_off_diagonal(_COV, 0.2 * (1 + 1e-6)), False),  # beyond it, within numpy's 1e-5
        (_with_off_diagonal(_COV, 0.2 * 1.5), False),
        (_symmetric_zero_entry(0.9e-12), True),  # a zero entry: within atol 1e-12
        (_symmetric_zero_entry(1e-10), False),
    ],
    ids=["rtol-in", "rtol-out", "far", "atol-in", "atol-out"],
)
def test_a_covariance_is_symmetric_within_rtol_1e_8_and_atol_1e_12(cov, symmetric):
    lib = SituationLibrary(3)
    if symmetric:
        lib.add(_MEAN, cov, 7)
    else:
        with pytest.raises(ValueError, match="^situation covariance must be symmetric$"):
            lib.add(_MEAN, cov, 7)


def test_an_entry_fitted_on_one_vector_is_a_count():
    assert SituationLibrary(3).add(_MEAN, _COV, 1).support == 1


@pytest.mark.parametrize(
    "floor, ok",
    [
        (np.diag([-1e-12, 1.0, 1.0]), True),  # exactly at the tolerance -1e-12 * max(1, 1)
        (np.diag([-1.5e-12, 1.0, 1.0]), False),
        (np.diag([-1e-11, 100.0, 100.0]), True),  # the tolerance scales with the largest entry
        (np.diag([-1.1e-10, 100.0, 100.0]), False),
    ],
)
def test_a_floor_is_positive_semi_definite_within_a_relative_tolerance(floor, ok):
    if ok:
        assert SituationLibrary(3, floor=floor).floor[0, 0] == floor[0, 0]
    else:
        with pytest.raises(ValueError, match="^floor must be positive semi-definite$"):
            SituationLibrary(3, floor=floor)


@pytest.mark.parametrize(
    "floor",
    [
        np.ones((2, 3)),  # as_matrix checks the columns only
        _with_off_diagonal(np.eye(3) + 0.5, 0.5 * (1 + 1e-6)),  # beyond rtol 1e-8
        _with_off_diagonal(np.eye(3), 1e-10),  # the other entry 0: atol 1e-12 decides
        _with_off_diagonal(np.eye(3) + 0.5, 0.5 * 1.5),
    ],
)
def test_a_floor_that_is_not_square_or_symmetric_is_refused(floor):
    msg = f"floor must be a square symmetric matrix, got shape {floor.shape}"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        SituationLibrary(3, floor=floor)


@pytest.mark.parametrize("dtype", [np.float32, np.int64])
def test_an_entry_is_stored_in_float64_whatever_the_caller_passes(dtype):
    cov = (np.eye(3) * 2).astype(dtype)
    sit = SituationLibrary(3).add(_MEAN.astype(dtype), cov, 7)
    assert sit.covariance.dtype == np.float64 and sit.mean.dtype == np.float64
    np.testing.assert_array_equal(sit.covariance, 2 * np.eye(3))
