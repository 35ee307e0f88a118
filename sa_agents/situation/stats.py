"""Statistics helpers of the situation core: Student-t density, shrunk covariance.

One module that depends on nothing else in the package, so the models (Normal-Wishart,
matrix-normal inverse-Wishart) and the library can all use it without an import circle.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import gammaln

from sa_agents.situation.validation import as_matrix, check_positive_finite

LOG_PI = math.log(math.pi)


def student_t_logpdf(
    x: np.ndarray, df: float, loc: np.ndarray, shape_chol: np.ndarray
) -> np.ndarray:
    """Log density of a multivariate Student-t, ``x`` of shape (..., d), Cholesky of the shape."""
    d = loc.shape[0]
    z = np.linalg.solve(shape_chol, (np.atleast_2d(x) - loc).T)  # (d, n)
    maha = np.sum(z * z, axis=0)
    logdet = 2.0 * np.sum(np.log(np.diag(shape_chol)))
    out = (
        gammaln((df + d) / 2.0)
        - gammaln(df / 2.0)
        - 0.5 * d * (math.log(df) + LOG_PI)
        - 0.5 * logdet
        - 0.5 * (df + d) * np.log1p(maha / df)
    )
    return out if np.ndim(x) > 1 else out[0]


def shrunk_covariance(
    X: np.ndarray, shrinkage: float = 0.1, min_variance: float = 1e-6
) -> np.ndarray:
    """MLE covariance of ``X`` (n, d) shrunk toward its own diagonal, plus a variance floor.

    ``(1 - a) S + a diag(S) + min_variance I`` with ``a = shrinkage``: the variances are kept
    (features have very different scales: rates vs. sines) while the correlations, which a
    run of tens of vectors in 26-D estimates poorly, are damped; positive definite for any
    ``n >= 1`` and ``a > 0`` as long as ``min_variance > 0``.
    """
    X = as_matrix(X, None, "X")
    if X.shape[0] < 1:
        raise ValueError("need at least one sample")
    if not 0.0 <= shrinkage <= 1.0:
        raise ValueError(f"shrinkage must be in [0, 1], got {shrinkage}")
    check_positive_finite(min_variance, "min_variance")
    C = X - X.mean(axis=0)
    S = C.T @ C / X.shape[0]
    d = S.shape[0]
    return (1.0 - shrinkage) * S + shrinkage * np.diag(np.diag(S)) + min_variance * np.eye(d)
