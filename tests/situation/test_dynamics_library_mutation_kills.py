"""Exact behaviour of :class:`DynamicsLibrary` (the per-situation MNIW entries a filter scores
rows against): predictive scores against scipy's multivariate t with the MNIW predictive
written out here, posteriors against the batch formulas, error messages, ids, supports,
generations, biases and persistence."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.stats import multivariate_t

from sa_agents.situation.dynamics_library import ARRAY_KEYS, DynamicsLibrary
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW

NI, Q = 2, 2  # regressors z (2) and targets y (2): rows of length 4, M of shape (3, 2)
DIM = NI + Q


def _prior() -> MNIW:
    """A proper prior whose mean rows all differ (so a wrong row index shows)."""
    M = np.array([[0.5, -0.2], [0.1, 0.7], [1.5, -2.0]])
    V = np.array([[2.0, 0.3, 0.1], [0.3, 1.5, 0.2], [0.1, 0.2, 3.0]])
    Psi = np.array([[1.2, 0.4], [0.4, 0.9]])
    return MNIW(M, V, 7.0, Psi, NI)


def _rows(seed: int, n: int, shift: float = 0.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    Z = rng.normal(size=(n, NI))
    Y = Z @ np.array([[0.8, -0.3], [0.2, 0.5]]) + shift + 0.3 * rng.normal(size=(n, Q))
    return np.hstack([Z, Y])


def _lib(n_entries: int) -> DynamicsLibrary:
    lib = DynamicsLibrary(_prior())
    for k in range(n_entries):
        lib.add_run(_rows(10 + k, 6 + 2 * k, shift=2.0 * k))
    return lib


def _batch_posterior(M, V, nu, Psi, X):
    """The MNIW batch posterior of rows X, written out."""
    Z = np.hstack([X[:, :NI], np.ones((len(X), 1))])
    Y = X[:, NI:]
    Vinv = np.linalg.inv(V)
    Vn = np.linalg.inv(Vinv + Z.T @ Z)
    Mn = Vn @ (Vinv @ M + Z.T @ Y)
    Psin = Psi + Y.T @ Y + M.T @ Vinv @ M - Mn.T @ np.linalg.inv(Vn) @ Mn
    return Mn, Vn, nu + len(X), Psin


def _scipy_loglik(e: MNIW, x: np.ndarray) -> float:
    """MNIW posterior predictive: t with nu - q + 1 dof, location M^T z, shape
    Psi (1 + z^T V z) / (nu - q + 1)."""
    z = np.append(x[:NI], 1.0)
    df = e.nu - Q + 1.0
    h = z @ e.V @ z
    return multivariate_t(loc=e.M.T @ z, shape=e.Psi * (1.0 + h) / df, df=df).logpdf(x[NI:])


# ------------------------------------------------------------------ construction and state
def test_init_rejects_a_non_prior_with_its_type():
    """__init__ 2, 3."""
    msg = "prior must be a MatrixNormalInverseWishart, got <class 'dict'>"
    with pytest.raises(TypeError, match=re.escape(msg)):
        DynamicsLibrary({})


def test_fresh_library_is_open_empty_and_generation_zero_and_unfreeze_reopens():
    """__init__ 7, 10; unfreeze 1."""
    lib = DynamicsLibrary(_prior())
    assert lib.frozen is False
    assert lib.generation == 0
    assert len(lib) == 0 and lib.supports == []
    lib.freeze()
    assert lib.frozen is True
    lib.unfreeze()
    assert lib.frozen is False
    lib.add_run(_rows(0, 3))  # open again
    assert len(lib) == 1


def test_an_empty_library_predicts_no_entries_and_every_row_path_checks_the_length():
    """An empty library gives (n, 0, q), as ``loglik`` gives (n, 0) (it raised numpy's
    reshape error once); ``predict_mean``, ``prior_loglik`` and ``loglik_row`` refuse a row
    of the wrong length by name (the last two once broadcast it silently)."""
    lib = DynamicsLibrary(_prior())
    out = lib.predict_mean(_rows(0, 3))
    assert out.shape == (3, 0, Q) and out.dtype == np.float64
    d = lib.dim
    bad = np.zeros((2, d + 1))
    for call in (lib.predict_mean, lib.prior_loglik, lib.loglik):
        with pytest.raises(ValueError, match=f"^rows must have length {d}, got {d + 1}$"):
            call(bad)
    for row in (np.zeros(d + 1), np.zeros(d - 1), np.zeros((1, d))):
        msg = f"a row must have shape ({d},), got {row.shape}"
        with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
            _lib(1).loglik_row(row)


def test_frozen_library_refuses_every_change_with_the_message():
    """_check_open 2."""
    lib = _lib(1)
    lib.freeze()
    msg = "the situation library is frozen (test phase); unfreeze() first"
    with pytest.raises(RuntimeError, match=f"^{re.escape(msg)}$"):
        lib.add_run(_rows(0, 3))
    with pytest.raises(RuntimeError, match=f"^{re.escape(msg)}$"):
        lib.merge_run(0, _rows(0, 3))
    with pytest.raises(RuntimeError, match=f"^{re.escape(msg)}$"):
        lib.set_entries([], [])
    assert len(lib) == 1


# ------------------------------------------------------------------ add_run / merge_run
def test_add_run_returns_the_new_entrys_id_and_its_batch_posterior():
    """add_run 15, 16."""
    lib = DynamicsLibrary(_prior())
    X0, X1 = _rows(1, 5), _rows(2, 4)
    assert lib.add_run(X0) == 0
    assert lib.add_run(X1) == 1
    assert len(lib) == 2 and lib.supports == [5.0, 4.0]
    p = _prior()
    Mn, Vn, nun, Psin = _batch_posterior(p.M, p.V, p.nu, p.Psi, X1)
    e = lib[1]
    np.testing.assert_allclose(e.M, Mn, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(e.V, Vn, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(e.Psi, Psin, rtol=1e-10, atol=1e-12)
    assert e.nu == nun


@pytest.mark.parametrize("method", ["add_run", "merge_run"])
def test_runs_of_the_wrong_width_are_refused_naming_the_run(method):
    """add_run 3, 4, 8, 9; merge_run 3, 4, 8, 9."""
    lib = _lib(1)
    call = lib.add_run if method == "add_run" else (lambda X: lib.merge_run(0, X))
    msg = "run must have 4 columns, got shape (3, 3)"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        call(np.zeros((3, 3)))
    msg = "run must be 2-D, got shape (4,)"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        call(np.zeros(4))
    assert len(lib) == 1 and lib.supports == [6.0]


def test_merge_run_adds_the_rows_to_the_support_and_gives_the_pooled_posterior():
    """merge_run 12, 13."""
    lib = DynamicsLibrary(_prior())
    X0, X1 = _rows(3, 5), _rows(4, 7)
    lib.add_run(X0)
    lib.merge_run(0, X1)
    assert lib.supports == [12.0]
    p = _prior()
    Mn, Vn, nun, Psin = _batch_posterior(p.M, p.V, p.nu, p.Psi, np.vstack([X0, X1]))
    e = lib[0]
    np.testing.assert_allclose(e.M, Mn, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(e.V, Vn, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(e.Psi, Psin, rtol=1e-9, atol=1e-12)
    assert e.nu == nun == 7.0 + 12
    # the scores follow the merged entry (the cache was dropped)
    x = _rows(5, 1)[0]
    np.testing.assert_allclose(lib.loglik(x)[0, 0], _scipy_loglik(e, x), rtol=1e-10)


# ------------------------------------------------------------------ set_entries
def test_set_entries_refuses_unequal_lengths_with_the_message():
    """set_entries 2, 3, 4."""
    lib = _lib(1)
    with pytest.raises(ValueError, match="^one support per entry$"):
        lib.set_entries([lib[0]], [1.0, 2.0])
    assert lib.generation == 0


def test_set_entries_refuses_an_entry_of_other_shape_with_the_message():
    """set_entries 5, 8, 9, 10: other q with the same n_inputs, and other n_inputs."""
    lib = _lib(1)
    msg = "entry shapes do not match the library's prior"
    other_q = MNIW(np.zeros((NI + 1, 3)), np.eye(NI + 1), 5.0, np.eye(3), NI)
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        lib.set_entries([other_q], [1.0])
    other_ni = MNIW(np.zeros((NI + 2, Q)), np.eye(NI + 2), 5.0, np.eye(Q), NI + 1)
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        lib.set_entries([other_ni], [1.0])
    assert len(lib) == 1 and lib.generation == 0


def test_set_entries_counts_generations_and_replaces_entries():
    """set_entries 15, 16, 17."""
    lib = _lib(2)
    assert lib.generation == 0  # add_run does not renumber
    e0, e1 = lib[0], lib[1]
    lib.set_entries([e1, e0], [3, 4])
    assert lib.generation == 1
    assert lib[0] is e1 and lib[1] is e0 and lib.supports == [3.0, 4.0]
    lib.set_entries([e0], [2.5])
    assert lib.generation == 2
    assert len(lib) == 1


# ------------------------------------------------------------------ scores
def test_loglik_and_loglik_row_match_scipy_for_every_entry():
    """The reference the einsum-label mutants are checked against (equivalent ones)."""
    lib = _lib(3)
    X = _rows(20, 5, shift=1.0)
    got = lib.loglik(X)
    want = np.array([[_scipy_loglik(e, x) for e in lib.entries] for x in X])
    assert got.shape == (5, 3)
    np.testing.assert_allclose(got, want, rtol=1e-10)
    prior_want = np.array([_scipy_loglik(lib.prior, x) for x in X])
    np.testing.assert_allclose(lib.prior_loglik(X), prior_want, rtol=1e-10)
    for x, w, pw in zip(X, want, prior_want, strict=True):
        np.testing.assert_allclose(lib.loglik_row(x), np.append(w, pw), rtol=1e-10)


def test_loglik_of_a_one_entry_library_scores_it():
    """loglik 12."""
    lib = _lib(1)
    X = _rows(21, 3)
    got = lib.loglik(X)
    assert got.shape == (3, 1)
    np.testing.assert_allclose(got[:, 0], [_scipy_loglik(lib[0], x) for x in X], rtol=1e-10)


def test_loglik_of_an_empty_library_is_an_empty_float_array_per_row():
    """loglik 13, 14."""
    lib = DynamicsLibrary(_prior())
    got = lib.loglik(_rows(0, 3))
    assert got.shape == (3, 0) and got.dtype == np.float64
    assert lib.loglik(_rows(0, 1)[0]).shape == (1, 0)


def test_loglik_refuses_rows_of_the_wrong_length_with_the_message():
    """loglik 9, 10."""
    lib = _lib(1)
    with pytest.raises(ValueError, match=f"^{re.escape('rows must have length 4, got 3')}$"):
        lib.loglik(np.zeros((2, 3)))


def test_scores_and_means_read_numeric_text_rows_as_floats():
    """loglik 4, 6; prior_loglik 4, 6; predict_mean 4, 6 (the rows are cast to float64)."""
    lib = _lib(2)
    X = _rows(22, 3)
    text = [[repr(float(v)) for v in row] for row in X]
    np.testing.assert_array_equal(lib.loglik(text), lib.loglik(X))
    np.testing.assert_array_equal(lib.prior_loglik(text), lib.prior_loglik(X))
    np.testing.assert_array_equal(lib.predict_mean(text), lib.predict_mean(X))


def test_predict_mean_is_M_transpose_z_for_every_entry():
    lib = _lib(2)
    X = _rows(23, 4)
    got = lib.predict_mean(X)
    assert got.shape == (4, 2, Q)
    for n, x in enumerate(X):
        z = np.append(x[:NI], 1.0)
        for k, e in enumerate(lib.entries):
            np.testing.assert_allclose(got[n, k], e.M.T @ z, rtol=1e-12)


def test_biases_are_intercept_differences_from_the_prior():
    """biases 2, 3, 4, 6, 7, 8, 9, 10."""
    empty = DynamicsLibrary(_prior())
    b0 = empty.biases()
    assert b0.shape == (0, Q) and b0.dtype == np.float64
    p = _prior()
    lib = _lib(1)
    np.testing.assert_allclose(lib.biases(), [lib[0].M[2] - p.M[2]], rtol=1e-12)
    lib = _lib(2)
    want = np.array([e.M[2] - p.M[2] for e in lib.entries])
    assert lib.biases().shape == (2, Q)
    np.testing.assert_allclose(lib.biases(), want, rtol=1e-12)


# ------------------------------------------------------------------ persistence
def test_to_arrays_from_arrays_round_trip_field_by_field():
    lib = _lib(2)
    lib.merge_run(1, _rows(30, 2))
    arrs = lib.to_arrays()
    assert tuple(arrs) == ARRAY_KEYS
    assert arrs["entry_M"].shape == (2, NI + 1, Q)
    assert arrs["entry_V"].shape == (2, NI + 1, NI + 1)
    assert arrs["entry_Psi"].shape == (2, Q, Q)
    for key in ARRAY_KEYS:
        assert arrs[key].dtype == np.float64
    back = DynamicsLibrary.from_arrays(_prior(), arrs)
    assert len(back) == 2 and back.supports == lib.supports == [6.0, 10.0]
    assert back.generation == 1
    for a, b in zip(lib.entries, back.entries, strict=True):
        np.testing.assert_array_equal(a.M, b.M)
        np.testing.assert_array_equal(a.V, b.V)
        np.testing.assert_array_equal(a.Psi, b.Psi)
        assert a.nu == b.nu and b.n_inputs == NI
    X = _rows(31, 3)
    np.testing.assert_allclose(back.loglik(X), lib.loglik(X), rtol=1e-12)
    empty = DynamicsLibrary(_prior()).to_arrays()
    assert empty["entry_M"].shape == (0, NI + 1, Q) and empty["entry_nu"].dtype == np.float64
    assert len(DynamicsLibrary.from_arrays(_prior(), empty)) == 0


def test_from_arrays_refuses_missing_or_inconsistent_arrays():
    arrs = _lib(2).to_arrays()
    partial = {k: v for k, v in arrs.items() if k not in ("entry_V", "entry_nu")}
    msg = "library arrays lack ['entry_V', 'entry_nu']"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        DynamicsLibrary.from_arrays(_prior(), partial)
    bad = {**arrs, "entry_Psi": arrs["entry_Psi"][:1]}
    with pytest.raises(ValueError, match="^library arrays have inconsistent lengths$"):
        DynamicsLibrary.from_arrays(_prior(), bad)
