"""Normal-Wishart prior over the mean and precision of a multivariate Gaussian.

Parameterised with a *covariance-like* scale ``T`` (equivalently Sigma ~ IW(nu, T)), which is
the form the changepoint detector updates in place. The paper's Lemma 2 adds a scatter term
``S`` at every one-sample step; that is wrong (the scatter of one sample about its own mean is
zero). The correct one-sample update with ``D = x - mu`` is::

    kappa' = kappa + 1,  nu' = nu + 1,  mu' = mu + D / (kappa + 1),
    T' = T + kappa / (kappa + 1) * D D^T

and ``n`` such updates equal the batch posterior (:meth:`NormalWishart.update_batch`). The
posterior predictive is a multivariate Student-t with ``nu - d + 1`` degrees of freedom,
location ``mu`` and shape ``T (kappa + 1) / (kappa (nu - d + 1))``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import multigammaln

from sa_agents.situation.stats import LOG_PI, shrunk_covariance, student_t_logpdf
from sa_agents.situation.validation import (
    as_matrix,
    as_vector,
    check_positive_finite,
    check_state_kind,
)


class NormalWishart:
    """Normal-Wishart distribution NW(mu, kappa, nu, T) with covariance-like scale ``T``.

    Immutable: :meth:`update` and :meth:`update_batch` return new objects.
    """

    def __init__(self, mu: np.ndarray, kappa: float, nu: float, scale: np.ndarray):
        mu = as_vector(mu, "mu")
        d = mu.shape[0]
        scale = as_matrix(scale, d, "scale")
        if not np.allclose(scale, scale.T, rtol=1e-8, atol=1e-10 * max(1.0, np.abs(scale).max())):
            raise ValueError("scale must be symmetric")
        # the factor the densities use is that of the symmetric scale stored below, so a
        # saved and restored prior (which stores that one) computes the same numbers
        scale = 0.5 * (scale + scale.T)
        try:
            self._chol = np.linalg.cholesky(scale)
        except np.linalg.LinAlgError:
            raise ValueError("scale must be positive definite") from None
        kappa, nu = float(kappa), float(nu)
        check_positive_finite(kappa, "kappa")
        if not (math.isfinite(nu) and nu > d - 1):
            raise ValueError(f"nu must exceed d - 1 = {d - 1} for a proper predictive, got {nu}")
        self.mu = mu
        self.kappa = kappa
        self.nu = nu
        self.scale = scale

    @property
    def dim(self) -> int:
        return self.mu.shape[0]

    @classmethod
    def from_data(
        cls,
        X: np.ndarray,
        kappa: float = 0.1,
        nu: float | None = None,
        shrinkage: float = 1.0,
        min_variance: float = 1e-6,
        scale_from: str = "differences",
    ) -> NormalWishart:
        """A data-driven prior from warm-up data ``X`` (n, d), tuned for changepoint detection.

        Centred on the sample mean. ``E[Sigma]`` is diagonal: by default (``scale_from=
        "differences"``) each variance is half the mean squared successive difference, an
        estimate of the *within-run* variance that is immune to the mean shifts between
        situations (warm-up data usually span several); ``scale_from="sample"`` uses the sample
        covariance shrunk toward its diagonal by ``shrinkage`` instead. Diagonal, because fifty
        warm-up vectors estimate 26 variances well but not 325 correlations, and a prior
        confident in noisy correlations fires on iid data.

        ``kappa = 0.1``: the mean is barely pinned, so a run adopts a new situation's mean after
        one or two vectors. ``nu = 3d + 1`` gives the covariance ``2d`` pseudo-observations:
        with the weakest proper choice (``nu = d + 2``) a run of k < d vectors collapses its
        predictive variance along the directions its scatter does not span (to about
        ``E[Sigma]/(k+1)``), so every young run looks wrong and the detector keeps restarting
        (``benchmarks/tune_prior.py`` compares the two; docs/results.md).
        """

        if scale_from not in ("differences", "sample"):
            raise ValueError(f"scale_from must be 'differences' or 'sample', got {scale_from!r}")
        X = as_matrix(X, None, "X")
        n, d = X.shape
        if n < 2:
            raise ValueError(f"from_data needs at least 2 samples, got {n}")
        nu = float(3 * d + 1) if nu is None else float(nu)
        if not (math.isfinite(nu) and nu > d + 1):
            raise ValueError(
                f"from_data needs a finite nu > d + 1 = {d + 1} so E[Sigma] exists, got {nu}"
            )
        # checked on both paths: a value the chosen path ignores is still a caller's mistake
        if not 0.0 <= shrinkage <= 1.0:
            raise ValueError(f"shrinkage must be in [0, 1], got {shrinkage}")
        check_positive_finite(min_variance, "min_variance")
        if scale_from == "differences":
            # within-run variance from successive differences: immune to the mean shifts
            # between situations that a plain sample variance of mixed warm-up data absorbs
            var = 0.5 * np.mean(np.diff(X, axis=0) ** 2, axis=0)
            cov = np.diag(var) + min_variance * np.eye(d)
        else:
            cov = shrunk_covariance(X, shrinkage=shrinkage, min_variance=min_variance)
        return cls(mu=X.mean(axis=0), kappa=kappa, nu=nu, scale=cov * (nu - d - 1))

    def update(self, x: np.ndarray) -> NormalWishart:
        """Posterior after one more observation ``x`` (the corrected Lemma 2)."""
        x = as_vector(x, "x", self.dim)
        D = x - self.mu
        k = self.kappa
        return NormalWishart(
            mu=self.mu + D / (k + 1.0),
            kappa=k + 1.0,
            nu=self.nu + 1.0,
            scale=self.scale + (k / (k + 1.0)) * np.outer(D, D),
        )

    def update_batch(self, X: np.ndarray) -> NormalWishart:
        """Posterior after observations ``X`` (n, d) at once (DeGroot 1970, Sec. 9.10)."""
        X = as_matrix(X, self.dim, "X")
        n = X.shape[0]
        if n == 0:
            return self
        xbar = X.mean(axis=0)
        C = X - xbar
        S = C.T @ C
        delta = xbar - self.mu
        k = self.kappa
        return NormalWishart(
            mu=(k * self.mu + n * xbar) / (k + n),
            kappa=k + n,
            nu=self.nu + n,
            scale=self.scale + S + (k * n / (k + n)) * np.outer(delta, delta),
        )

    def predictive(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Posterior predictive Student-t as ``(df, loc, shape)``."""
        df = self.nu - self.dim + 1.0
        shape = self.scale * (self.kappa + 1.0) / (self.kappa * df)
        return df, self.mu.copy(), shape

    def logpdf(self, x: np.ndarray) -> float | np.ndarray:
        """Log posterior-predictive density of ``x`` (d,) or a batch (n, d)."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape[-1:] != (self.dim,) or x.ndim > 2:
            raise ValueError(f"x must have shape ({self.dim},) or (n, {self.dim}), got {x.shape}")
        df = self.nu - self.dim + 1.0
        factor = (self.kappa + 1.0) / (self.kappa * df)
        return student_t_logpdf(x, df, self.mu, self._chol * math.sqrt(factor))

    def log_normalizer(self) -> float:
        """log Z of the NW density (up to the data-independent pi^{nd/2} factor of the evidence)."""
        d = self.dim
        logdet = 2.0 * np.sum(np.log(np.diag(self._chol)))
        return float(
            multigammaln(self.nu / 2.0, d)
            - 0.5 * self.nu * logdet
            - 0.5 * d * math.log(self.kappa)
            + 0.5 * self.nu * d * math.log(2.0)
        )

    def log_marginal_likelihood(self, X: np.ndarray) -> float:
        """log p(X) of observations ``X`` (n, d) under this prior, in closed form."""
        X = as_matrix(X, self.dim, "X")
        post = self.update_batch(X)
        n = X.shape[0]
        return (
            post.log_normalizer()
            - self.log_normalizer()
            - 0.5 * n * self.dim * (LOG_PI + math.log(2.0))
        )

    def state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """(JSON-able scalars, arrays) for saving; inverse of :meth:`from_state`."""
        return {"kind": "normal_wishart", "kappa": self.kappa, "nu": self.nu}, {
            "mu": self.mu,
            "scale": self.scale,
        }

    @classmethod
    def from_state(cls, meta: dict, arrays: dict[str, np.ndarray]) -> NormalWishart:
        check_state_kind(meta, "normal_wishart")
        return cls(arrays["mu"], meta["kappa"], meta["nu"], arrays["scale"])

    def expected_covariance(self) -> np.ndarray:
        """E[Sigma] = T / (nu - d - 1), defined for nu > d + 1."""
        if self.nu <= self.dim + 1:
            raise ValueError("E[Sigma] is infinite for nu <= d + 1")
        return self.scale / (self.nu - self.dim - 1.0)

    def __repr__(self) -> str:
        return f"NormalWishart(d={self.dim}, kappa={self.kappa:g}, nu={self.nu:g})"
