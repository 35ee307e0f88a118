"""Multivariate Bayesian online changepoint detection (Adams & MacKay 2007): the run models.

:class:`~sa_agents.situation.run_length.RunLengthDetector` holds the run-length recursion
and the change criterion; the run model is a subclass: :class:`MultivariateBOCD` (the
paper's joint Normal-Wishart model of the situation vectors) or :class:`RegressionBOCD`
(the dynamics alone, matrix-normal inverse-Wishart).

Cost (joint model): every hypothesis keeps ``T^-1`` and ``log|T|``; the predictive Mahalanobis term
``q = D^T T^-1 D`` serves both the Student-t density and the Sherman-Morrison update of
``T^-1``, so a step is O(R d^2) for R hypotheses. Every ``refactor_every`` steps the statistics are
rebuilt exactly from the stored window of observations and re-inverted by Cholesky, which
removes the drift of repeated rank-one updates and checks positive definiteness.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.special import gammaln

from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.run_length import (  # noqa: F401  (re-exported: the detector API)
    BOCDStep,
    RunLengthDetector,
    check_prune_below_hazard,
)
from sa_agents.situation.stats import LOG_PI
from sa_agents.util import single_thread

#: up to this many runs a rank-one update uses numpy broadcasting (one small temporary);
#: beyond it torch's in-place ``baddbmm_`` (no (n, p, p) temporary)
_SMALL_BATCH = 32
_ONE = np.ones(1)  # the regressors' constant


class MultivariateBOCD(RunLengthDetector):
    """BOCD on the joint Normal-Wishart model of the situation vectors (the paper's).

    Every hypothesis keeps ``mu``, ``T^-1`` and ``log|T|``; kappa and nu follow from the run
    length (a run of length k has kappa0 + k and nu0 + k).
    """

    prior_type = NormalWishart

    def _prepare_prior(self) -> None:
        tinv = np.linalg.inv(self.prior.scale)
        self._prior_tinv = 0.5 * (tinv + tinv.T)
        self._prior_logdet = float(np.linalg.slogdet(self.prior.scale)[1])

    def _alloc_stats(self, cap: int) -> None:
        self._mu = np.tile(self.prior.mu, (cap, 1))
        self._tinv = np.tile(self._prior_tinv, (cap, 1, 1))
        self._logdet = np.full(cap, self._prior_logdet)
        self._tables(cap)

    def _stats(self) -> tuple[np.ndarray, ...]:
        return self._mu, self._tinv, self._logdet

    def _prior_distance(self, x: np.ndarray) -> float:
        p = self.prior
        D = x - p.mu
        df = p.nu - self.dim + 1.0
        # the predictive shape is T0 (kappa + 1) / (kappa df); its covariance df / (df - 2)
        # times that: distance in units of the predictive spread
        q = float(D @ self._prior_tinv @ D) * p.kappa * df / (p.kappa + 1.0)
        return q / self.dim

    def _tables(self, cap: int) -> None:
        """Per-run-length constants of the Student-t predictive and the update."""
        d = self.dim
        k = np.arange(cap + 1, dtype=np.float64)
        kappa = self.prior.kappa + k
        df = self.prior.nu + k - d + 1.0
        self._c = kappa / (kappa + 1.0)
        self._inv_kp1 = 1.0 / (kappa + 1.0)
        self._half_df_d = 0.5 * (df + d)
        self._const = (
            gammaln((df + d) / 2.0)
            - gammaln(df / 2.0)
            - 0.5 * d * (np.log(df) + LOG_PI)
            - 0.5 * d * np.log((kappa + 1.0) / (kappa * df))
        )

    def _set_prior(self, slot: int) -> None:
        self._mu[slot] = self.prior.mu
        self._tinv[slot] = self._prior_tinv
        self._logdet[slot] = self._prior_logdet

    def _predict_and_update(
        self, x: np.ndarray, live: slice | np.ndarray, rl: np.ndarray
    ) -> np.ndarray:
        # a slice gives views (updated in place); an index array gives copies, written back
        mu, tinv, logdet = self._mu[live], self._tinv[live], self._logdet[live]
        # predictive log density of x under every hypothesis: O(n d^2)
        D = x - mu
        u = np.matmul(tinv, D[:, :, None])[:, :, 0]
        cq = self._c[rl] * np.einsum("ri,ri->r", u, D)
        logpdf = self._const[rl] - 0.5 * logdet - self._half_df_d[rl] * np.log1p(cq)
        # posterior of every run after x (corrected Lemma 2), T^-1 by Sherman-Morrison
        mu += D * self._inv_kp1[rl][:, None]
        us = u * np.sqrt(self._c[rl] / (1.0 + cq))[:, None]
        with single_thread():  # in-place batched rank-one update, no (n, d, d) temporary
            # a torch view made here, not kept: a kept view would stop sharing memory
            # with the array in a deep copy or a pickle (the copy would update the view)
            torch.from_numpy(tinv).baddbmm_(
                torch.from_numpy(us[:, :, None]), torch.from_numpy(us[:, None, :]), alpha=-1.0
            )
        logdet += np.log1p(cq)
        if not isinstance(live, slice):
            self._mu[live], self._tinv[live], self._logdet[live] = mu, tinv, logdet
        return logpdf

    def _refactor(self) -> None:
        """Rebuild T for every hypothesis exactly from the data window and re-invert it."""
        slots = self._slots()
        k_max = self._n - 1  # longest run length held
        p = self.prior
        with single_thread():
            X = torch.from_numpy(self._window(k_max)[::-1].copy())  # newest first
            ks = torch.arange(1, k_max + 1, dtype=torch.float64)
            sx = torch.cumsum(X, dim=0)  # sum of the last k observations, k = 1..k_max
            sxx = torch.cumsum(X[:, :, None] * X[:, None, :], dim=0)
            xbar = sx / ks[:, None]
            delta = xbar - torch.from_numpy(p.mu)
            coef = p.kappa * ks / (p.kappa + ks)
            # T_k = T0 + S_k + kappa0 k / (kappa0 + k) delta delta^T, S_k = sxx - k xbar xbar^T
            T = (
                torch.from_numpy(p.scale)
                + sxx
                - ks[:, None, None] * xbar[:, :, None] * xbar[:, None, :]
                + coef[:, None, None] * delta[:, :, None] * delta[:, None, :]
            )
            T = 0.5 * (T + T.transpose(1, 2))
            L, info = torch.linalg.cholesky_ex(T)
            if bool((info != 0).any()):
                raise FloatingPointError(
                    "a run's scale matrix lost positive definiteness; the prior scale is too "
                    "small for the data (use NormalWishart.from_data or a larger scale)"
                )
            tinv = torch.cholesky_inverse(L)
            logdet = 2.0 * torch.log(torch.diagonal(L, dim1=1, dim2=2)).sum(dim=1)
            mu = (p.kappa * torch.from_numpy(p.mu) + sx) / (p.kappa + ks)[:, None]
        target = slots[1:]
        self._tinv[target] = tinv.numpy()
        self._logdet[target] = logdet.numpy()
        self._mu[target] = mu.numpy()


class RegressionBOCD(RunLengthDetector):
    """BOCD on the conditional model ``f(s) | f(s_prev), a`` (matrix-normal inverse-Wishart).

    A change means the *dynamics* changed; a new command or a new heading alone is not one
    (see :mod:`sa_agents.situation.regression`). Every hypothesis keeps ``V``, ``M``,
    ``Psi^-1`` and ``log|Psi|``, all updated by rank-one steps: O(R (p^2 + pq + q^2)).
    """

    prior_type = MatrixNormalInverseWishart

    def _prepare_prior(self) -> None:
        p = self.prior
        pinv = np.linalg.inv(p.Psi)
        self._prior_pinv = 0.5 * (pinv + pinv.T)
        self._prior_logdet = float(np.linalg.slogdet(p.Psi)[1])
        self._ni = p.n_inputs

    def _prior_distance(self, x: np.ndarray) -> float:
        p = self.prior
        z = np.concatenate((x[: self._ni], _ONE))
        h = float(z @ p.V @ z)
        e = x[self._ni :] - p.M.T @ z
        q = p.n_outputs
        g = float(e @ self._prior_pinv @ e) * (p.nu - q - 1.0)  # e^T E[Sigma]^-1 e
        # a regressor far outside the prior's data (h) is as harmful as a far target
        return max(g / ((1.0 + h) * q), h / len(z))

    def _alloc_stats(self, cap: int) -> None:
        p = self.prior
        self._V = np.tile(p.V, (cap, 1, 1))
        self._M = np.tile(p.M, (cap, 1, 1))
        self._pinv = np.tile(self._prior_pinv, (cap, 1, 1))
        self._logdet = np.full(cap, self._prior_logdet)
        q = p.n_outputs
        df = p.nu + np.arange(cap + 1, dtype=np.float64) - q + 1.0
        self._const = (
            gammaln((df + q) / 2.0)
            - gammaln(df / 2.0)
            - 0.5 * q * (np.log(df) + LOG_PI)
            + 0.5 * q * np.log(df)  # the shape's 1/df, folded in here
        )
        self._half_df_q = 0.5 * (df + q)

    def _stats(self) -> tuple[np.ndarray, ...]:
        return self._V, self._M, self._pinv, self._logdet

    def _set_prior(self, slot: int) -> None:
        self._V[slot] = self.prior.V
        self._M[slot] = self.prior.M
        self._pinv[slot] = self._prior_pinv
        self._logdet[slot] = self._prior_logdet

    def _predict_and_update(
        self, x: np.ndarray, live: slice | np.ndarray, rl: np.ndarray
    ) -> np.ndarray:
        q = self.prior.n_outputs
        z = np.concatenate((x[: self._ni], _ONE))
        y = x[self._ni :]
        # a slice gives views (updated in place); an index array gives copies, written back
        V, M, pinv, logdet = self._V[live], self._M[live], self._pinv[live], self._logdet[live]
        Vz = V @ z  # (n, p)
        s = 1.0 + Vz @ z  # 1 + h
        e = y - np.einsum("rpq,p->rq", M, z)  # residuals (n, q)
        Pe = np.matmul(pinv, e[:, :, None])[:, :, 0]
        g = np.einsum("rq,rq->r", e, Pe)
        logpdf = (
            self._const[rl] - 0.5 * (logdet + q * np.log(s)) - self._half_df_q[rl] * np.log1p(g / s)
        )
        a = Vz / s[:, None]
        b = Vz / np.sqrt(s)[:, None]
        c = Pe / np.sqrt(s + g)[:, None]
        if len(a) <= _SMALL_BATCH:  # a few runs (pruned): numpy's temporaries are tiny
            M += a[:, :, None] * e[:, None, :]
            V -= b[:, :, None] * b[:, None, :]
            pinv -= c[:, :, None] * c[:, None, :]
        else:
            with single_thread():  # torch views made here, not kept (see MultivariateBOCD)
                tb, tc = torch.from_numpy(b), torch.from_numpy(c)
                torch.from_numpy(M).baddbmm_(
                    torch.from_numpy(a[:, :, None]), torch.from_numpy(e[:, None, :])
                )
                torch.from_numpy(V).baddbmm_(tb[:, :, None], tb[:, None, :], alpha=-1.0)
                torch.from_numpy(pinv).baddbmm_(tc[:, :, None], tc[:, None, :], alpha=-1.0)
        logdet += np.log1p(g / s)
        if not isinstance(live, slice):
            self._V[live], self._M[live], self._pinv[live] = V, M, pinv
            self._logdet[live] = logdet
        return logpdf

    def _refactor(self) -> None:
        slots = self._slots()
        k_max = self._n - 1
        pr = self.prior
        with single_thread():
            X = self._window(k_max)[::-1].copy()  # newest first: run length k uses rows :k
            Z = torch.from_numpy(np.hstack([X[:, : self._ni], np.ones((k_max, 1))]))
            Y = torch.from_numpy(X[:, self._ni :].copy())
            V0inv = torch.from_numpy(np.linalg.inv(pr.V))
            M0 = torch.from_numpy(pr.M)
            ZZ = torch.cumsum(Z[:, :, None] * Z[:, None, :], dim=0)
            ZY = torch.cumsum(Z[:, :, None] * Y[:, None, :], dim=0)
            YY = torch.cumsum(Y[:, :, None] * Y[:, None, :], dim=0)
            Vn_inv = V0inv + ZZ
            Vn = torch.linalg.inv(Vn_inv)
            Mn = Vn @ (V0inv @ M0 + ZY)
            Psin = (
                torch.from_numpy(pr.Psi) + YY + M0.T @ V0inv @ M0 - Mn.transpose(1, 2) @ Vn_inv @ Mn
            )
            Psin = 0.5 * (Psin + Psin.transpose(1, 2))
            L, info = torch.linalg.cholesky_ex(Psin)
            if bool((info != 0).any()):
                raise FloatingPointError("a run's residual scale lost positive definiteness")
            target = slots[1:]
            self._V[target] = (0.5 * (Vn + Vn.transpose(1, 2))).numpy()
            self._M[target] = Mn.numpy()
            self._pinv[target] = torch.cholesky_inverse(L).numpy()
            self._logdet[target] = (
                2.0 * torch.log(torch.diagonal(L, dim1=1, dim2=2)).sum(dim=1)
            ).numpy()
