"""Exact behaviour of ``SituationLibrary.merge_run`` and ``_unshrink``, which no test of the
library's mutation list reached (its first mutation run: 100 mutants with no test).

Pooling a run into an entry must give exactly the entry ``add_run`` would build from both
runs' vectors with the *within-run* scatter only: the pooled mean, ``S = (C_a'C_a +
C_b'C_b) / (n_a + n_b)`` shrunk toward its diagonal plus the variance floor (and the
between-run ``floor`` matrix added once), under the same id. Written by hand here.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.situation.library import SituationLibrary, _unshrink
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.stats import shrunk_covariance


def _runs():
    rng = np.random.default_rng(5)
    a = rng.normal(size=(7, 3)) @ np.array([[1.0, 0.3, 0.0], [0.0, 0.5, 0.2], [0.0, 0.0, 2.0]])
    b = rng.normal(size=(5, 3)) + np.array([0.4, -1.0, 0.7])
    return a, b


def _pooled_by_hand(a, b, shrinkage, min_variance):
    ca, cb = a - a.mean(axis=0), b - b.mean(axis=0)
    n = len(a) + len(b)
    S = (ca.T @ ca + cb.T @ cb) / n
    return (1.0 - shrinkage) * S + shrinkage * np.diag(np.diag(S)) + min_variance * np.eye(3)


@pytest.mark.parametrize("shrinkage, min_variance", [(0.1, 1e-6), (0.3, 0.01), (0.0, 0.5)])
def test_merge_run_pools_the_mean_and_the_within_run_scatter_exactly(shrinkage, min_variance):
    a, b = _runs()
    lib = SituationLibrary(3, shrinkage=shrinkage, min_variance=min_variance)
    first = lib.add_run(a)
    merged = lib.merge_run(first.id, b)
    assert merged.id == first.id and len(lib) == 1 and lib[0] is merged
    assert merged.support == 12
    np.testing.assert_allclose(merged.mean, np.vstack([a, b]).mean(axis=0), rtol=1e-13)
    want = _pooled_by_hand(a, b, shrinkage, min_variance)
    np.testing.assert_allclose(merged.covariance, want, rtol=1e-12, atol=1e-15)
    assert merged.covariance.dtype == np.float64
    np.testing.assert_array_equal(merged.covariance, merged.covariance.T)


def test_merge_run_adds_the_between_run_floor_once():
    a, b = _runs()
    floor = np.diag([0.2, 0.05, 0.1])
    lib = SituationLibrary(3, shrinkage=0.2, min_variance=1e-3, floor=floor)
    lib.add_run(a)
    merged = lib.merge_run(0, b)
    want = _pooled_by_hand(a, b, 0.2, 1e-3) + floor
    np.testing.assert_allclose(merged.covariance, want, rtol=1e-12, atol=1e-15)


def test_merge_run_keeps_the_other_entries_and_checks_its_run():
    a, b = _runs()
    lib = SituationLibrary(3)
    lib.add_run(a)
    other = lib.add_run(b + 10.0)
    lib.merge_run(0, b)
    assert len(lib) == 2 and lib[1] is other
    with pytest.raises(ValueError, match=re.escape("run must have 3 columns, got shape (4, 2)")):
        lib.merge_run(0, np.zeros((4, 2)))
    lib.freeze()
    msg = "the situation library is frozen (test phase); unfreeze() first"
    with pytest.raises(RuntimeError, match=f"^{re.escape(msg)}$"):
        lib.merge_run(0, b)


@pytest.mark.parametrize("shrinkage", [0.0, 0.25, 1.0])
def test_unshrink_inverts_shrunk_covariance(shrinkage):
    """``n S`` back from ``shrunk_covariance``; at shrinkage 1 only the variances survive
    (the correlations are gone), so only the diagonal can be recovered."""
    a, _ = _runs()
    c = a - a.mean(axis=0)
    scatter = c.T @ c
    got = _unshrink(shrunk_covariance(a, shrinkage, 0.01), len(a), shrinkage, 0.01)
    want = scatter if shrinkage < 1.0 else np.diag(np.diag(scatter))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)


# ---------------------------------------------------------------------------------------
# The rest of the library, pinned against hand computations: the save format (to_arrays /
# from_arrays), entry validation (_make), the cached whiteners (_store / _whitened), scores
# and closest. Conditional libraries use a hand-built prior with n_inputs = 1 (dim 3, p = 2
# regressors [x0, 1], q = 2 outputs [x1, x2]).
# ---------------------------------------------------------------------------------------

_COV_A = np.array([[2.0, 0.3, 0.1], [0.3, 1.0, -0.2], [0.1, -0.2, 0.5]])
_COV_B = np.array([[0.5, 0.0, 0.05], [0.0, 3.0, 0.4], [0.05, 0.4, 1.5]])
_MEAN_A = np.array([1.0, -2.0, 0.5])
_MEAN_B = np.array([-0.5, 0.25, 3.0])


def _prior():
    M = np.array([[0.5, -1.0], [0.2, 0.3]])
    return MatrixNormalInverseWishart(
        M, np.diag([0.5, 2.0]), 7.0, np.array([[2.0, 0.3], [0.3, 1.0]]), 1
    )


def _reg_a():
    M = np.array([[1.0, 0.0], [0.5, -0.5]])
    return MatrixNormalInverseWishart(
        M, np.diag([0.25, 1.0]), 9.0, np.array([[3.0, 0.5], [0.5, 2.0]]), 1
    )


def _reg_b():
    M = np.array([[-0.3, 0.8], [0.1, 0.2]])
    V = np.array([[1.0, 0.2], [0.2, 0.5]])
    return MatrixNormalInverseWishart(M, V, 12.0, np.diag([1.5, 0.5]), 1)


def _plain_lib(**kw):
    lib = SituationLibrary(3, **kw)
    lib.add(_MEAN_A, _COV_A, 7)
    lib.add(_MEAN_B, _COV_B, 5)
    return lib


def _cond_lib(min_variance=0.05, **kw):
    lib = SituationLibrary(3, min_variance=min_variance, regression_prior=_prior(), **kw)
    lib.add(_MEAN_A, _COV_A, 7, _reg_a())
    lib.add(_MEAN_B, _COV_B, 5, _reg_b())
    return lib


def _points():
    return np.random.default_rng(0).normal(size=(4, 3))


def _plain_by_hand(X, means, covs):
    """(distances, half log-determinants) by solve/slogdet, one entry at a time."""
    d = np.array(
        [
            [np.sqrt((x - m) @ np.linalg.solve(c, x - m)) for m, c in zip(means, covs, strict=True)]
            for x in X
        ]
    )
    return d, np.array([0.5 * np.linalg.slogdet(c)[1] for c in covs])


def _cond_by_hand(X, regs, min_variance):
    """Residual Mahalanobis distances: e = x[1:] - M^T [x0, 1] against
    Sigma = Psi / (nu - q - 1) + min_variance I."""
    sigmas = [r.Psi / (r.nu - 3.0) + min_variance * np.eye(2) for r in regs]
    rows = []
    for x in X:
        z = np.array([x[0], 1.0])
        e = [x[1:] - r.M.T @ z for r in regs]
        rows.append([np.sqrt(ek @ np.linalg.solve(s, ek)) for ek, s in zip(e, sigmas, strict=True)])
    return np.array(rows), np.array([0.5 * np.linalg.slogdet(s)[1] for s in sigmas])


# ------------------------------------------------------------------ to_arrays


def test_to_arrays_of_a_plain_library_pins_keys_dtypes_shapes_and_values():
    lib = _plain_lib()
    out = lib.to_arrays()
    assert set(out) == {"means", "covariances", "supports"}
    assert out["means"].dtype == np.float64 and out["means"].shape == (2, 3)
    assert out["covariances"].dtype == np.float64 and out["covariances"].shape == (2, 3, 3)
    assert out["supports"].dtype == np.int64 and out["supports"].shape == (2,)
    np.testing.assert_array_equal(out["means"], np.stack([_MEAN_A, _MEAN_B]))
    np.testing.assert_array_equal(out["covariances"], np.stack([_COV_A, _COV_B]))
    np.testing.assert_array_equal(out["supports"], [7, 5])
    out["means"][:] = 99.0  # a copy: the library's cache is untouched
    np.testing.assert_array_equal(lib.to_arrays()["means"], np.stack([_MEAN_A, _MEAN_B]))


def test_to_arrays_of_an_empty_library_keeps_the_dtypes():
    """to_arrays 17, 19: ``supports`` of no entries is int64 (numpy's default is float64)."""
    out = SituationLibrary(3).to_arrays()
    assert set(out) == {"means", "covariances", "supports"}
    assert out["means"].shape == (0, 3) and out["covariances"].shape == (0, 3, 3)
    assert out["supports"].dtype == np.int64 and out["supports"].shape == (0,)
    cond = SituationLibrary(3, regression_prior=_prior()).to_arrays()
    assert set(cond) == {"means", "covariances", "supports", "reg_M", "reg_V", "reg_Psi", "reg_nu"}
    assert cond["supports"].dtype == np.int64
    assert cond["reg_M"].shape == (0, 2, 2) and cond["reg_V"].shape == (0, 2, 2)
    assert cond["reg_Psi"].shape == (0, 2, 2)
    assert cond["reg_nu"].shape == (0,) and cond["reg_nu"].dtype == np.float64


def test_to_arrays_writes_the_floor_as_a_copy():
    """to_arrays 21, 22, 23."""
    floor = np.diag([0.2, 0.05, 0.1])
    lib = _plain_lib(floor=floor)
    out = lib.to_arrays()
    assert set(out) == {"means", "covariances", "supports", "floor"}
    assert out["floor"].dtype == np.float64
    np.testing.assert_array_equal(out["floor"], floor)
    out["floor"][:] = 0.0
    np.testing.assert_array_equal(lib.floor, floor)


def test_to_arrays_of_a_conditional_library_writes_every_regression():
    """to_arrays 24-63, 65: the four reg_* arrays, their names, (K, p, q) / (K, p, p) /
    (K, q, q) / (K,) shapes and values."""
    out = _cond_lib().to_arrays()
    keys = {"means", "covariances", "supports", "reg_M", "reg_V", "reg_Psi", "reg_nu"}
    assert set(out) == keys
    a, b = _reg_a(), _reg_b()
    for key, attr, shape in (
        ("reg_M", "M", (2, 2, 2)),
        ("reg_V", "V", (2, 2, 2)),
        ("reg_Psi", "Psi", (2, 2, 2)),
    ):
        assert out[key].shape == shape and out[key].dtype == np.float64, key
        np.testing.assert_array_equal(out[key], np.stack([getattr(a, attr), getattr(b, attr)]))
    assert out["reg_nu"].dtype == np.float64
    np.testing.assert_array_equal(out["reg_nu"], [9.0, 12.0])
    np.testing.assert_array_equal(out["supports"], [7, 5])


def test_to_arrays_of_a_one_entry_conditional_library_keeps_the_entry_axis():
    """to_arrays 34, 45, 56 (a (p, q) reshape drops the K axis only when K = 1)."""
    lib = SituationLibrary(3, regression_prior=_prior())
    lib.add(_MEAN_A, _COV_A, 7, _reg_a())
    out = lib.to_arrays()
    assert out["reg_M"].shape == (1, 2, 2)
    assert out["reg_V"].shape == (1, 2, 2)
    assert out["reg_Psi"].shape == (1, 2, 2)
    assert out["reg_nu"].shape == (1,)
    assert out["means"].shape == (1, 3) and out["covariances"].shape == (1, 3, 3)


# ------------------------------------------------------------------ from_arrays


def test_from_arrays_round_trips_a_plain_library_exactly_with_its_settings():
    """from_arrays 1-8 (the floor), 12 (the settings passed on)."""
    floor = np.diag([0.2, 0.05, 0.1])
    lib = _plain_lib(shrinkage=0.3, min_variance=0.01, match="likelihood", floor=floor)
    back = SituationLibrary.from_arrays(
        lib.to_arrays(), 3, shrinkage=0.3, min_variance=0.01, match="likelihood"
    )
    assert len(back) == 2 and not back.conditional
    assert back.shrinkage == 0.3 and back.min_variance == 0.01 and back.match == "likelihood"
    np.testing.assert_array_equal(back.floor, floor)
    for got, want in zip(back, lib, strict=True):
        assert got.id == want.id and got.support == want.support and type(got.support) is int
        np.testing.assert_array_equal(got.mean, want.mean)
        np.testing.assert_array_equal(got.covariance, want.covariance)
    for key, value in lib.to_arrays().items():
        np.testing.assert_array_equal(back.to_arrays()[key], value)
    X = _points()
    np.testing.assert_array_equal(back.scores(X), lib.scores(X))
    # no floor saved: none loaded
    assert SituationLibrary.from_arrays(_plain_lib().to_arrays(), 3).floor is None


def test_from_arrays_round_trips_a_conditional_library_exactly():
    """from_arrays 28-42, 46-57, 59, 76, 80 (every regression rebuilt and attached)."""
    lib = _cond_lib()
    back = SituationLibrary.from_arrays(
        lib.to_arrays(), 3, min_variance=0.05, regression_prior=_prior()
    )
    assert back.conditional and len(back) == 2
    for got, want in zip(back, (_reg_a(), _reg_b()), strict=True):
        r = got.regression
        assert r is not None and r.n_inputs == 1 and type(r.nu) is float
        np.testing.assert_array_equal(r.M, want.M)
        np.testing.assert_array_equal(r.V, want.V)
        np.testing.assert_array_equal(r.Psi, want.Psi)
        assert r.nu == want.nu
    for key, value in lib.to_arrays().items():
        np.testing.assert_array_equal(back.to_arrays()[key], value)
    X = _points()
    np.testing.assert_array_equal(back.distances(X), lib.distances(X))
    empty = SituationLibrary(3, regression_prior=_prior())
    assert len(SituationLibrary.from_arrays(empty.to_arrays(), 3, regression_prior=_prior())) == 0


_SHAPES = "situation arrays have inconsistent shapes"


@pytest.mark.parametrize(
    "key, bad",
    [
        ("means", np.zeros((2, 4))),  # only the means wrong (from_arrays 20: or -> and)
        ("means", np.zeros((3, 3))),
        ("covariances", np.stack([np.eye(4)] * 2)),  # only the covariances wrong
        ("covariances", np.stack([np.eye(3)] * 3)),
        ("supports", np.array([7, 5, 1])),  # both wrong against the supports
    ],
)
def test_from_arrays_refuses_inconsistent_situation_shapes(key, bad):
    """from_arrays 20, 23, 24, 25."""
    arrays = {**_plain_lib().to_arrays(), key: bad}
    with pytest.raises(ValueError, match=f"^{re.escape(_SHAPES)}$"):
        SituationLibrary.from_arrays(arrays, 3)


@pytest.mark.parametrize("key", ["reg_M", "reg_V", "reg_nu", "reg_Psi"])
def test_from_arrays_refuses_a_regression_array_of_another_length(key):
    """from_arrays 41-45: each reg_* array one entry short."""
    arrays = _cond_lib().to_arrays()
    arrays[key] = arrays[key][:1]
    with pytest.raises(ValueError, match=f"^{re.escape(_SHAPES)}$"):
        SituationLibrary.from_arrays(arrays, 3, regression_prior=_prior())


@pytest.mark.parametrize(
    "key", ["means", "covariances", "supports", "reg_M", "reg_V", "reg_nu", "reg_Psi"]
)
def test_from_arrays_names_a_missing_array(key):
    arrays = _cond_lib().to_arrays()
    del arrays[key]
    with pytest.raises(KeyError, match=f"^'{key}'$"):
        SituationLibrary.from_arrays(arrays, 3, regression_prior=_prior())


def test_from_arrays_refuses_corrupt_entries_with_the_entry_checks_messages():
    plain = _plain_lib().to_arrays()
    means = plain["means"].copy()
    means[1, 2] = np.nan
    with pytest.raises(ValueError, match="^situation parameters must be finite$"):
        SituationLibrary.from_arrays({**plain, "means": means}, 3)
    covs = plain["covariances"].copy()
    covs[0] = -np.eye(3)
    with pytest.raises(ValueError, match="^situation covariance must be positive definite$"):
        SituationLibrary.from_arrays({**plain, "covariances": covs}, 3)
    cond = _cond_lib().to_arrays()
    bad_M = np.zeros((2, 3, 2))  # 3 rows: n_inputs + 1 = 2 expected
    with pytest.raises(ValueError, match=re.escape("M must have shape (2, q), got (3, 2)")):
        SituationLibrary.from_arrays({**cond, "reg_M": bad_M}, 3, regression_prior=_prior())
    bad_nu = np.array([9.0, 0.5])
    with pytest.raises(ValueError, match=re.escape("nu must exceed q - 1 = 1, got 0.5")):
        SituationLibrary.from_arrays({**cond, "reg_nu": bad_nu}, 3, regression_prior=_prior())
    # a regression of 4-D vectors (q = 3) in a 3-D library
    wide = {**cond, "reg_M": np.zeros((2, 2, 3)), "reg_Psi": np.stack([np.eye(3)] * 2)}
    with pytest.raises(ValueError, match="^regression has the wrong dimension$"):
        SituationLibrary.from_arrays(wide, 3, regression_prior=_prior())


# ------------------------------------------------------------------ add / _make


def test_add_casts_and_flattens_the_entry_parameters():
    """_make 2, 4, 6, 13, 15: integer (1, d) mean and integer covariance become float64
    (d,) and (d, d)."""
    lib = SituationLibrary(3)
    sit = lib.add([[1, 2, 3]], [[2, 0, 0], [0, 1, 0], [0, 0, 4]], 3)
    assert sit.mean.shape == (3,) and sit.mean.dtype == np.float64
    assert sit.covariance.shape == (3, 3) and sit.covariance.dtype == np.float64
    np.testing.assert_array_equal(sit.mean, [1.0, 2.0, 3.0])
    assert sit.id == 0 and sit.support == 3 and type(sit.support) is int and sit.regression is None


@pytest.mark.parametrize(
    "mean, cov",
    [
        ([np.nan, 0.0, 0.0], np.eye(3)),  # only the mean (_make 17: and -> or)
        ([0.0, 0.0, 0.0], np.diag([1.0, np.inf, 1.0])),  # only the covariance
    ],
)
def test_add_refuses_non_finite_parameters(mean, cov):
    """_make 17, 22, 23, 24."""
    with pytest.raises(ValueError, match="^situation parameters must be finite$"):
        SituationLibrary(3).add(mean, cov, 2)


def test_add_refuses_a_covariance_that_is_not_positive_definite():
    """_make 26, 27, 28."""
    with pytest.raises(ValueError, match="^situation covariance must be positive definite$"):
        SituationLibrary(3).add(np.zeros(3), np.diag([1.0, 0.0, 1.0]), 2)


def test_add_checks_the_regression_against_the_library():
    """_make 31-33 (the mismatch message both ways), 36-39 (the dimension check)."""
    msg = "a conditional library needs a regression per situation (only it)"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        SituationLibrary(3, regression_prior=_prior()).add(_MEAN_A, _COV_A, 2)
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        SituationLibrary(3).add(_MEAN_A, _COV_A, 2, _reg_a())
    wide = MatrixNormalInverseWishart(np.zeros((2, 3)), np.eye(2), 9.0, np.eye(3), 1)
    with pytest.raises(ValueError, match="^regression has the wrong dimension$"):
        SituationLibrary(3, regression_prior=_prior()).add(_MEAN_A, _COV_A, 2, wide)
    sit = SituationLibrary(3, regression_prior=_prior()).add(_MEAN_A, _COV_A, 2, _reg_a())
    assert sit.regression is not None
    np.testing.assert_array_equal(sit.coef, _reg_a().M)


def test_add_refuses_a_frozen_library_with_the_whole_message():
    """add 2."""
    lib = SituationLibrary(3)
    lib.freeze()
    msg = "the situation library is frozen (test phase); unfreeze() first"
    with pytest.raises(RuntimeError, match=f"^{re.escape(msg)}$"):
        lib.add(_MEAN_A, _COV_A, 2)
    lib.unfreeze()
    assert lib.add(_MEAN_A, _COV_A, 2).id == 0


# ------------------------------------------------------------------ add_run


def test_add_run_checks_its_run_with_the_runs_name():
    """add_run 3, 4, 8, 9."""
    lib = SituationLibrary(3)
    with pytest.raises(
        ValueError, match=f"^{re.escape('run must have 3 columns, got shape (4, 2)')}$"
    ):
        lib.add_run(np.zeros((4, 2)))
    bad = np.zeros((4, 3))
    bad[1, 1] = np.inf
    with pytest.raises(
        ValueError, match=f"^{re.escape('run has non-finite entries (NaN or inf)')}$"
    ):
        lib.add_run(bad)
    assert len(lib) == 0


def test_add_run_of_a_conditional_library_fits_the_runs_regression():
    """add_run 20, 22, 24, 28, 32, _make 44, 49, add 9: the entry carries the prior's
    posterior after the run (the batch update, compared with one-row updates)."""
    a, _ = _runs()
    lib = SituationLibrary(3, regression_prior=_prior())
    sit = lib.add_run(a)
    post = _prior()
    for x in a:
        post = post.update(x)
    r = sit.regression
    assert r is not None and r.nu == 7.0 + len(a)
    np.testing.assert_allclose(r.M, post.M, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r.V, post.V, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r.Psi, post.Psi, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sit.mean, a.mean(axis=0), rtol=1e-13)
    np.testing.assert_allclose(sit.covariance, shrunk_covariance(a, 0.1, 1e-6), rtol=1e-13)
    d, _ = _cond_by_hand(_points(), [r], 1e-6)
    np.testing.assert_allclose(lib.distances(_points()), d, rtol=1e-10)


# ------------------------------------------------------------------ distances / scores


def test_conditional_distances_and_scores_are_the_residual_mahalanobis_by_hand():
    """_store 2-6, 13; _whitened 1-15; add 25, 28 (one cache row per entry)."""
    X = _points()
    want_d, half = _cond_by_hand(X, [_reg_a(), _reg_b()], 0.05)
    np.testing.assert_allclose(_cond_lib().distances(X), want_d, rtol=1e-12)
    lik = _cond_lib(match="likelihood").scores(X)
    np.testing.assert_allclose(lik, 0.5 * want_d**2 + half[None, :], rtol=1e-12)
    assert lik.dtype == np.float64 and lik.shape == (4, 2)


def test_plain_scores_are_the_distance_or_the_negative_log_density_by_hand():
    """scores 3-9, add 32 (a float64 cache of half log-determinants)."""
    X = _points()
    want_d, half = _plain_by_hand(X, [_MEAN_A, _MEAN_B], [_COV_A, _COV_B])
    maha = _plain_lib().scores(X)
    np.testing.assert_allclose(maha, want_d, rtol=1e-12)
    np.testing.assert_array_equal(maha, _plain_lib().distances(X))
    lik = _plain_lib(match="likelihood").scores(X)
    assert lik.dtype == np.float64
    np.testing.assert_allclose(lik, 0.5 * want_d**2 + half[None, :], rtol=1e-12)
    assert np.all(np.abs(half) > 0.05)  # the log-determinants do matter here


# ------------------------------------------------------------------ closest


def test_closest_returns_minus_one_and_inf_for_no_entries_or_no_points():
    """closest 10, 12, 13, 14."""
    got = SituationLibrary(3).closest(np.zeros((2, 3)))
    assert got == (-1, float("inf")) and type(got[0]) is int
    assert _plain_lib().closest(np.zeros((0, 3))) == (-1, float("inf"))
    X = _points()
    d, _ = _plain_by_hand(X, [_MEAN_A, _MEAN_B], [_COV_A, _COV_B])
    k, dist = _plain_lib().closest(X[:1])  # one point is a window too
    assert k == int(np.argmin(d[0])) and dist == pytest.approx(d[0, k], rel=1e-12)
    k, dist = _plain_lib().closest(X)
    assert k == int(np.argmin(d.mean(axis=0))) and dist == pytest.approx(
        d.mean(axis=0)[k], rel=1e-12
    )
    assert type(k) is int and type(dist) is float


def test_closest_refuses_points_that_are_not_numbers_even_with_no_entries():
    """closest 4, 6: the points are read as float64 before the empty-library shortcut."""
    with pytest.raises(ValueError, match="could not convert string to float"):
        SituationLibrary(3).closest([["a", "b", "c"]])
    assert SituationLibrary(3).closest([["1", "2", "3"]]) == (-1, float("inf"))


# ------------------------------------------------------------------ merge_run (caches, regression)


def test_merge_run_recaches_only_its_own_entry():
    """merge_run 80: the merged entry's whitener, mean and log-determinant go to row k, the
    other entry's stay."""
    a, b = _runs()
    lib = SituationLibrary(3, match="likelihood")
    lib.add_run(a)
    other = lib.add(_MEAN_B, _COV_B, 5)
    merged = lib.merge_run(0, b)
    X = _points()
    d, half = _plain_by_hand(X, [merged.mean, other.mean], [merged.covariance, other.covariance])
    np.testing.assert_allclose(lib.distances(X), d, rtol=1e-11)
    np.testing.assert_allclose(lib.scores(X), 0.5 * d**2 + half[None, :], rtol=1e-11)


def test_merge_run_of_a_conditional_library_pools_the_regression():
    """merge_run 60, 62, 64, 70: the merged entry's regression is the prior's posterior
    after both runs."""
    a, b = _runs()
    lib = SituationLibrary(3, regression_prior=_prior())
    lib.add_run(a)
    merged = lib.merge_run(0, b)
    post = _prior()
    for x in np.vstack([a, b]):
        post = post.update(x)
    r = merged.regression
    assert r is not None and r.nu == 7.0 + 12
    np.testing.assert_allclose(r.M, post.M, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(r.Psi, post.Psi, rtol=1e-10, atol=1e-12)
    d, _ = _cond_by_hand(_points(), [r], 1e-6)
    np.testing.assert_allclose(lib.distances(_points()), d, rtol=1e-10)
