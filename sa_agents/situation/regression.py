"""Matrix-normal inverse-Wishart prior for the *conditional* transition model.

The paper models the joint distribution of ``x = [f(s_prev); a; f(s)]``. Its marginal part
(where the robot is headed, what the policy commands) changes all the time without any
hidden condition changing, and every new run must pay to re-learn it. The dynamics are the
conditional ``p(f(s) | f(s_prev), a)``; modelling just that, as a Bayesian multivariate
linear regression ``y = B^T z + e``, ``e ~ N(0, Sigma)``, ``z = [f(s_prev); a; 1]``,
``y = f(s)``, makes a changepoint mean "the dynamics changed", not "the policy changed".

Conjugate prior ``Sigma ~ IW(nu, Psi)``, ``B | Sigma ~ MN(M, V, Sigma)``. One-sample update
with ``h = z^T V z`` and residual ``e = y - M^T z``::

    V' = V - (V z)(V z)^T / (1 + h),   M' = M + (V z) e^T / (1 + h),
    Psi' = Psi + e e^T / (1 + h),       nu' = nu + 1

Predictive of ``y`` given ``z``: Student-t, ``nu - q + 1`` dof, location ``M^T z``, shape
``Psi (1 + h) / (nu - q + 1)``. Rows passed to this class are whole situation vectors ``x``;
the first ``n_inputs`` entries are the regressors.
"""

from __future__ import annotations

import math

import numpy as np

from sa_agents.situation.stats import LOG_PI, student_t_logpdf
from sa_agents.situation.validation import (
    as_matrix,
    as_vector,
    check_positive_finite,
    check_state_kind,
)


class MatrixNormalInverseWishart:
    """MNIW(M, V, nu, Psi) over the regression of ``x[n_inputs:]`` on ``[x[:n_inputs], 1]``."""

    def __init__(self, M: np.ndarray, V: np.ndarray, nu: float, Psi: np.ndarray, n_inputs: int):
        M = np.asarray(M, dtype=np.float64)
        if M.ndim != 2 or M.shape[0] != int(n_inputs) + 1:
            raise ValueError(f"M must have shape ({int(n_inputs) + 1}, q), got {M.shape}")
        p, q = M.shape
        V = as_matrix(V, p, "V")
        Psi = as_matrix(Psi, q, "Psi")
        if not np.all(np.isfinite(M)):
            raise ValueError("M has non-finite entries")
        for name, A in (("V", V), ("Psi", Psi)):
            if A.shape[0] != A.shape[1] or not np.allclose(A, A.T, rtol=1e-8, atol=1e-12):
                raise ValueError(f"{name} must be square and symmetric")
            try:
                np.linalg.cholesky(A)
            except np.linalg.LinAlgError:
                raise ValueError(f"{name} must be positive definite") from None
        nu = float(nu)
        if not (math.isfinite(nu) and nu > q - 1):
            raise ValueError(f"nu must exceed q - 1 = {q - 1}, got {nu}")
        self.M, self.V, self.nu, self.Psi = M, 0.5 * (V + V.T), nu, 0.5 * (Psi + Psi.T)
        self.n_inputs = int(n_inputs)
        self._cache: tuple[np.ndarray, float, float] | None = None

    @classmethod
    def _posterior(cls, M, V, nu, Psi, n_inputs) -> MatrixNormalInverseWishart:
        """A posterior computed from a valid model and finite data: symmetrised, not checked
        again (the checks cost more than the update on the identifier's hot path)."""
        out = cls.__new__(cls)
        out.M, out.V, out.nu, out.Psi = M, 0.5 * (V + V.T), float(nu), 0.5 * (Psi + Psi.T)
        out.n_inputs = int(n_inputs)
        out._cache = None
        return out

    def _inverse_and_logdets(self) -> tuple[np.ndarray, float, float]:
        """``(V^-1, log|V|, log|Psi|)``, computed once (a model is never changed in place)."""
        if self._cache is None:
            Lv = np.linalg.cholesky(self.V)
            Vinv = _cho_inverse(Lv)
            self._cache = (Vinv, _cho_logdet(Lv), _cho_logdet(np.linalg.cholesky(self.Psi)))
        return self._cache

    @property
    def n_outputs(self) -> int:
        return self.M.shape[1]

    @property
    def dim(self) -> int:
        """Length of the situation vectors this model reads."""
        return self.n_inputs + self.n_outputs

    def split(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Regressors ``Z`` (with a constant column) and targets ``Y`` of rows ``X`` (n, dim)."""
        X = as_matrix(X, self.dim, "X")
        Z = np.hstack([X[:, : self.n_inputs], np.ones((len(X), 1))])
        return Z, X[:, self.n_inputs :]

    @classmethod
    def from_data(
        cls,
        X: np.ndarray,
        n_inputs: int,
        strength: float = 20.0,
        nu: float | None = None,
        min_variance: float = 1e-6,
        differences: bool = False,
    ) -> MatrixNormalInverseWishart:
        """A prior from warm-up vectors: the pooled least-squares dynamics as the mean,
        ``strength`` pseudo-observations' worth of confidence in them (a g-prior), and the
        pooled residual variances (diagonal) as ``E[Sigma]`` with ``2q`` pseudo-observations
        (``nu = 3q + 1``; see ``NormalWishart.from_data`` for why a proper, not minimal, nu).

        ``strength = 20``: a new run starts near the pooled dynamics instead of re-learning
        all p x q coefficients from scratch, whose Occam cost otherwise hides real changes.
        The price: the cheaper a new run, the more readily the detector accepts one on weak
        evidence (``tests/situation/test_regression.py`` pins a synthetic case; the
        measured trade-off is in docs/results.md, "Identification").

        ``differences=True`` estimates the slopes from successive differences (``y_t -
        y_{t-1}`` on ``z_t - z_{t-1}``), the intercept from the mean remaining residual and
        the noise variance from half the mean squared successive difference of the residuals,
        as ``NormalWishart.from_data`` does for its variance: a situation that shifts the
        dynamics by a constant cancels in every difference but the few at its switches,
        while pooled least squares on warm-up data that holds several situations, each under
        a few different commands, absorbs their offsets into the slopes (the residuals of the
        very runs the warm-up saw then look nominal).
        """
        X = as_matrix(X, None, "X")
        n_inputs = int(n_inputs)
        if not 0 < n_inputs < X.shape[1]:
            raise ValueError(f"n_inputs must be in (0, {X.shape[1]}), got {n_inputs}")
        if X.shape[0] < 2:
            raise ValueError(f"from_data needs at least 2 samples, got {X.shape[0]}")
        Z = np.hstack([X[:, :n_inputs], np.ones((len(X), 1))])
        Y = X[:, n_inputs:]
        n, p = Z.shape
        q = Y.shape[1]
        nu = float(3 * q + 1) if nu is None else float(nu)
        if not (math.isfinite(nu) and nu > q + 1):
            raise ValueError(
                f"nu must be finite and exceed q + 1 = {q + 1} so E[Sigma] exists, got {nu}"
            )
        check_positive_finite(strength, "strength")
        check_positive_finite(min_variance, "min_variance")
        G = Z.T @ Z / n
        ridge = 1e-3 * max(float(np.mean(np.diag(G))), 1e-12) * np.eye(p)
        if differences and n >= 3:
            dZ, dY = np.diff(Z[:, :-1], axis=0), np.diff(Y, axis=0)
            Gd = dZ.T @ dZ / len(dZ)
            rd = 1e-3 * max(float(np.mean(np.diag(Gd))), 1e-12) * np.eye(p - 1)
            slopes = np.linalg.solve(Gd + rd, dZ.T @ dY / len(dZ))
            intercept = np.mean(Y - Z[:, :-1] @ slopes, axis=0)
            M = np.vstack([slopes, intercept])
            resid = Y - Z @ M
            var = 0.5 * np.mean(np.diff(resid, axis=0) ** 2, axis=0) + min_variance
        else:
            M = np.linalg.solve(G + ridge, Z.T @ Y / n)
            resid = Y - Z @ M
            var = np.mean(resid**2, axis=0) + min_variance
        V = np.linalg.inv(strength * (G + ridge))
        return cls(M, V, nu, np.diag(var) * (nu - q - 1), n_inputs)

    def update(self, x: np.ndarray) -> MatrixNormalInverseWishart:
        """Posterior after one more situation vector (the rank-one update above)."""
        x = as_vector(x, "x", self.dim)
        z = np.append(x[: self.n_inputs], 1.0)
        e = x[self.n_inputs :] - self.M.T @ z
        Vz = self.V @ z
        s = 1.0 + z @ Vz
        return self._posterior(
            self.M + np.outer(Vz, e) / s,
            self.V - np.outer(Vz, Vz) / s,
            self.nu + 1.0,
            self.Psi + np.outer(e, e) / s,
            self.n_inputs,
        )

    def update_batch(self, X: np.ndarray) -> MatrixNormalInverseWishart:
        """Posterior after rows ``X`` (n, dim) at once."""
        Z, Y = self.split(X)
        if len(Z) == 0:
            return self
        return self._update_rows(Z, Y)[0]

    def _update_rows(
        self, Z: np.ndarray, Y: np.ndarray
    ) -> tuple[MatrixNormalInverseWishart, float]:
        """The posterior after design rows ``Z`` / targets ``Y`` and its ``log|V_n|``."""
        V0inv = self._inverse_and_logdets()[0]
        Vn_inv = V0inv + Z.T @ Z
        L = np.linalg.cholesky(Vn_inv)
        Vn = _cho_inverse(L)
        Mn = Vn @ (V0inv @ self.M + Z.T @ Y)
        Psin = self.Psi + Y.T @ Y + self.M.T @ V0inv @ self.M - Mn.T @ Vn_inv @ Mn
        post = self._posterior(Mn, Vn, self.nu + len(Z), Psin, self.n_inputs)
        return post, -_cho_logdet(L)

    def predictive(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Student-t predictive of the targets given the regressors of ``x`` (its targets are
        ignored): ``(df, loc, shape)``."""
        x = as_vector(x, "x", self.dim)
        z = np.append(x[: self.n_inputs], 1.0)
        df = self.nu - self.n_outputs + 1.0
        return df, self.M.T @ z, self.Psi * (1.0 + z @ self.V @ z) / df

    def logpdf(self, x: np.ndarray) -> float:
        """log p(y | z) of one situation vector under the predictive."""
        df, loc, shape = self.predictive(x)
        return float(student_t_logpdf(x[self.n_inputs :], df, loc, np.linalg.cholesky(shape)))

    def log_marginal_likelihood(self, X: np.ndarray) -> float:
        """log p(Y | Z) of rows ``X`` in closed form."""
        Z, Y = self.split(X)
        n, q = len(Z), self.n_outputs
        if n == 0:
            return 0.0
        post, ld_vn = self._update_rows(Z, Y)
        _, ld_v, ld_psi = self._inverse_and_logdets()
        ld_psin = float(np.linalg.slogdet(post.Psi)[1])
        return (
            -0.5 * n * q * LOG_PI
            + _multigammaln(post.nu / 2.0, q)
            - _multigammaln(self.nu / 2.0, q)
            + 0.5 * self.nu * ld_psi
            - 0.5 * post.nu * ld_psin
            + 0.5 * q * (ld_vn - ld_v)
        )

    def state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """(JSON-able scalars, arrays) for saving; inverse of :meth:`from_state`."""
        meta = {"kind": "matrix_normal_inverse_wishart", "nu": self.nu, "n_inputs": self.n_inputs}
        return meta, {"M": self.M, "V": self.V, "Psi": self.Psi}

    @classmethod
    def from_state(cls, meta: dict, arrays: dict[str, np.ndarray]) -> MatrixNormalInverseWishart:
        check_state_kind(meta, "matrix_normal_inverse_wishart")
        return cls(arrays["M"], arrays["V"], meta["nu"], arrays["Psi"], meta["n_inputs"])

    def __repr__(self) -> str:
        p, q = self.M.shape
        return f"MatrixNormalInverseWishart(p={p}, q={q}, nu={self.nu:g})"


def _cho_inverse(L: np.ndarray) -> np.ndarray:
    """``A^-1`` from the Cholesky factor ``L`` of ``A``, symmetric."""
    Linv = np.linalg.inv(L)  # triangular, small
    return Linv.T @ Linv


def _cho_logdet(L: np.ndarray) -> float:
    return 2.0 * float(np.sum(np.log(np.diag(L))))


def _multigammaln(a: float, d: int) -> float:
    """log of the multivariate gamma function (scipy's ``multigammaln``, without its
    per-call checks: it is on the identifier's hot path)."""
    return 0.25 * d * (d - 1) * LOG_PI + sum(math.lgamma(a - 0.5 * j) for j in range(d))
