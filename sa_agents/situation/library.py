"""The library of discovered situations: Gaussian models of the transition distribution.

Each situation is the maximum-likelihood (mean, covariance) of one run of situation vectors,
with the covariance shrunk toward a scaled identity so that it stays invertible even when the
run is short relative to ``d`` or some features are constant (a robot standing still).
Libraries are saved as versioned ``.npz`` files, written atomically.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sa_agents.situation.validation import as_matrix

FORMAT = "sa_agents.situation_library"
VERSION = 1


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
    if min_variance <= 0.0:
        raise ValueError(f"min_variance must be positive, got {min_variance}")
    C = X - X.mean(axis=0)
    S = C.T @ C / X.shape[0]
    d = S.shape[0]
    return (1.0 - shrinkage) * S + shrinkage * np.diag(np.diag(S)) + min_variance * np.eye(d)


@dataclass(frozen=True)
class Situation:
    """One situation: a Gaussian over situation vectors and how many vectors it was fit on."""

    id: int
    mean: np.ndarray
    covariance: np.ndarray
    support: int

    @property
    def precision_cholesky(self) -> np.ndarray:
        """Upper factor U with ``precision = U^T U`` (Mahalanobis distance = ||U (x - mu)||)."""
        return np.linalg.inv(np.linalg.cholesky(self.covariance))


class SituationLibrary:
    """Situations discovered so far, with Mahalanobis-distance lookup.

    The library is append-only; ``frozen`` libraries refuse new situations (test phase).
    """

    def __init__(self, dim: int, shrinkage: float = 0.1, min_variance: float = 1e-6):
        if int(dim) < 1:
            raise ValueError(f"dim must be >= 1, got {dim}")
        self.dim = int(dim)
        self.shrinkage = float(shrinkage)
        self.min_variance = float(min_variance)
        self.frozen = False
        self._situations: list[Situation] = []
        self._whiteners = np.zeros((0, self.dim, self.dim))  # (K, d, d) L^-1 per situation
        self._means = np.zeros((0, self.dim))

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
        return self.add(X.mean(axis=0), cov, support=X.shape[0])

    def add(self, mean: np.ndarray, covariance: np.ndarray, support: int) -> Situation:
        if self.frozen:
            raise RuntimeError("the situation library is frozen (test phase); unfreeze() first")
        mean = np.asarray(mean, dtype=np.float64).reshape(self.dim)
        covariance = np.asarray(covariance, dtype=np.float64).reshape(self.dim, self.dim)
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(covariance))):
            raise ValueError("situation parameters must be finite")
        try:
            L = np.linalg.cholesky(covariance)
        except np.linalg.LinAlgError:
            raise ValueError("situation covariance must be positive definite") from None
        sit = Situation(len(self._situations), mean, covariance, int(support))
        self._situations.append(sit)
        self._whiteners = np.concatenate([self._whiteners, np.linalg.inv(L)[None]])
        self._means = np.concatenate([self._means, mean[None]])
        return sit

    def distances(self, X: np.ndarray) -> np.ndarray:
        """Mahalanobis distance of every row of ``X`` (n, d) to every situation: (n, K)."""
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if len(self) == 0:
            return np.zeros((X.shape[0], 0))
        Z = np.einsum("kij,nkj->nki", self._whiteners, X[:, None, :] - self._means[None])
        return np.sqrt(np.sum(Z * Z, axis=-1))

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
        return {
            "means": self._means.copy(),
            "covariances": np.array([s.covariance for s in self]).reshape(K, self.dim, self.dim),
            "supports": np.array([s.support for s in self], dtype=np.int64),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], dim: int, **kwargs) -> SituationLibrary:
        lib = cls(dim, **kwargs)
        means, covs, sup = arrays["means"], arrays["covariances"], arrays["supports"]
        if means.shape != (len(sup), dim) or covs.shape != (len(sup), dim, dim):
            raise ValueError("situation arrays have inconsistent shapes")
        for m, c, n in zip(means, covs, sup, strict=True):
            lib.add(m, c, int(n))
        return lib


def save_npz_atomic(path: str | os.PathLike, header: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``header`` (JSON) and ``arrays`` to ``path`` via a temp file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = dict(arrays)
    payload["__header__"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def load_npz_checked(
    path: str | os.PathLike, fmt: str, max_version: int
) -> tuple[dict, dict[str, np.ndarray]]:
    """Read a file written by :func:`save_npz_atomic`, checking its format name and version."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        header = json.loads(arrays.pop("__header__").tobytes().decode())
    except FileNotFoundError:
        raise
    except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError) as e:
        raise ValueError(f"{path} is not a readable {fmt} file (corrupt or wrong type): {e}") from e
    if header.get("format") != fmt:
        raise ValueError(f"{path} holds {header.get('format')!r}, expected {fmt!r}")
    version = header.get("version")
    if not isinstance(version, int) or version > max_version:
        raise ValueError(f"{path} has {fmt} version {version}; this code reads <= {max_version}")
    return header, arrays
