"""A library whose entries are conditional dynamics models, not Gaussians of the vectors.

Each entry is the matrix-normal inverse-Wishart posterior of a Bayesian linear regression
``y = B^T [z; 1] + e``, ``e ~ N(0, Sigma)``, of the targets ``y = x[n_inputs:]`` on the
regressors ``z = x[:n_inputs]`` of situation vectors ``x`` (see
:mod:`sa_agents.situation.regression`): "how the state responds to state and action" under
one situation. An entry scores a transition by its posterior-predictive Student-t density,
which charges a short-lived entry for its parameter uncertainty. The library computes these
scores for all entries at once, ``loglik(X) -> (n, K)``, which is all a filter needs.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import gammaln

from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.stats import LOG_PI
from sa_agents.situation.validation import as_matrix

ARRAY_KEYS = ("entry_M", "entry_V", "entry_Psi", "entry_nu", "entry_support")
_ONE = np.ones(1)  # the regressors' constant


class DynamicsLibrary:
    """Conditional dynamics models (MNIW posteriors) of the situations found so far.

    ``prior`` is what every entry starts from (its ``n_inputs`` and dimensions fix those of
    the library). ``frozen`` libraries refuse changes (test phase).
    """

    def __init__(self, prior: MatrixNormalInverseWishart):
        if not isinstance(prior, MatrixNormalInverseWishart):
            raise TypeError(f"prior must be a MatrixNormalInverseWishart, got {type(prior)}")
        self.prior = prior
        self.entries: list[MatrixNormalInverseWishart] = []
        self.supports: list[float] = []
        self.frozen = False
        #: counts :meth:`set_entries` calls (a refit renumbers the entries): a filter that
        #: shares this library resets its belief when it changes
        self.generation = 0
        self._cache: tuple | None = None
        self._prior_cache: tuple | None = None
        self._row_cache: tuple | None = None

    # ------------------------------------------------------------------ basics
    @property
    def dim(self) -> int:
        return self.prior.dim

    @property
    def n_inputs(self) -> int:
        return self.prior.n_inputs

    @property
    def n_outputs(self) -> int:
        return self.prior.n_outputs

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, k: int) -> MatrixNormalInverseWishart:
        return self.entries[k]

    def freeze(self) -> None:
        self.frozen = True

    def unfreeze(self) -> None:
        self.frozen = False

    def _check_open(self) -> None:
        if self.frozen:
            raise RuntimeError("the situation library is frozen (test phase); unfreeze() first")

    def add_run(self, X: np.ndarray) -> int:
        """A new entry from the prior and the rows ``X`` (n, dim); returns its id."""
        self._check_open()
        X = as_matrix(X, self.dim, "run")
        self.entries.append(self.prior.update_batch(X))
        self.supports.append(float(len(X)))
        self._cache = self._row_cache = None
        return len(self.entries) - 1

    def merge_run(self, k: int, X: np.ndarray) -> None:
        """Refine entry ``k`` with the rows ``X`` (exact conjugate update)."""
        self._check_open()
        X = as_matrix(X, self.dim, "run")
        self.entries[k] = self.entries[k].update_batch(X)
        self.supports[k] += float(len(X))
        self._cache = self._row_cache = None

    def set_entries(self, entries: list[MatrixNormalInverseWishart], supports: list[float]) -> None:
        """Replace every entry (an EM refit); ids are the new list's order."""
        self._check_open()
        if len(entries) != len(supports):
            raise ValueError("one support per entry")
        if not all(math.isfinite(s) and s >= 0 for s in map(float, supports)):
            raise ValueError(f"entry supports must be finite and >= 0, got {list(supports)}")
        for e in entries:
            if e.M.shape != self.prior.M.shape or e.n_inputs != self.n_inputs:
                raise ValueError("entry shapes do not match the library's prior")
        self.entries = list(entries)
        self.supports = [float(s) for s in supports]
        self.generation += 1
        self._cache = self._row_cache = None

    # ------------------------------------------------------------------ scores
    def _tables(self) -> tuple:
        if self._cache is None:
            q = self.n_outputs
            Ms = np.array([e.M for e in self.entries]).reshape(len(self), -1, q)
            Vs = np.array([e.V for e in self.entries]).reshape(len(self), Ms.shape[1], -1)
            Ls = np.array([np.linalg.cholesky(e.Psi) for e in self.entries]).reshape(-1, q, q)
            W = np.linalg.inv(Ls) if len(self) else Ls
            df = np.array([e.nu - q + 1.0 for e in self.entries])
            logdet = 2.0 * np.log(np.diagonal(Ls, axis1=1, axis2=2)).sum(axis=1)
            const = gammaln((df + q) / 2.0) - gammaln(df / 2.0) - 0.5 * q * LOG_PI - 0.5 * logdet
            self._cache = (Ms, Vs, W, df, const)
        return self._cache

    def _rows(self, X: np.ndarray) -> np.ndarray:
        """``X`` as float64 rows of this library's length (one row may come 1-D)."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.shape[1] != self.dim:
            raise ValueError(f"rows must have length {self.dim}, got {X.shape[1]}")
        return X

    def loglik(self, X: np.ndarray) -> np.ndarray:
        """Posterior-predictive log density of every row's targets under every entry: (n, K)."""
        X = self._rows(X)
        if len(self) == 0:
            return np.zeros((len(X), 0))
        Ms, Vs, W, df, const = self._tables()
        return _student_t_scores(X, self.n_inputs, Ms, Vs, W, df, const)

    def loglik_row(self, x: np.ndarray) -> np.ndarray:
        """Log densities of one row under every entry and, last, under the prior alone:
        (K + 1,). The per-step path of a filter, without the batch machinery."""
        if np.shape(x) != (self.dim,):
            raise ValueError(f"a row must have shape ({self.dim},), got {np.shape(x)}")
        if self._row_cache is None:
            self.prior_loglik(x[None])  # fills the prior's tables
            tabs = self._tables() if len(self) else None
            pri = self._prior_cache
            if tabs is None:
                stacked = pri
            else:
                stacked = tuple(np.concatenate([a, b]) for a, b in zip(tabs, pri, strict=True))
            Ms, Vs, W, df, const = stacked
            self._row_cache = (Ms.transpose(0, 2, 1).copy(), Vs, W, df, const)
        MT, Vs, W, df, const = self._row_cache
        ni = self.n_inputs
        z = np.concatenate((x[:ni], _ONE))
        e = x[ni:] - MT @ z  # (K + 1, q)
        s = 1.0 + (Vs @ z) @ z
        u = np.matmul(W, e[:, :, None])[:, :, 0]
        g = np.einsum("kq,kq->k", u, u)
        q = e.shape[1]
        return const - 0.5 * q * np.log(s) - 0.5 * (df + q) * np.log1p(g / s)

    def prior_loglik(self, X: np.ndarray) -> np.ndarray:
        """Log density of every row under the prior alone (the "new situation" hypothesis)."""
        X = self._rows(X)
        if self._prior_cache is None:
            p = self.prior
            q = p.n_outputs
            L = np.linalg.cholesky(p.Psi)
            df = np.array([p.nu - q + 1.0])
            const = (
                gammaln((df + q) / 2.0) - gammaln(df / 2.0) - 0.5 * q * LOG_PI
                - np.log(np.diag(L)).sum()
            )  # fmt: skip
            self._prior_cache = (p.M[None], p.V[None], np.linalg.inv(L)[None], df, const)
        return _student_t_scores(X, self.prior.n_inputs, *self._prior_cache)[:, 0]

    def predict_mean(self, X: np.ndarray) -> np.ndarray:
        """Every entry's predicted targets for the regressors of ``X``: (n, K, q)."""
        X = self._rows(X)
        if len(self) == 0:
            return np.zeros((len(X), 0, self.dim - self.n_inputs))
        Ms = self._tables()[0]
        Z = np.hstack([X[:, : self.n_inputs], np.ones((len(X), 1))])
        return np.einsum("np,kpq->nkq", Z, Ms)

    def biases(self) -> np.ndarray:
        """(K, q) each entry's mean offset from the prior's dynamics at the prior's data
        centre: the intercept difference, a fixed-size summary of what a situation does."""
        if len(self) == 0:
            return np.zeros((0, self.n_outputs))
        return np.array([e.M[-1] - self.prior.M[-1] for e in self.entries])

    # ------------------------------------------------------------------ persistence
    def to_arrays(self) -> dict[str, np.ndarray]:
        K, (p, q) = len(self), self.prior.M.shape
        return {
            "entry_M": np.array([e.M for e in self.entries]).reshape(K, p, q),
            "entry_V": np.array([e.V for e in self.entries]).reshape(K, p, p),
            "entry_Psi": np.array([e.Psi for e in self.entries]).reshape(K, q, q),
            "entry_nu": np.array([e.nu for e in self.entries], dtype=np.float64),
            "entry_support": np.array(self.supports, dtype=np.float64),
        }

    @classmethod
    def from_arrays(
        cls, prior: MatrixNormalInverseWishart, arrays: dict[str, np.ndarray]
    ) -> DynamicsLibrary:
        lib = cls(prior)
        missing = [k for k in ARRAY_KEYS if k not in arrays]
        if missing:
            raise ValueError(f"library arrays lack {missing}")
        K = len(arrays["entry_nu"])
        if any(len(arrays[k]) != K for k in ARRAY_KEYS):
            raise ValueError("library arrays have inconsistent lengths")
        entries = [
            MatrixNormalInverseWishart(M, V, float(nu), Psi, prior.n_inputs)
            for M, V, Psi, nu in zip(
                arrays["entry_M"],
                arrays["entry_V"],
                arrays["entry_Psi"],
                arrays["entry_nu"],
                strict=True,
            )
        ]
        lib.set_entries(entries, list(arrays["entry_support"]))
        return lib


def _student_t_scores(X, n_inputs, Ms, Vs, W, df, const) -> np.ndarray:
    """(n, K) multivariate Student-t predictive log densities of MNIW posteriors."""
    q = Ms.shape[2]
    Z = np.hstack([X[:, :n_inputs], np.ones((len(X), 1))])
    Y = X[:, n_inputs:]
    E = Y[:, None, :] - np.einsum("np,kpq->nkq", Z, Ms)  # residuals (n, K, q)
    h = np.einsum("np,kpr,nr->nk", Z, Vs, Z)  # z^T V z
    U = np.einsum("kij,nkj->nki", W, E)
    g = np.sum(U * U, axis=-1)  # e^T Psi^-1 e
    s = 1.0 + h
    return const[None, :] - 0.5 * q * np.log(s) - 0.5 * (df + q)[None, :] * np.log1p(g / s)
