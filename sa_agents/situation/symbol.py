"""Turning a situation into the symbol theta that the dynamics model is conditioned on.

The paper's symbol is the log moment generating function of the situation's Gaussian at a
fixed direction ``t``: ``theta = t^T mu + 0.5 t^T Sigma t`` with ``t = 0.1 * ones`` (a scalar).
Three richer encodings are offered beside it: the log-MGF at several fixed directions (which
separates situations that collide on one direction), a one-hot of the situation id, and the
situation's mean itself (``"mean"``: for low-dimensional residual libraries, where the mean
*is* the situation's effect on the dynamics and a scalar would fold its directions together).
Before any situation exists the symbol is all zeros (and the id is -1).
"""

from __future__ import annotations

import numpy as np

from sa_agents.situation.library import Situation

ENCODINGS = ("logmgf", "logmgf_multi", "onehot", "mean")


class SymbolEncoder:
    """Maps a :class:`Situation` (or None) to a float vector of length :attr:`dim`."""

    def __init__(
        self,
        situation_dim: int,
        encoding: str = "logmgf",
        t_scale: float = 0.1,
        n_directions: int = 4,
        max_situations: int = 16,
        seed: int = 0,
    ):
        if encoding not in ENCODINGS:
            raise ValueError(f"unknown symbol encoding {encoding!r}; choose from {ENCODINGS}")
        self.encoding = encoding
        self.situation_dim = int(situation_dim)
        self.t_scale = float(t_scale)
        self.n_directions = int(n_directions)
        self.max_situations = int(max_situations)
        self.seed = int(seed)
        if encoding == "logmgf":
            self.directions = np.full((1, situation_dim), t_scale)
        elif encoding == "logmgf_multi":
            if self.n_directions < 1:
                raise ValueError("n_directions must be >= 1")
            rng = np.random.default_rng(seed)
            signs = rng.choice([-1.0, 1.0], size=(self.n_directions - 1, situation_dim))
            self.directions = np.vstack([np.ones((1, situation_dim)), signs]) * t_scale
        else:
            if self.max_situations < 1:
                raise ValueError("max_situations must be >= 1")
            self.directions = np.zeros((0, situation_dim))

    @property
    def dim(self) -> int:
        if self.encoding == "mean":
            return self.situation_dim
        return self.max_situations if self.encoding == "onehot" else self.directions.shape[0]

    def config(self) -> dict:
        return {
            "encoding": self.encoding,
            "t_scale": self.t_scale,
            "n_directions": self.n_directions,
            "max_situations": self.max_situations,
            "seed": self.seed,
        }

    def __call__(self, situation: Situation | None) -> np.ndarray:
        out = np.zeros(self.dim)
        if situation is None:
            return out
        if self.encoding == "mean":
            return np.array(situation.mean, dtype=np.float64)
        if self.encoding == "onehot":
            if situation.id >= self.max_situations:
                raise ValueError(
                    f"situation id {situation.id} does not fit a one-hot of size "
                    f"{self.max_situations}; raise max_situations"
                )
            out[situation.id] = 1.0
            return out
        T = self.directions
        return T @ situation.mean + 0.5 * np.einsum("ki,ij,kj->k", T, situation.covariance, T)
