"""Situation identification that recovers the hidden condition: dynamics models + a filter.

Each library entry is a conditional dynamics model ``p(y | z)`` (Bayesian linear regression,
:class:`~.dynamics_library.DynamicsLibrary`) of the state entries the hidden condition acts
on, learned online without labels:

- *Growth* (training): the conditional BOCD (:class:`~.bocd.RegressionBOCD`) closes runs;
  a closed run of at least ``min_support`` vectors becomes a new entry when a fresh model
  explains it better than every entry (Bayes factor of closed-form evidences, with prior
  odds ``novelty``), otherwise it refines the entry that explains it best.
- *Refit* (training, at episode ends): EM for a sticky switching linear regression
  (:mod:`.switching_em`) over the buffer of training vectors, started from the current
  entries' smoothed labels and from k-means restarts; the fit of highest likelihood replaces
  the entries. One short run estimates a situation poorly; the whole relabelled buffer does not.
  Restart ``r`` smooths the residuals over ``em_windows[r % len]`` steps (a longer window
  finds the situations of longer segments). Then regimes closer than ``merge_below`` nats
  per step (:func:`regime_separation`) are merged and EM refits one fewer: the filter cannot
  tell such a pair apart within a few steps, so they only show up as MAP flicker and false
  changepoints (on the quadrotor's E2 the fourth regime split a wind condition by altitude).
- *Identification* (always): a sticky-HMM forward filter over the entries plus a "new /
  unknown" hypothesis (the prior's pooled dynamics), switch probability ``1 /
  hazard_lambda``, belief reset at episode start unless ``keep_belief``. The id is the MAP
  entry, ``probability`` its posterior, ``posterior`` the whole belief (fixed length
  ``max_situations + 1``, the last entry "unknown").
- *Changepoints*: ``changepoint_source="filter"`` (default) declares a change when a MAP
  entry other than the confirmed one has held for ``confirm`` steps and its posterior is at
  least ``confirm_prob`` (located where it took over; each episode's first identification
  is its confirmed entry, not a change); ``"bocd"`` uses the detector's criterion.
- *Offline*: :meth:`DynamicsIdentifier.map_labels` / :meth:`DynamicsIdentifier.segment` label
  a whole series with the MAP path (Viterbi) of the same chain: passive training uses them
  when a dataset is given whole. ``run_length`` counts steps since the last change or episode start.
- *Symbol* (fixed size, known at construction): ``"posterior"`` (default) the
  posterior-weighted one-hot over ``max_situations``; ``"bias"`` the posterior-weighted
  intercept offsets of the entries (what a situation adds to the state change); ``"onehot"``
  of the MAP id; ``"logmgf"`` the paper's scalar ``t^T b + t^T Sigma t / 2`` of the entries'
  offset ``b`` and noise covariance, posterior-weighted.

Frozen (``training=False``, the test phase) it only filters. The paper's identifier is
:class:`~.identifier.SituationIdentifier`; :func:`make_identifier` builds either.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sa_agents.situation.base import Identifier, SituationStep
from sa_agents.situation.bocd import RegressionBOCD, check_prune_below_hazard
from sa_agents.situation.config import CHANGEPOINT_SOURCES, FilterConfig
from sa_agents.situation.config import FILTER_SYMBOLS as SYMBOLS
from sa_agents.situation.dynamics_filter import FilterMixin
from sa_agents.situation.dynamics_growth import GrowthMixin
from sa_agents.situation.dynamics_library import DynamicsLibrary
from sa_agents.situation.dynamics_persistence import (
    FORMAT,
    VERSION,
    load_dynamics_identifier,
    save_dynamics_identifier,
)
from sa_agents.situation.dynamics_refit import RefitMixin, regime_separation
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.validation import as_vector, integer

__all__ = ["CHANGEPOINT_SOURCES", "FORMAT", "SYMBOLS", "VERSION", "DynamicsIdentifier",
           "regime_separation"]  # fmt: skip


class DynamicsIdentifier(FilterMixin, GrowthMixin, RefitMixin, Identifier):
    """Streams situation vectors in; returns the filtered situation and its symbol.

    Args:
        dim: length of the situation vectors ``x = [f(s_prev); a; f(s)]``.
        n_inputs: leading entries of ``x`` that are regressors (``featurizer.input_dim``).
        select: entries of ``x`` kept (regressors first, then the targets the hidden
            condition acts on; :meth:`TransitionFeaturizer.dynamics_selection`); None: all.
        hazard_lambda: mean segment length in steps; the filter switches with ``1/lambda``.
        max_situations: most entries the library holds; also the symbol's length.
        n_situations: entries the EM refit fits (None: as many as growth found, >= 2).
        min_support: shortest closed run that may create or refine an entry.
        novelty: prior odds of "new situation" against an existing one (log scale added).
        warmup: vectors that build the prior before anything else happens.
        refit_every: training vectors between EM refits (0: never refit).
        refit_min: fewest buffered vectors for a refit; buffer_size: most kept (the newest).
        em_restarts: k-means restarts per refit besides the current entries' labels.
        em_windows: residual smoothing windows the restarts cycle through.
        merge_below: regimes separated by fewer nats per step are merged (0: never).
        stickiness: self-transition pseudo-counts per regime in EM.
        tied_slopes: regimes share slopes and differ by intercept and noise (EM).
        prior_strength: pseudo-observations of the pooled dynamics in the prior.
        max_run_length, prune_mass: the detector's run-length cap, and the posterior mass
            below which it drops a run length (1e-4: identification as with 1e-6 and a
            cheaper step; docs/results.md, "Identification").
        symbol, changepoint_source, confirm, confirm_prob, keep_belief: see the module
            docstring.
        unknown_penalty: log-likelihood handicap of the "unknown" hypothesis.
        metadata: what the vectors are (platform, featurizer dimension, state layout);
            saved with the library and checked by :meth:`check_compatible`.

    Settings come as a :class:`~sa_agents.situation.config.FilterConfig` (``config=``) or
    as its fields (keyword arguments, which also change a given config). The parts live in
    their own modules: growth (:mod:`.dynamics_growth`), EM refit (:mod:`.dynamics_refit`),
    filter and segmentation (:mod:`.dynamics_filter`), files (:mod:`.dynamics_persistence`).
    """

    FORMAT = FORMAT

    def __init__(
        self,
        dim: int,
        n_inputs: int | None = None,
        select: Sequence[int] | None = None,
        *,
        config: FilterConfig | None = None,
        training: bool = True,
        metadata: dict | None = None,
        **settings,
    ):
        self.dim = integer("dim", dim, 2)
        if n_inputs is not None:
            settings["n_inputs"] = n_inputs
        if select is not None:
            settings["select"] = select
        config = FilterConfig(**settings) if config is None else config.replace(**settings)
        if not isinstance(config, FilterConfig):
            raise TypeError(f"config must be a FilterConfig, got {type(config).__name__}")
        sel = list(range(self.dim)) if config.select is None else list(config.select)
        if max(sel) >= self.dim:
            raise ValueError(f"select must be distinct indices into the {self.dim} entries")
        if config.n_inputs is None:
            raise ValueError(
                "n_inputs must be an integer >= 1 (the featurizer's input_dim), got None"
            )
        ni = config.n_inputs
        if ni >= len(sel):
            raise ValueError(f"n_inputs={ni} leaves no target among {len(sel)} selected entries")
        check_prune_below_hazard(config.prune_mass, config.hazard_lambda)  # the detector's, early
        #: the settings (:class:`~sa_agents.situation.config.FilterConfig`), ``select`` resolved
        self.config = config.replace(select=tuple(sel))
        self.metadata = dict(metadata or {})
        self._sel = np.array(sel, dtype=np.int64)
        self.prior: MatrixNormalInverseWishart | None = None
        #: the entries; an empty tuple until the prior exists (``len`` works either way)
        self.library: DynamicsLibrary | tuple = ()
        self.detector: RegressionBOCD | None = None
        self._warm: list[np.ndarray] = []
        self._warm_episodes: list[int] = []  # the episode of each warm-up vector
        self._buffer: list[np.ndarray] = []
        self._buffer_episodes: list[int] = []
        self._episode = 0
        self._since_refit = 0
        #: a fork's shared identifier (None: this one owns its buffer and its refits)
        self._root: DynamicsIdentifier | None = None
        self._pending: list[np.ndarray] = []  # a fork's training vectors of this episode
        self._generation = 0  # the library generation the belief refers to
        self._foreign = 0  # forks' episodes handed to this buffer
        self.training = bool(training)
        self._reset_run()

    # ------------------------------------------------------------------ properties
    @property
    def n_inputs(self) -> int:
        return self.config.n_inputs

    @property
    def n_outputs(self) -> int:
        return len(self._sel) - self.n_inputs

    @property
    def max_situations(self) -> int:
        return self.config.max_situations

    @property
    def symbol_dim(self) -> int:
        s = self.config.symbol
        if s in ("posterior", "onehot"):
            return self.max_situations
        return self.n_outputs if s == "bias" else 1

    @property
    def posterior_dim(self) -> int:
        return self.max_situations + 1

    def __len__(self) -> int:
        return len(self.library)

    @property
    def n_situations(self) -> int:
        return len(self.library)

    @property
    def can_save(self) -> bool:
        return self.prior is not None

    @property
    def library_version(self) -> int:
        """The library's refit count (a refit renumbers the entries)."""
        return int(getattr(self.library, "generation", 0))

    def set_training(self, training: bool) -> None:
        """Training grows and refits the library; test phase (False) freezes it, after a
        last refit over what was buffered since the previous one (so the frozen entries are
        fitted on all the training data, not left as grown from single runs)."""
        c = self.config
        if (
            self.training
            and not training
            and isinstance(self.library, DynamicsLibrary)
            and c.refit_every > 0
            and self._since_refit > 0
            and len(self._buffer) >= c.refit_min
        ):
            self.refit()
        self.training = bool(training)
        if isinstance(self.library, DynamicsLibrary):
            (self.library.unfreeze if self.training else self.library.freeze)()

    # ------------------------------------------------------------------ stepping
    def _reset_run(self) -> None:
        """An episode starts: a fresh run, and (unless keep_belief) a fresh belief."""
        self._run: list[np.ndarray] = []
        self._log_belief: np.ndarray | None = (
            getattr(self, "_log_belief", None) if self.config.keep_belief else None
        )
        self._map = -1
        self._cand, self._cand_since, self._cand_count = -1, 0, 0
        self._confirmed = -1
        self._t_ep = 0
        self._last_change = 0
        if self.detector is not None:
            self.detector.reset()

    def reset_step(self, created: int | None = None) -> SituationStep:
        """The answer before the first transition of an episode (same fields as a step)."""
        return SituationStep(
            id=-1, symbol=np.zeros(self.symbol_dim), distance=float("inf"), changepoint=False,
            changepoint_at=None, run_length=0, created=created,
            posterior=np.zeros(self.posterior_dim), probability=0.0,
        )  # fmt: skip

    def step(self, x: np.ndarray) -> SituationStep:
        """Feed one situation vector (length ``dim``, finite)."""
        x = as_vector(x, "situation vector", self.dim)[self._sel]
        if self.prior is None:
            self._warm.append(x)
            self._warm_episodes.append(self._episode)
            if len(self._warm) < self.config.warmup:
                self._t_ep += 1
                self._run.append(x)
                return self._answer(None, False, None, None)
            self._start(np.array(self._warm))
            run = self._run + [x]
            self._run = []
            out = None
            for v in run:
                out = self._step(v)
            return out
        return self._step(x)

    def _start(self, warm: np.ndarray) -> None:
        c = self.config
        self.prior = MatrixNormalInverseWishart.from_data(
            warm, self.n_inputs, strength=c.prior_strength
        )
        self.detector = self._make_detector(self.prior)
        self.library = DynamicsLibrary(self.prior)
        self.set_training(self.training)
        if self.training:  # this episode's warm-up vectors are buffered as step replays them
            for v, e in zip(self._warm, self._warm_episodes, strict=True):
                if e != self._episode:
                    self._remember(v, e)
        self._t_ep = 0
        self._warm, self._warm_episodes = [], []

    def _make_detector(self, prior: MatrixNormalInverseWishart) -> RegressionBOCD:
        """The conditional BOCD that closes runs (and, with ``changepoint_source="bocd"``,
        declares changes)."""
        c = self.config
        return RegressionBOCD(
            prior, hazard_lambda=c.hazard_lambda, max_run_length=c.max_run_length,
            confirm=5, prune_mass=c.prune_mass,
        )  # fmt: skip

    def _step(self, x: np.ndarray) -> SituationStep:
        if not self.training and self.config.changepoint_source == "filter":
            return self._filter_only(x)
        det = self.detector.update(x)
        if det.outlier:  # a gross outlier: nothing learned, the belief kept
            return self._answer(self._current_post(), False, None, None)
        t = self._t_ep
        self._t_ep += 1
        if self.training:
            self._remember(x)
        self._run.append(x)
        created = None
        if det.changepoint and self.training:
            split = len(self._run) - (self.detector.t - det.changepoint_at)
            created = self._close(np.array(self._run[: max(split, 0)]))
            self._run = self._run[max(split, 0) :]
        post, ll = self._filter(x)
        changepoint, at = False, None
        if self.config.changepoint_source == "bocd":
            if det.changepoint:
                changepoint, at = True, det.changepoint_at
        else:
            changepoint, at = self._filter_change(post, t)
        if changepoint:
            self._last_change = at
        self._map = int(np.argmax(post[:-1])) if len(post) > 1 else -1
        return self._answer(post, changepoint, at, created, ll)

    # ------------------------------------------------------------------ learning
    def end_run(self) -> int | None:
        """Close the current run (an episode ended); refit when due. Returns the id of an
        entry created from the closed run, if any."""
        created = None
        if self._root is not None:
            self._root._absorb(self._pending)
            self._pending = []
        if self.training and isinstance(self.library, DynamicsLibrary):
            created = self._close(np.array(self._run)) if self._run else None
            c = self.config
            if (
                self._root is None
                and c.refit_every > 0
                and self._since_refit >= c.refit_every
                and len(self._buffer) >= c.refit_min
            ):
                self.refit()
        self._episode += 1
        self._reset_run()
        return created

    # ------------------------------------------------------------------ copies
    def frozen_copy(self) -> DynamicsIdentifier:
        """A deep copy in the test phase, its library exactly as this one's is now.

        For labelling data under the current library (:meth:`SAPETSAgent.relabel_buffer
        <sa_agents.pets.agent.SAPETSAgent.relabel_buffer>`) without touching this
        identifier: its open run, belief, buffer and refit schedule stay as they are, and,
        unlike ``set_training(False)``, no last refit runs first (which would give the copy
        entries this identifier does not have)."""
        twin = copy.deepcopy(self)
        twin.training = False
        if isinstance(twin.library, DynamicsLibrary):
            twin.library.freeze()
        return twin

    # ------------------------------------------------------------------ forks
    def fork(self) -> DynamicsIdentifier:
        """A run state for another stream (a vector env's sub-env) on this identifier.

        The fork has its own filter belief, changepoint state, run and detector, and shares
        the prior and the library (the same objects): an entry either grows is both's, and
        an id means the same situation in every stream. In training, each of its episodes
        is handed whole to this identifier's buffer at the episode's end (as an episode of
        its own, so EM never links rows of different streams), and only this identifier
        refits, on a schedule that counts every stream's rows: one set of entries, fitted on
        all the data. A refit renumbers the entries, so a fork's belief restarts (uniform)
        when the library's ``generation`` changes. Needs the prior (after warm-up)."""
        if self.prior is None:
            raise RuntimeError(
                "the identifier has no prior yet (still warming up): nothing to share"
            )
        root = self._root or self
        fork = DynamicsIdentifier(
            self.dim, config=self.config, training=self.training, metadata=self.metadata
        )
        fork.prior, fork.library, fork._root = self.prior, self.library, root
        fork.detector = fork._make_detector(self.prior)
        fork._generation = self.library.generation
        return fork

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | Path) -> Path:
        """Prior, entries, configuration and metadata to a versioned ``.npz`` (atomic)."""
        return save_dynamics_identifier(self, path)

    @classmethod
    def load(cls, path: str | Path, training: bool = False, **expected) -> DynamicsIdentifier:
        """Load a saved identifier (frozen by default); ``expected`` metadata is checked."""
        return load_dynamics_identifier(cls, path, training, **expected)
