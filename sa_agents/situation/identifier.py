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

Beyond the paper (all off by default; the platforms' ``dynamics`` identifier preset combines them
per platform):

- ``select`` keeps only some entries of each vector: the regressors and the few state
  entries the hidden condition acts on (a wind is a force: the quadrotor's velocities).
  Every extra target costs a new run an Occam penalty and brings its own non-stationarity.
- ``library_model``: ``"joint"`` (the paper's Gaussian of the vectors), ``"conditional"``
  (each entry is its runs' dynamics regression; windows are matched by their residuals) or
  ``"residual"`` (each entry is a Gaussian of the residuals of the prior's pooled dynamics:
  two moments per target instead of a regression, which one short run estimates poorly).
  Both need ``detector="conditional"``, whose prior provides the regression.
- ``library_floor`` adds that multiple of the prior's noise covariance to every entry: one
  run's covariance misses the spread of a situation *between* its runs, and without it every
  new run of a known situation looks novel.
- ``refine=True`` pools every closed run that is not novel into its closest entry (exactly),
  so entries built from one short run converge to the situation's statistics.
- ``match="likelihood"`` picks the entry of highest average log density instead of smallest
  average Mahalanobis distance; ``match_window=w`` matches on the run's last ``w`` vectors.
- ``symbol_source="run"`` encodes the current run's own Gaussian (last ``match_window``
  vectors) instead of the matched entry; the id is still the library's.
- ``prior_kwargs`` go to the prior's ``from_data`` (e.g. ``{"differences": True}``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sa_agents.situation.base import Identifier, SituationStep
from sa_agents.situation.bocd import MultivariateBOCD, RegressionBOCD
from sa_agents.situation.config import LIBRARY_MODELS, PaperConfig
from sa_agents.situation.library import Situation, SituationLibrary
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.stats import shrunk_covariance
from sa_agents.situation.symbol import SymbolEncoder
from sa_agents.situation.validation import as_vector, saved_dim_and_metadata
from sa_agents.util import load_npz_checked, save_npz_atomic

FORMAT = "sa_agents.situation_identifier"
VERSION = 1

__all__ = ["LIBRARY_MODELS", "DETECTORS", "SituationIdentifier", "SituationStep"]

#: The run models a detector can use (and the prior each needs): the paper's joint model of
#: the situation vectors, or the conditional (dynamics-only) regression, which needs
#: ``n_inputs``.
DETECTORS = {
    "joint": (MultivariateBOCD, NormalWishart),
    "conditional": (RegressionBOCD, MatrixNormalInverseWishart),
}


class _Window:
    """Growable buffer of the current run's vectors with running sums, per situation, of the
    Mahalanobis distance and of the library's matching score."""

    def __init__(self, dim: int):
        self._x = np.zeros((64, dim))
        self.n = 0
        self.dist_sum = np.zeros(0)
        self.score_sum = np.zeros(0)

    @property
    def data(self) -> np.ndarray:
        return self._x[: self.n]

    def append(self, x: np.ndarray, library: SituationLibrary) -> None:
        if self.dist_sum.size != len(library):  # entries added from outside: re-sum
            self.replace(self.data.copy(), library)
        if self.n == self._x.shape[0]:
            self._x = np.concatenate([self._x, np.zeros_like(self._x)])
        self._x[self.n] = x
        self.n += 1
        d = library.distances(x)
        self.dist_sum = self.dist_sum + d[0]
        self.score_sum = self.score_sum + (
            d[0] if library.match == "mahalanobis" else library.scores(x)[0]
        )

    def replace(self, X: np.ndarray, library: SituationLibrary) -> None:
        if len(X) > self._x.shape[0]:
            self._x = np.zeros((2 * len(X), self._x.shape[1]))
        self._x[: len(X)] = X
        self.n = len(X)
        if self.n:
            self.dist_sum = library.distances(X).sum(axis=0)
            self.score_sum = library.scores(X).sum(axis=0)
        else:
            self.dist_sum = self.score_sum = np.zeros(len(library))

    def closest(self, library: SituationLibrary, last: int | None = None) -> tuple[int, float]:
        """(best id, its average Mahalanobis distance), over the whole run or its ``last``
        vectors."""
        if self.n == 0 or self.score_sum.size == 0:
            return -1, float("inf")
        if last is not None and self.n > last:
            tail = self.data[-last:]
            k = int(np.argmin(library.scores(tail).sum(axis=0)))
            return k, float(library.distances(tail)[:, k].mean())
        k = int(np.argmin(self.score_sum))
        return k, float(self.dist_sum[k] / self.n)


class SituationIdentifier(Identifier):
    """Streams situation vectors in; returns the current situation id and its symbol.

    ``prior=None`` builds the detector's Normal-Wishart prior from the first ``warmup``
    vectors (:meth:`NormalWishart.from_data`), then replays them. Paper defaults: hazard
    lambda 60, tau 80 (ground robot) / 200 (quadrotor), min_support 60 / 40.

    Settings come as a :class:`~sa_agents.situation.config.PaperConfig` (``config=``) or as
    its fields (keyword arguments, which also change a given config).
    """

    FORMAT = FORMAT

    def __init__(
        self,
        dim: int,
        prior: NormalWishart | MatrixNormalInverseWishart | None = None,
        *,
        config: PaperConfig | None = None,
        training: bool = True,
        metadata: dict | None = None,
        **settings,
    ):
        self.dim = int(dim)
        #: what the vectors are (``platform``, ``featurizer_dim``, ``state_layout`` names):
        #: saved with the library and checked on load (:meth:`check_compatible`)
        self.metadata = dict(metadata or {})
        config = PaperConfig(**settings) if config is None else config.replace(**settings)
        if not isinstance(config, PaperConfig):
            raise TypeError(f"config must be a PaperConfig, got {type(config).__name__}")
        sel = None if config.select is None else list(config.select)
        if sel is not None and (min(sel) < 0 or max(sel) >= self.dim):
            raise ValueError(f"select must be indices into the {self.dim} vector entries")
        self._select = None if sel is None else np.array(sel, dtype=np.int64)
        selected = self.dim if sel is None else len(sel)
        n_inputs = config.n_inputs
        if config.detector == "conditional" and (n_inputs is None or not 0 < n_inputs < selected):
            raise ValueError(
                "the conditional detector needs n_inputs: how many leading entries of the "
                "situation vector are regressors (f(s_prev) and a)"
            )
        self._model_inputs = 0 if n_inputs is None else int(n_inputs)
        #: length of the vectors the detector and library see (after ``select``)
        self.model_dim = selected
        prior_type = DETECTORS[config.detector][1]
        if prior is not None and not isinstance(prior, prior_type):
            raise TypeError(f"the {config.detector} detector needs a {prior_type.__name__} prior")
        if prior is not None and prior.dim != self.model_dim:
            raise ValueError(
                f"prior has dimension {prior.dim}, identifier expects {self.model_dim}"
            )
        if config.warmup is None:
            config = config.replace(warmup=max(2 * self.model_dim, 50))
        #: the settings (:class:`~sa_agents.situation.config.PaperConfig`), warm-up resolved
        self.config = config
        #: length of the vectors the library holds: the residuals for ``library_model="residual"``
        residual = config.library_model == "residual"
        self.library_dim = self.model_dim - self._model_inputs if residual else self.model_dim
        self.encoder = SymbolEncoder(
            self.library_dim, config.symbol, **(config.symbol_kwargs or {})
        )
        effective = {k: v for k, v in self.encoder.config().items() if k != "encoding"}
        self.config = config = config.replace(symbol_kwargs=effective)  # as saved and loaded
        self.prior = prior
        self.library = self._new_library()
        self.detector: MultivariateBOCD | RegressionBOCD | None = None
        self._warm: list[np.ndarray] = []
        self._warm_run_start = 0
        self._window = _Window(self.library_dim)
        self.training = True
        self.set_training(training)
        if prior is not None:
            self._make_detector()

    @property
    def tau(self) -> float:
        return self.config.tau

    @property
    def min_support(self) -> int:
        return self.config.min_support

    @property
    def symbol_dim(self) -> int:
        return self.encoder.dim

    @property
    def n_situations(self) -> int:
        return len(self.library)

    @property
    def can_save(self) -> bool:
        return self.prior is not None

    def _new_library(self) -> SituationLibrary:
        """An empty library of the configured kind (conditional and residual ones need the
        prior: its regression, and its expected noise covariance for the floor)."""
        c = self.config
        floor = None
        if self.prior is not None and c.library_floor > 0:
            if isinstance(self.prior, MatrixNormalInverseWishart):
                q = self.prior.n_outputs
                noise = self.prior.Psi / (self.prior.nu - q - 1.0)
            else:
                noise = self.prior.scale / (self.prior.nu - self.model_dim - 1.0)
            floor = c.library_floor * noise
        conditional = c.library_model == "conditional" and self.prior is not None
        return SituationLibrary(
            self.library_dim,
            c.shrinkage,
            c.min_variance,
            regression_prior=self.prior if conditional else None,
            match=c.match,
            floor=floor,
        )

    def _to_library(self, x: np.ndarray) -> np.ndarray:
        """The library's view of a (selected) vector: itself, or its residual under the
        prior's pooled dynamics ``y - M^T [z; 1]`` for ``library_model="residual"``."""
        if self.config.library_model != "residual":
            return x
        assert isinstance(self.prior, MatrixNormalInverseWishart)
        ni = self.prior.n_inputs
        return x[ni:] - self.prior.M[:-1].T @ x[:ni] - self.prior.M[-1]

    def set_training(self, training: bool) -> None:
        """Training grows the library; test phase (False) freezes it."""
        self.training = bool(training)
        if self.training:
            self.library.unfreeze()
        else:
            self.library.freeze()

    def _make_detector(self) -> None:
        c = self.config
        self.detector = DETECTORS[c.detector][0](
            self.prior,
            hazard_lambda=c.hazard_lambda,
            max_run_length=c.max_run_length,
            confirm=c.confirm,
        )

    def symbol_of(self, situation_id: int) -> np.ndarray:
        return self.encoder(self.library[situation_id] if situation_id >= 0 else None)

    def _result(self, changepoint=False, changepoint_at=None, created=None) -> SituationStep:
        sid, dist = self._window.closest(self.library, self.config.match_window)
        return SituationStep(
            id=sid,
            symbol=self.symbol_of(sid)
            if self.config.symbol_source == "library"
            else self._run_symbol(),
            distance=dist,
            changepoint=changepoint,
            changepoint_at=changepoint_at,
            run_length=self._window.n,
            created=created,
        )

    def _run_symbol(self) -> np.ndarray:
        """The symbol of the current run's own Gaussian (its last ``match_window`` vectors),
        before and regardless of any library entry: zeros until the prior exists."""
        if self.detector is None or self._window.n == 0:
            return self.encoder(None)
        tail = self._window.data
        w = self.config.match_window
        if w is not None:
            tail = tail[-w:]
        cov = shrunk_covariance(tail, self.config.shrinkage, self.config.min_variance)
        return self.encoder(Situation(-1, tail.mean(axis=0), cov, len(tail)))

    def step(self, x: np.ndarray) -> SituationStep:
        """Feed one situation vector (length ``dim``, finite; ``select`` is applied here)."""
        x = as_vector(x, "situation vector", self.dim)
        if self._select is not None:
            x = x[self._select]
        if self.detector is None:
            self._warm.append(x)
            if len(self._warm) < self.config.warmup:
                # placeholder: the library is empty until the prior exists
                self._window.append(np.zeros(self.library_dim), self.library)
                return self._result()
            warm = np.array(self._warm)
            if self.config.detector == "conditional":
                self.prior = MatrixNormalInverseWishart.from_data(
                    warm, self._model_inputs, **self.config.prior_kwargs
                )
            else:
                self.prior = NormalWishart.from_data(
                    warm, min_variance=self.config.min_variance, **self.config.prior_kwargs
                )
            self._make_detector()
            if self.config.library_model != "joint" or self.config.library_floor > 0:
                self.library = self._new_library()  # empty: nothing is added before the prior
                self.set_training(self.training)
            current_run = self._warm[self._warm_run_start :]
            self._warm, self._warm_run_start = [], 0
            self._window.replace(np.zeros((0, self.library_dim)), self.library)
            for w in current_run[:-1]:
                self._step(w)
            return self._step(current_run[-1])
        return self._step(x)

    def _step(self, x: np.ndarray) -> SituationStep:
        assert self.detector is not None
        det = self.detector.update(x)
        if det.outlier:  # a gross outlier (see the detector): left out of the run
            return self._result()
        self._window.append(self._to_library(x), self.library)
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
        """Add ``run`` as a new situation when training, long enough and novel; with
        ``refine``, pool a long enough run that is not novel into its closest situation."""
        if not self.training or len(run) < self.min_support:
            return None
        k, dist = self.library.closest(run)
        if dist < self.tau:
            if self.config.refine:
                self.library.merge_run(k, run)
            return None
        return self.library.add_run(run).id

    def end_run(self) -> int | None:
        """Close the current run (an episode ended); the next vector starts a fresh run.

        Returns the id of a situation created from the closed run, if any.
        """
        created = self._close(self._window.data.copy()) if self.detector is not None else None
        if self.detector is not None:
            self.detector.reset()
        self._window.replace(np.zeros((0, self.library_dim)), self.library)
        self._warm_run_start = len(self._warm)  # warm-up data pool across runs
        return created

    def fork(self) -> SituationIdentifier:
        """A new run state (detector, window) with this identifier's settings, prior and
        library (the same objects: what either adds, both see). Needs the prior."""
        if self.prior is None:
            raise RuntimeError(
                "the identifier has no prior yet (still warming up): nothing to share"
            )
        fork = SituationIdentifier(
            self.dim, prior=self.prior, training=self.training, config=self.config
        )
        fork.library = self.library
        return fork

    # ------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Save prior, library and configuration to a versioned ``.npz`` (atomic write)."""
        if self.prior is None:
            raise RuntimeError("nothing to save yet: the prior is still warming up")
        config = self.config.own_settings()
        del config["symbol"], config["symbol_kwargs"]  # saved as the encoder's, below
        header = {
            "format": FORMAT,
            "version": VERSION,
            "dim": self.dim,
            "config": config,
            "symbol": self.encoder.config(),
            "metadata": self.metadata,
        }
        meta, prior_arrays = self.prior.state()
        header["prior"] = meta
        arrays = self.library.to_arrays()
        arrays.update({f"prior_{k}": v for k, v in prior_arrays.items()})
        return save_npz_atomic(path, header, arrays)

    @classmethod
    def load(cls, path: str | Path, training: bool = False, **expected) -> SituationIdentifier:
        """Load a saved identifier; by default frozen (test phase). ``expected`` metadata
        (``platform=``, ``featurizer_dim=``, ``state_layout=``) is checked against the file's:
        a library learned on one platform does not load into another."""
        header, arrays = load_npz_checked(path, FORMAT, VERSION)
        try:
            dim, metadata = saved_dim_and_metadata(header)
            cfg = dict(header["config"])
            sym = dict(header["symbol"])
            prior_type = DETECTORS[cfg.get("detector", "joint")][1]
            prior_arrays = {k[6:]: v for k, v in arrays.items() if k.startswith("prior_")}
            prior = prior_type.from_state(header["prior"], prior_arrays)
            config = PaperConfig.from_dict(
                {**cfg, "symbol": sym.pop("encoding"), "symbol_kwargs": sym}
            )
            ident = cls(dim, prior=prior, training=True, config=config)
            empty = ident._new_library()
            lib = SituationLibrary.from_arrays(
                arrays,
                ident.library_dim,
                shrinkage=cfg["shrinkage"],
                min_variance=cfg["min_variance"],
                regression_prior=empty.regression_prior,
                match=empty.match,
            )
            _check_saved_floor(lib.floor, empty.floor)
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{path} is not a valid situation identifier file: {e}") from e
        ident.library = lib
        ident.metadata = metadata
        ident._window.replace(np.zeros((0, ident.library_dim)), lib)
        ident.set_training(training)
        ident.check_compatible(**expected)
        if expected.get("featurizer_dim") not in (None, ident.dim):
            raise ValueError(
                f"{path} holds an identifier for {ident.dim}-D vectors, this env builds "
                f"{expected['featurizer_dim']}-D ones"
            )
        return ident


def _check_saved_floor(saved: np.ndarray | None, derived: np.ndarray | None) -> None:
    """The saved library's floor is the one its settings derive (``library_floor`` times the
    saved prior's noise covariance): anything else is a corrupt file."""
    if (saved is None) != (derived is None) or (
        saved is not None and not np.allclose(saved, derived, rtol=1e-12, atol=0.0)
    ):
        raise ValueError("the library's floor does not match library_floor and the prior")
