"""Online, unsupervised situation identification (the paper's Algorithm 2).

Each situation vector goes through the changepoint detector; the vectors since the current
segment began form a variable-size window. The current situation is the library entry at the
smallest average Mahalanobis distance to that window. When the detector declares a change,
the run that just ended (window up to ``changepoint_at``) becomes a new library situation,
during training, if it has at least ``min_support`` vectors and the closest existing
situation is at average distance >= ``tau``. At test time (``training=False``) the library
is frozen and only lookup happens.

Because the detector confirms a change a few steps after it began, the window is split
exactly at ``changepoint_at`` instead of being emptied: the vectors after it already belong to
the new run. An episode end (:meth:`SituationIdentifier.end_run`) also closes the run.

``detector="joint"`` (default, the paper's) segments on the joint model of the vectors;
``detector="conditional"`` on the dynamics alone
(:class:`~sa_agents.situation.bocd.RegressionBOCD`), which ignores changes of the policy.
The library and the symbol are the same for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sa_agents.situation.bocd import MultivariateBOCD, RegressionBOCD
from sa_agents.situation.library import (
    SituationLibrary,
    load_npz_checked,
    save_npz_atomic,
)
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.symbol import SymbolEncoder
from sa_agents.situation.validation import as_vector

FORMAT = "sa_agents.situation_identifier"
VERSION = 1

#: The run models a detector can use: the paper's joint model of the situation vectors, or
#: the conditional (dynamics-only) regression model, which needs ``n_inputs``.
DETECTORS = {
    "joint": (MultivariateBOCD, NormalWishart),
    "conditional": (RegressionBOCD, MatrixNormalInverseWishart),
}


@dataclass(frozen=True)
class SituationStep:
    """The identifier's answer for one situation vector (``id = -1``: no situation yet)."""

    id: int
    symbol: np.ndarray
    distance: float
    changepoint: bool
    changepoint_at: int | None
    run_length: int
    created: int | None

    def as_info(self) -> dict:
        return {
            "id": self.id,
            "symbol": self.symbol.copy(),
            "distance": self.distance,
            "changepoint": self.changepoint,
            "changepoint_at": self.changepoint_at,
            "run_length": self.run_length,
            "created": self.created,
        }


class _Window:
    """Growable buffer of the current run's vectors with running distance sums per situation."""

    def __init__(self, dim: int):
        self._x = np.zeros((64, dim))
        self.n = 0
        self.dist_sum = np.zeros(0)

    @property
    def data(self) -> np.ndarray:
        return self._x[: self.n]

    def append(self, x: np.ndarray, dists: np.ndarray) -> None:
        if self.n == self._x.shape[0]:
            self._x = np.concatenate([self._x, np.zeros_like(self._x)])
        self._x[self.n] = x
        self.n += 1
        self.dist_sum = self.dist_sum + dists

    def replace(self, X: np.ndarray, library: SituationLibrary) -> None:
        self._x[: len(X)] = X
        self.n = len(X)
        self.dist_sum = library.distances(X).sum(axis=0) if self.n else np.zeros(len(library))

    def closest(self) -> tuple[int, float]:
        if self.n == 0 or self.dist_sum.size == 0:
            return -1, float("inf")
        avg = self.dist_sum / self.n
        k = int(np.argmin(avg))
        return k, float(avg[k])


class SituationIdentifier:
    """Streams situation vectors in; returns the current situation id and its symbol.

    ``prior=None`` builds the detector's Normal-Wishart prior from the first ``warmup``
    vectors (:meth:`NormalWishart.from_data`), then replays them. Paper defaults: hazard
    lambda 60, tau 80 (ground robot) / 200 (quadrotor), min_support 60 / 40.
    """

    def __init__(
        self,
        dim: int,
        prior: NormalWishart | None = None,
        hazard_lambda: float = 60.0,
        tau: float = 80.0,
        min_support: int = 60,
        max_run_length: int | None = 300,
        warmup: int | None = None,
        training: bool = True,
        symbol: str = "logmgf",
        symbol_kwargs: dict | None = None,
        shrinkage: float = 0.1,
        min_variance: float = 1e-6,
        confirm: int = 5,
        detector: str = "joint",
        n_inputs: int | None = None,
    ):
        self.dim = int(dim)
        if detector not in DETECTORS:
            raise ValueError(f"unknown detector {detector!r}; choose from {sorted(DETECTORS)}")
        if detector == "conditional" and (n_inputs is None or not 0 < n_inputs < self.dim):
            raise ValueError(
                "the conditional detector needs n_inputs: how many leading entries of the "
                "situation vector are regressors (f(s_prev) and a)"
            )
        prior_type = DETECTORS[detector][1]
        if prior is not None and not isinstance(prior, prior_type):
            raise TypeError(f"the {detector} detector needs a {prior_type.__name__} prior")
        if prior is not None and prior.dim != self.dim:
            raise ValueError(f"prior has dimension {prior.dim}, identifier expects {self.dim}")
        if tau <= 0 or int(min_support) < 2:
            raise ValueError("tau must be positive and min_support >= 2")
        self.config = {
            "hazard_lambda": float(hazard_lambda),
            "tau": float(tau),
            "min_support": int(min_support),
            "max_run_length": max_run_length,
            "warmup": int(warmup) if warmup is not None else max(2 * self.dim, 50),
            "shrinkage": float(shrinkage),
            "min_variance": float(min_variance),
            "confirm": int(confirm),
            "detector": detector,
            "n_inputs": None if n_inputs is None else int(n_inputs),
        }
        self.encoder = SymbolEncoder(self.dim, symbol, **(symbol_kwargs or {}))
        self.library = SituationLibrary(self.dim, shrinkage, min_variance)
        self.prior = prior
        self.detector: MultivariateBOCD | None = None
        self._warm: list[np.ndarray] = []
        self._warm_run_start = 0
        self._window = _Window(self.dim)
        self.training = True
        self.set_training(training)
        if prior is not None:
            self._make_detector()

    @property
    def tau(self) -> float:
        return self.config["tau"]

    @property
    def min_support(self) -> int:
        return self.config["min_support"]

    @property
    def symbol_dim(self) -> int:
        return self.encoder.dim

    def set_training(self, training: bool) -> None:
        """Training grows the library; test phase (False) freezes it."""
        self.training = bool(training)
        if self.training:
            self.library.unfreeze()
        else:
            self.library.freeze()

    def _make_detector(self) -> None:
        c = self.config
        self.detector = DETECTORS[c["detector"]][0](
            self.prior,
            hazard_lambda=c["hazard_lambda"],
            max_run_length=c["max_run_length"],
            confirm=c["confirm"],
        )

    def symbol_of(self, situation_id: int) -> np.ndarray:
        return self.encoder(self.library[situation_id] if situation_id >= 0 else None)

    def _result(self, changepoint=False, changepoint_at=None, created=None) -> SituationStep:
        sid, dist = self._window.closest()
        return SituationStep(
            id=sid,
            symbol=self.symbol_of(sid),
            distance=dist,
            changepoint=changepoint,
            changepoint_at=changepoint_at,
            run_length=self._window.n,
            created=created,
        )

    def step(self, x: np.ndarray) -> SituationStep:
        """Feed one situation vector (length ``dim``, finite)."""
        x = as_vector(x, "situation vector", self.dim)
        if self.detector is None:
            self._warm.append(x)
            if len(self._warm) < self.config["warmup"]:
                self._window.append(x, self.library.distances(x)[0])
                return self._result()
            warm = np.array(self._warm)
            if self.config["detector"] == "conditional":
                self.prior = MatrixNormalInverseWishart.from_data(warm, self.config["n_inputs"])
            else:
                self.prior = NormalWishart.from_data(warm, min_variance=self.config["min_variance"])
            self._make_detector()
            current_run = self._warm[self._warm_run_start :]
            self._warm, self._warm_run_start = [], 0
            self._window.replace(np.zeros((0, self.dim)), self.library)
            for w in current_run[:-1]:
                self._step(w)
            return self._step(current_run[-1])
        return self._step(x)

    def _step(self, x: np.ndarray) -> SituationStep:
        assert self.detector is not None
        det = self.detector.update(x)
        self._window.append(x, self.library.distances(x)[0])
        if not det.changepoint:
            return self._result()
        # split the window where the new segment began
        split = self._window.n - (self.detector.t - det.changepoint_at)
        old = self._window.data[: max(split, 0)].copy()
        new = self._window.data[max(split, 0) :].copy()
        created = self._close(old)
        self._window.replace(new, self.library)
        return self._result(True, det.changepoint_at, created)

    def _close(self, run: np.ndarray) -> int | None:
        """Add ``run`` as a new situation when training, long enough and novel."""
        if not self.training or len(run) < self.min_support:
            return None
        _, dist = self.library.closest(run)
        if dist < self.tau:
            return None
        return self.library.add_run(run).id

    def end_run(self) -> int | None:
        """Close the current run (an episode ended); the next vector starts a fresh run.

        Returns the id of a situation created from the closed run, if any.
        """
        created = self._close(self._window.data.copy()) if self.detector is not None else None
        if self.detector is not None:
            self.detector.reset()
        self._window.replace(np.zeros((0, self.dim)), self.library)
        self._warm_run_start = len(self._warm)  # warm-up data pool across runs
        return created

    # ------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Save prior, library and configuration to a versioned ``.npz`` (atomic write)."""
        if self.prior is None:
            raise RuntimeError("nothing to save yet: the prior is still warming up")
        header = {
            "format": FORMAT,
            "version": VERSION,
            "dim": self.dim,
            "config": self.config,
            "symbol": self.encoder.config(),
        }
        meta, prior_arrays = self.prior.state()
        header["prior"] = meta
        arrays = self.library.to_arrays()
        arrays.update({f"prior_{k}": v for k, v in prior_arrays.items()})
        return save_npz_atomic(path, header, arrays)

    @classmethod
    def load(cls, path: str | Path, training: bool = False) -> SituationIdentifier:
        """Load a saved identifier; by default frozen (test phase)."""
        header, arrays = load_npz_checked(path, FORMAT, VERSION)
        try:
            dim = int(header["dim"])
            cfg = dict(header["config"])
            sym = dict(header["symbol"])
            prior_type = DETECTORS[cfg.get("detector", "joint")][1]
            prior_arrays = {k[6:]: v for k, v in arrays.items() if k.startswith("prior_")}
            prior = prior_type.from_state(header["prior"], prior_arrays)
            encoding = sym.pop("encoding")
            ident = cls(dim, prior=prior, training=True, symbol=encoding, symbol_kwargs=sym, **cfg)
            lib = SituationLibrary.from_arrays(
                arrays, dim, shrinkage=cfg["shrinkage"], min_variance=cfg["min_variance"]
            )
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{path} is not a valid situation identifier file: {e}") from e
        ident.library = lib
        ident._window.replace(np.zeros((0, dim)), lib)
        ident.set_training(training)
        return ident
