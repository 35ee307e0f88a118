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
