"""The library of discovered situations: Gaussian models of the transition distribution.

Each situation is the maximum-likelihood (mean, covariance) of one run of situation vectors,
with the covariance shrunk toward a scaled identity so that it stays invertible even when the
run is short relative to ``d`` or some features are constant (a robot standing still).
Libraries are saved as versioned ``.npz`` files, written atomically.

A *conditional* library (``regression_prior`` given) also fits each run's dynamics, the
regression of ``x[n_inputs:]`` on ``[x[:n_inputs], 1]`` (posterior mean under the
:class:`~sa_agents.situation.regression.MatrixNormalInverseWishart` prior, so a run of a few
tens of vectors is shrunk toward the pooled dynamics), and measures distances on the
residuals of that regression: a situation is then "how the state responds", not "where the
policy happened to drive", which the joint Gaussian mixes in. The symbol still reads the
joint (mean, covariance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.stats import shrunk_covariance
from sa_agents.situation.validation import as_matrix

FORMAT = "sa_agents.situation_library"
VERSION = 1


@dataclass(frozen=True)
class Situation:
    """One situation: a Gaussian over situation vectors and how many vectors it was fit on;
    in a conditional library also the posterior of its dynamics regression."""

    id: int
    mean: np.ndarray
    covariance: np.ndarray
    support: int
    regression: MatrixNormalInverseWishart | None = None

    @property
    def precision_cholesky(self) -> np.ndarray:
        """Upper factor U with ``precision = U^T U`` (Mahalanobis distance = ||U (x - mu)||)."""
        return np.linalg.inv(np.linalg.cholesky(self.covariance))

    @property
    def coef(self) -> np.ndarray | None:
        """(n_inputs + 1, q) posterior-mean regression coefficients, or None."""
        return None if self.regression is None else self.regression.M

    @property
    def residual_covariance(self) -> np.ndarray | None:
        """Posterior mean of the regression's noise covariance, or None."""
        r = self.regression
        return None if r is None else r.Psi / (r.nu - r.n_outputs - 1.0)


def _unshrink(cov: np.ndarray, support: int, shrinkage: float, min_variance: float) -> np.ndarray:
    """Scatter matrix ``n S`` of a run from its shrunk covariance (inverse of
    :func:`shrunk_covariance`), so that runs can be pooled exactly."""
    S = cov / (1.0 - shrinkage) if shrinkage < 1.0 else np.diag(np.diag(cov))
    np.fill_diagonal(S, np.diag(cov) - min_variance)
    return support * S


def _check_floor(floor: np.ndarray) -> np.ndarray:
    """A covariance added to every entry: square, symmetric, positive semi-definite."""
    if floor.shape[0] != floor.shape[1] or not np.allclose(floor, floor.T, rtol=1e-8, atol=1e-12):
        raise ValueError(f"floor must be a square symmetric matrix, got shape {floor.shape}")
    if np.linalg.eigvalsh(floor).min() < -1e-12 * max(1.0, float(np.abs(floor).max())):
        raise ValueError("floor must be positive semi-definite")
    return floor


class SituationLibrary:
    """Situations discovered so far, with Mahalanobis-distance lookup.

    The library grows by :meth:`add_run`; :meth:`merge_run` pools a run into an existing
    entry (exactly: the pooled MLE and, for a conditional library, the regression posterior
    of all its runs). ``frozen`` libraries refuse both (test phase). With
    ``regression_prior`` the distances are those of the regression residuals (module
    docstring); :meth:`scores` is what the identifier sums to pick the closest entry: the
    Mahalanobis distance (``match="mahalanobis"``, the paper's) or the negative log density
    (``match="likelihood"``), which also charges an entry for a wider covariance (by
    Mahalanobis distance alone a broad entry looks close to everything).
    """

    def __init__(
        self,
        dim: int,
        shrinkage: float = 0.1,
        min_variance: float = 1e-6,
        regression_prior: MatrixNormalInverseWishart | None = None,
        match: str = "mahalanobis",
        floor: np.ndarray | None = None,
    ):
        if int(dim) < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        if match not in ("mahalanobis", "likelihood"):
            raise ValueError(f"match must be 'mahalanobis' or 'likelihood', got {match!r}")
        if regression_prior is not None and regression_prior.dim != int(dim):
            raise ValueError(f"regression prior has dim {regression_prior.dim}, library {dim}")
        self.dim = int(dim)
        self.shrinkage = float(shrinkage)
        self.min_variance = float(min_variance)
        self.regression_prior = regression_prior
        self.match = match
        #: added to every entry's covariance: the spread of a situation *between* its runs,
        #: which one run's covariance does not see (None: nothing added)
        self.floor = None if floor is None else _check_floor(as_matrix(floor, self.dim, "floor"))
        self.frozen = False
        self._situations: list[Situation] = []
        q = self.dim if regression_prior is None else regression_prior.n_outputs
        self._q = q
        self._whiteners = np.zeros((0, q, q))  # (K, q, q) L^-1 per situation
        self._means = np.zeros((0, self.dim))
        self._coefs = np.zeros((0, self.dim - q + 1, q))
        self._half_logdets = np.zeros(0)

    @property
    def conditional(self) -> bool:
        return self.regression_prior is not None

    def __len__(self) -> int:
        return len(self._situations)

    def __getitem__(self, i: int) -> Situation:
        return self._situations[i]

    def __iter__(self):
        return iter(self._situations)

    def freeze(self) -> None:
        self.frozen = True

    def unfreeze(self) -> None:
        self.frozen = False

    def add_run(self, X: np.ndarray) -> Situation:
        """Create a situation from the MLE of a run ``X`` (n, d)."""
        X = as_matrix(X, self.dim, "run")
        cov = shrunk_covariance(X, self.shrinkage, self.min_variance)
        if self.floor is not None:
            cov = cov + self.floor
        reg = None if self.regression_prior is None else self.regression_prior.update_batch(X)
        return self.add(X.mean(axis=0), cov, X.shape[0], reg)

    def merge_run(self, k: int, X: np.ndarray) -> Situation:
        """Pool run ``X`` into situation ``k`` (same id): the mean of all its vectors, the
        pooled *within-run* covariance (plus the floor), and for a conditional library the
        regression posterior of all its runs."""
        if self.frozen:
            raise RuntimeError("the situation library is frozen (test phase); unfreeze() first")
        X = as_matrix(X, self.dim, "run")
        old = self._situations[k]
        n0, n1 = old.support, X.shape[0]
        n = n0 + n1
        mean = (n0 * old.mean + X.sum(axis=0)) / n
        own = old.covariance if self.floor is None else old.covariance - self.floor
        scatter = _unshrink(own, n0, self.shrinkage, self.min_variance)
        C = X - X.mean(axis=0)
        # within-run scatter only: the spread between runs is the floor's to represent; pooling
        # it too lets one wrong merge widen an entry until it swallows its neighbours
        scatter = scatter + C.T @ C
        S = scatter / n
        cov = (
            (1.0 - self.shrinkage) * S
            + self.shrinkage * np.diag(np.diag(S))
            + self.min_variance * np.eye(self.dim)
        )
        if self.floor is not None:
            cov = cov + self.floor
        reg = None if old.regression is None else old.regression.update_batch(X)
        sit = self._make(k, mean, 0.5 * (cov + cov.T), n, reg)
        cached = self._cached(sit)
        self._situations[k] = sit
        self._store(k, sit, cached)
        return sit

    def add(
        self,
        mean: np.ndarray,
        covariance: np.ndarray,
        support: int,
        regression: MatrixNormalInverseWishart | None = None,
    ) -> Situation:
        if self.frozen:
            raise RuntimeError("the situation library is frozen (test phase); unfreeze() first")
        sit = self._make(len(self._situations), mean, covariance, support, regression)
        cached = self._cached(sit)
        self._situations.append(sit)
        self._whiteners = np.concatenate([self._whiteners, np.zeros((1, self._q, self._q))])
        self._means = np.concatenate([self._means, np.zeros((1, self.dim))])
        self._coefs = np.concatenate([self._coefs, np.zeros((1, *self._coefs.shape[1:]))])
        self._half_logdets = np.append(self._half_logdets, 0.0)
        self._store(len(self._situations) - 1, sit, cached)
        return sit

    def _make(self, k, mean, covariance, support, regression) -> Situation:
        """Validate and build one entry (a corrupt saved file fails here, by name)."""
        mean = np.asarray(mean, dtype=np.float64).reshape(self.dim)
        covariance = np.asarray(covariance, dtype=np.float64).reshape(self.dim, self.dim)
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(covariance))):
            raise ValueError("situation parameters must be finite")
        # cholesky reads one triangle only: an asymmetric matrix would pass it and then be
        # used as two different covariances (distances from one triangle, the symbol and
        # merges from the whole)
        if not np.allclose(covariance, covariance.T, rtol=1e-8, atol=1e-12):
            raise ValueError("situation covariance must be symmetric")
        try:
            np.linalg.cholesky(covariance)
        except np.linalg.LinAlgError:
            raise ValueError("situation covariance must be positive definite") from None
        n = np.asarray(support)
        if n.ndim != 0 or not np.isfinite(n) or n != np.round(n) or n < 1:
            raise ValueError(f"situation support must be an integer >= 1, got {support}")
        if self.conditional != (regression is not None):
            raise ValueError("a conditional library needs a regression per situation (only it)")
        if regression is not None:
            if regression.dim != self.dim:
                raise ValueError("regression has the wrong dimension")
            q = regression.n_outputs
            if not regression.nu > q + 1:  # E[Sigma] = Psi / (nu - q - 1), the metric
                raise ValueError(
                    f"a situation's regression needs nu > q + 1 = {q + 1} (a noise "
                    f"covariance to measure residuals with), got {regression.nu}"
                )
        return Situation(k, mean, 0.5 * (covariance + covariance.T), int(n), regression)

    def _cached(self, sit: Situation) -> tuple[np.ndarray, np.ndarray | None, float]:
        """Entry ``sit``'s whitener ``L^-1``, regression coefficients and half log-determinant
        (computed before anything is stored, so a failure leaves the library unchanged)."""
        if sit.regression is not None:
            metric = sit.residual_covariance + self.min_variance * np.eye(self._q)
        else:
            metric = sit.covariance
        L = np.linalg.cholesky(metric)  # positive definite: _make checked both kinds
        return np.linalg.inv(L), sit.coef, float(np.sum(np.log(np.diag(L))))

    def _store(self, k: int, sit: Situation, cached: tuple) -> None:
        """Cache the whitener, mean, coefficients and log-determinant of entry ``k``."""
        whitener, coef, half_logdet = cached
        self._whiteners[k] = whitener
        if coef is not None:
            self._coefs[k] = coef
        self._means[k] = sit.mean
        self._half_logdets[k] = half_logdet

    def _whitened(self, X: np.ndarray) -> np.ndarray:
        """(n, K, q): every row's whitened deviation (or regression residual) per situation."""
        if self.conditional:
            ni = self.dim - self._q
            Z = np.hstack([X[:, :ni], np.ones((len(X), 1))])
            E = X[:, None, ni:] - np.einsum("np,kpq->nkq", Z, self._coefs)
        else:
            E = X[:, None, :] - self._means[None]
        return np.einsum("kij,nkj->nki", self._whiteners, E)

    def distances(self, X: np.ndarray) -> np.ndarray:
        """Mahalanobis distance of every row of ``X`` (n, d) to every situation: (n, K)
        (of the regression residuals, for a conditional library)."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if len(self) == 0:
            return np.zeros((X.shape[0], 0))
        Z = self._whitened(X)
        return np.sqrt(np.sum(Z * Z, axis=-1))

    def scores(self, X: np.ndarray) -> np.ndarray:
        """What the closest entry minimizes, summed over a window: (n, K)."""
        d = self.distances(X)
        if self.match == "mahalanobis":
            return d
        return 0.5 * d * d + self._half_logdets[None, :]

    def closest(self, X: np.ndarray) -> tuple[int, float]:
        """(id, average Mahalanobis distance) of the situation closest to the points ``X``.

        Returns ``(-1, inf)`` for an empty library or no points.
        """
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if len(self) == 0 or X.shape[0] == 0:
            return -1, float("inf")
        avg = self.distances(X).mean(axis=0)
        k = int(np.argmin(avg))
        return k, float(avg[k])

    # ------------------------------------------------------------ persistence
    def to_arrays(self) -> dict[str, np.ndarray]:
        K = len(self)
        out = {
            "means": self._means.copy(),
            "covariances": np.array([s.covariance for s in self]).reshape(K, self.dim, self.dim),
            "supports": np.array([s.support for s in self], dtype=np.int64),
        }
        if self.floor is not None:
            out["floor"] = self.floor.copy()
        if self.conditional:
            p, q = self._coefs.shape[1:]
            regs = [s.regression for s in self]
            out["reg_M"] = np.array([r.M for r in regs]).reshape(K, p, q)
            out["reg_V"] = np.array([r.V for r in regs]).reshape(K, p, p)
            out["reg_Psi"] = np.array([r.Psi for r in regs]).reshape(K, q, q)
            out["reg_nu"] = np.array([r.nu for r in regs], dtype=np.float64)
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], dim: int, **kwargs) -> SituationLibrary:
        if "floor" in arrays:
            kwargs = {**kwargs, "floor": arrays["floor"]}
        lib = cls(dim, **kwargs)
        means, covs, sup = arrays["means"], arrays["covariances"], arrays["supports"]
        if sup.ndim != 1 or means.shape != (len(sup), dim) or covs.shape != (len(sup), dim, dim):
            raise ValueError("situation arrays have inconsistent shapes")
        regs: list = [None] * len(sup)
        if lib.conditional:
            ni = lib.regression_prior.n_inputs
            keys = ("reg_M", "reg_V", "reg_nu", "reg_Psi")
            if arrays["reg_nu"].ndim != 1 or any(len(arrays[k]) != len(sup) for k in keys):
                raise ValueError("situation arrays have inconsistent shapes")
            regs = [
                MatrixNormalInverseWishart(M, V, float(nu), Psi, ni)
                for M, V, nu, Psi in zip(*(arrays[k] for k in keys), strict=True)
            ]
        for m, c, n, r in zip(means, covs, sup, regs, strict=True):
            lib.add(m, c, n, r)
        return lib
