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
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sa_agents.situation.bocd import RegressionBOCD, check_prune_below_hazard
from sa_agents.situation.dynamics_library import DynamicsLibrary
from sa_agents.situation.hmm import episode_starts_of, forward_backward, sticky_transition, viterbi
from sa_agents.situation.identifier import SituationStep
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.switching_em import (
    SwitchingFit,
    fit_switching_regression,
    smoothed_residual_labels,
)
from sa_agents.situation.validation import as_vector, check_metadata, saved_dim_and_metadata
from sa_agents.util import load_npz_checked, save_npz_atomic

FORMAT = "sa_agents.dynamics_identifier"
VERSION = 1
SYMBOLS = ("posterior", "bias", "onehot", "logmgf")
CHANGEPOINT_SOURCES = ("filter", "bocd")


def _positive_int(name: str, v, minimum: int = 1) -> int:
    if isinstance(v, bool) or not float(v).is_integer() or int(v) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    return int(v)


def _finite(name: str, v, low: float | None = None, low_open: bool = True) -> float:
    f = float(v)
    bad = not math.isfinite(f) or (low is not None and (f <= low if low_open else f < low))
    if bad:
        bound = "" if low is None else f" {'>' if low_open else '>='} {low}"
        raise ValueError(f"{name} must be finite{bound}, got {v!r}")
    return f


def regime_separation(loglik: np.ndarray, responsibilities: np.ndarray) -> np.ndarray:
    """(K, K) separation of regimes: ``min(D[i, j], D[j, i])`` where ``D[i, j]`` is the mean,
    over the rows of regime ``i`` (weighted by its responsibilities), of the log-likelihood
    ratio ``L_i - L_j`` (an empirical KL divergence); the diagonal is ``+inf``."""
    L = np.asarray(loglik, dtype=np.float64)
    g = np.asarray(responsibilities, dtype=np.float64)
    if L.ndim != 2 or L.shape != g.shape:
        raise ValueError(f"loglik {L.shape} and responsibilities {g.shape} must be equal (n, K)")
    w = g / np.maximum(g.sum(axis=0), 1e-12)
    own = np.sum(w * L, axis=0)  # (K,) mean of L_i over regime i's rows
    D = own[:, None] - w.T @ L  # D[i, j] = sum_t w_ti (L_ti - L_tj)
    S = np.minimum(D, D.T)
    np.fill_diagonal(S, np.inf)
    return S


class DynamicsIdentifier:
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
            below which it drops a run length (1e-4; against 1e-6, held-out NMI and F1 of
            ``examples/identify_hidden.py`` identical on E3, E2, the boat and UGV-D1, seeds
            0-2, and the step 9-18 % cheaper on the quadrotor and the ground robot).
        symbol, changepoint_source, confirm, confirm_prob, keep_belief: see the module
            docstring.
        unknown_penalty: log-likelihood handicap of the "unknown" hypothesis.
        metadata: what the vectors are (platform, featurizer dimension, state layout);
            saved with the library and checked by :meth:`check_compatible`.
    """

    def __init__(
        self,
        dim: int,
        n_inputs: int,
        select: Sequence[int] | None = None,
        hazard_lambda: float = 30.0,
        max_situations: int = 8,
        n_situations: int | None = None,
        min_support: int = 15,
        novelty: float = 0.0,
        warmup: int = 300,
        refit_every: int = 1000,
        refit_min: int = 1000,
        buffer_size: int = 20000,
        em_restarts: int = 2,
        em_windows: Sequence[int] = (7,),
        merge_below: float = 0.0,
        stickiness: float = 1000.0,
        tied_slopes: bool = True,
        prior_strength: float = 20.0,
        max_run_length: int = 300,
        prune_mass: float = 1e-4,
        symbol: str = "posterior",
        changepoint_source: str = "filter",
        confirm: int = 3,
        confirm_prob: float = 0.0,
        keep_belief: bool = False,
        unknown_penalty: float = 0.0,
        training: bool = True,
        seed: int = 0,
        metadata: dict | None = None,
    ):
        self.dim = _positive_int("dim", dim, 2)
        sel = list(range(self.dim)) if select is None else [int(i) for i in select]
        if not sel or min(sel) < 0 or max(sel) >= self.dim or len(set(sel)) != len(sel):
            raise ValueError(f"select must be distinct indices into the {self.dim} entries")
        ni = _positive_int("n_inputs", n_inputs)
        if ni >= len(sel):
            raise ValueError(f"n_inputs={ni} leaves no target among {len(sel)} selected entries")
        if symbol not in SYMBOLS:
            raise ValueError(f"symbol must be one of {SYMBOLS}, got {symbol!r}")
        if changepoint_source not in CHANGEPOINT_SOURCES:
            raise ValueError(f"changepoint_source must be one of {CHANGEPOINT_SOURCES}")
        hazard = _finite("hazard_lambda", hazard_lambda, 1.0)
        max_k = _positive_int("max_situations", max_situations)
        n_fit = None if n_situations is None else _positive_int("n_situations", n_situations)
        if n_fit is not None and n_fit > max_k:
            raise ValueError(f"n_situations must be in [1, max_situations={max_k}]")
        windows = [_positive_int("em_windows entry", w) for w in em_windows]
        if not windows:
            raise ValueError("em_windows must name at least one smoothing window")
        cprob = _finite("confirm_prob", confirm_prob, 0.0, low_open=False)
        if not cprob < 1.0:
            raise ValueError(f"confirm_prob must be in [0, 1), got {confirm_prob!r}")
        n_warm = _positive_int("warmup", warmup, 2)
        if n_warm < 2 * ni:
            raise ValueError(f"warmup={n_warm} must be >= 2 n_inputs = {2 * ni} (the prior's fit)")
        self.config = {
            "n_inputs": ni,
            "select": sel,
            "hazard_lambda": hazard,
            "max_situations": max_k,
            "n_situations": None if n_situations is None else int(n_situations),
            "min_support": _positive_int("min_support", min_support, 2),
            "novelty": _finite("novelty", novelty),
            "warmup": n_warm,
            "refit_every": _positive_int("refit_every", refit_every, 0),
            "refit_min": _positive_int("refit_min", refit_min, 2),
            "buffer_size": _positive_int("buffer_size", buffer_size, 2),
            "em_restarts": _positive_int("em_restarts", em_restarts, 0),
            "em_windows": windows,
            "merge_below": _finite("merge_below", merge_below, 0.0, low_open=False),
            "stickiness": _finite("stickiness", stickiness, 0.0, low_open=False),
            "tied_slopes": bool(tied_slopes),
            "prior_strength": _finite("prior_strength", prior_strength, 0.0),
            "max_run_length": _positive_int("max_run_length", max_run_length),
            "prune_mass": _finite("prune_mass", prune_mass, 0.0),
            "symbol": symbol,
            "changepoint_source": changepoint_source,
            "confirm": _positive_int("confirm", confirm),
            "confirm_prob": cprob,
            "keep_belief": bool(keep_belief),
            "unknown_penalty": _finite("unknown_penalty", unknown_penalty, 0.0, low_open=False),
            "seed": int(seed),
        }
        if not self.config["prune_mass"] < 0.1:
            raise ValueError(f"prune_mass must be in (0, 0.1), got {prune_mass}")
        check_prune_below_hazard(self.config["prune_mass"], hazard)  # the detector's, early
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
        return self.config["n_inputs"]

    @property
    def n_outputs(self) -> int:
        return len(self._sel) - self.n_inputs

    @property
    def max_situations(self) -> int:
        return self.config["max_situations"]

    @property
    def symbol_dim(self) -> int:
        s = self.config["symbol"]
        if s in ("posterior", "onehot"):
            return self.max_situations
        return self.n_outputs if s == "bias" else 1

    @property
    def posterior_dim(self) -> int:
        return self.max_situations + 1

    def __len__(self) -> int:
        return len(self.library)

    def set_training(self, training: bool) -> None:
        """Training grows and refits the library; test phase (False) freezes it, after a
        last refit over what was buffered since the previous one (so the frozen entries are
        fitted on all the training data, not left as grown from single runs)."""
        c = self.config
        if (
            self.training
            and not training
            and isinstance(self.library, DynamicsLibrary)
            and c["refit_every"] > 0
            and self._since_refit > 0
            and len(self._buffer) >= c["refit_min"]
        ):
            self.refit()
        self.training = bool(training)
        if isinstance(self.library, DynamicsLibrary):
            (self.library.unfreeze if self.training else self.library.freeze)()

    # ------------------------------------------------------------------ symbols
    def _entry_summaries(self) -> tuple[np.ndarray, np.ndarray]:
        """(K, q) intercept offsets and (K,) log-MGF scalars of the entries."""
        lib = self.library
        if len(lib) == 0:
            return np.zeros((0, self.n_outputs)), np.zeros(0)
        b = lib.biases()
        q = self.n_outputs
        t = np.full(q, 0.1)
        noise = np.array([e.Psi / max(e.nu - q - 1.0, 1.0) for e in lib.entries])
        return b, b @ t + 0.5 * np.einsum("i,kij,j->k", t, noise, t)

    def _symbol(self, weights: np.ndarray) -> np.ndarray:
        """The symbol of a belief over the entries (length K; may sum to < 1: the rest is
        "unknown", which contributes nothing)."""
        s = self.config["symbol"]
        K = len(weights)
        if s == "posterior":
            out = np.zeros(self.max_situations)
            out[:K] = weights
            return out
        if s == "onehot":
            out = np.zeros(self.max_situations)
            if K and weights.max() > 0:
                out[int(np.argmax(weights))] = 1.0
            return out
        b, mgf = self._entry_summaries()
        if s == "bias":
            return weights @ b if K else np.zeros(self.n_outputs)
        return np.array([weights @ mgf if K else 0.0])

    def symbol_of(self, situation_id: int) -> np.ndarray:
        """The symbol when the belief is all on ``situation_id`` (-1: none, all zeros)."""
        K = len(self)
        if situation_id < 0:
            return np.zeros(self.symbol_dim)
        if situation_id >= K:
            raise IndexError(f"no situation {situation_id}; the library has {K}")
        w = np.zeros(K)
        w[situation_id] = 1.0
        return self._symbol(w)

    # ------------------------------------------------------------------ stepping
    def _reset_run(self) -> None:
        """An episode starts: a fresh run, and (unless keep_belief) a fresh belief."""
        self._run: list[np.ndarray] = []
        self._log_belief: np.ndarray | None = (
            getattr(self, "_log_belief", None) if self.config["keep_belief"] else None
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
            if len(self._warm) < self.config["warmup"]:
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
            warm, self.n_inputs, strength=c["prior_strength"]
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
            prior, hazard_lambda=c["hazard_lambda"], max_run_length=c["max_run_length"],
            confirm=5, prune_mass=c["prune_mass"],
        )  # fmt: skip

    def _remember(self, x: np.ndarray, episode: int | None = None) -> None:
        if self._root is not None:  # a fork: its episode goes to the shared buffer at its end
            self._pending.append(x)
            return
        self._buffer.append(x)
        self._buffer_episodes.append(self._episode if episode is None else episode)
        self._since_refit += 1
        if len(self._buffer) > self.config["buffer_size"]:
            del self._buffer[0], self._buffer_episodes[0]

    def _filter(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        """Fold ``x`` into the belief over [entries..., unknown]; (posterior, MAP loglik)."""
        lib = self.library
        if lib.generation != self._generation:  # refitted (renumbered): a fresh belief
            self._generation = lib.generation
            self._log_belief, self._map = None, -1
        K = len(lib)
        L = lib.loglik_row(x)
        L[-1] -= self.config["unknown_penalty"]
        n = K + 1
        if self._log_belief is None or len(self._log_belief) != n:
            prior = np.full(n, 1.0 / n)
        else:
            b = np.exp(self._log_belief - self._log_belief.max())
            b /= b.sum()
            h = 1.0 / self.config["hazard_lambda"]
            prior = (1.0 - h) * b + h * (1.0 - b) / max(n - 1, 1)
        joint = np.log(np.maximum(prior, 1e-300)) + L
        joint -= joint.max()
        post = np.exp(joint)
        post /= post.sum()
        self._log_belief = np.log(np.maximum(post, 1e-300))
        k = int(np.argmax(post[:K])) if K else -1
        return post, (float(L[k]) if k >= 0 else float("nan"))

    def _step(self, x: np.ndarray) -> SituationStep:
        if not self.training and self.config["changepoint_source"] == "filter":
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
        if self.config["changepoint_source"] == "bocd":
            if det.changepoint:
                changepoint, at = True, det.changepoint_at
        else:
            changepoint, at = self._filter_change(post, t)
        if changepoint:
            self._last_change = at
        self._map = int(np.argmax(post[:-1])) if len(post) > 1 else -1
        return self._answer(post, changepoint, at, created, ll)

    def _filter_only(self, x: np.ndarray) -> SituationStep:
        """The frozen step with filter changepoints: no detector needed (the fast path)."""
        if self.detector._prior_distance(x) > self.detector.gross_sigmas**2:
            return self._answer(self._current_post(), False, None, None)
        t = self._t_ep
        self._t_ep += 1
        post, ll = self._filter(x)
        changepoint, at = self._filter_change(post, t)
        if changepoint:
            self._last_change = at
        self._map = int(np.argmax(post[:-1])) if len(post) > 1 else -1
        return self._answer(post, changepoint, at, None, ll)

    def _filter_change(self, post: np.ndarray, t: int) -> tuple[bool, int | None]:
        """A change: a MAP entry other than the confirmed one has held ``confirm`` steps
        and its posterior is at least ``confirm_prob``; located where it took over."""
        K = len(post) - 1
        if K == 0:
            return False, None
        k = int(np.argmax(post[:K]))
        if self._map < 0:  # the episode's first identification is not a change
            self._cand, self._cand_count, self._confirmed = k, self.config["confirm"], k
            return False, None
        if k == self._cand:
            self._cand_count += 1
        else:
            self._cand, self._cand_since, self._cand_count = k, t, 1
        if (
            self._cand != self._confirmed
            and self._cand_count >= self.config["confirm"]
            and post[k] >= self.config["confirm_prob"]
        ):
            self._confirmed = self._cand
            return True, self._cand_since
        return False, None

    def _current_post(self) -> np.ndarray | None:
        """The belief a gross outlier answers with (it is not folded in): the last filtered
        one, or, when the library changed since (an entry created or refitted, here or by
        a fork's root), the uniform belief :meth:`_filter` would start the next step from."""
        if self._log_belief is None:
            return None
        lib = self.library  # a DynamicsLibrary: a belief exists only once the prior does
        n = len(lib) + 1
        if lib.generation != self._generation or len(self._log_belief) != n:
            return np.full(n, 1.0 / n)
        b = np.exp(self._log_belief)
        return b / b.sum()

    def _answer(self, post, changepoint, at, created, ll: float = float("nan")) -> SituationStep:
        full = np.zeros(self.posterior_dim)
        if post is None or len(post) == 1:
            sid, prob, w = -1, 0.0, np.zeros(len(self))
            if post is not None:
                full[-1] = 1.0
        else:
            K = len(post) - 1
            full[:K], full[-1] = post[:K], post[K]
            sid = int(np.argmax(post[:K]))
            prob, w = float(post[sid]), post[:K]
        return SituationStep(
            id=sid,
            symbol=self._symbol(w) if len(w) else np.zeros(self.symbol_dim),
            distance=-ll if math.isfinite(ll) else float("inf"),
            changepoint=bool(changepoint),
            changepoint_at=at,
            run_length=self._t_ep - self._last_change,
            created=created,
            posterior=full,
            probability=prob,
        )

    # ------------------------------------------------------------------ offline
    def map_labels(self, X: np.ndarray, episodes: np.ndarray | None = None) -> np.ndarray:
        """The MAP situation of every row of a whole series ``X`` (n, dim): Viterbi over the
        same sticky chain the online filter runs (entries plus "unknown", switch probability
        ``1 / hazard_lambda``, a fresh chain at every episode start; ``keep_belief`` is an
        online option and ignored here). Gross outliers score as uninformative rows, as the
        online filter keeps its belief on them. ``-1`` where "unknown" is the MAP or before
        the prior exists. The library is not changed."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"X must have shape (n, {self.dim}), got {X.shape}")
        if not np.isfinite(X).all():
            raise ValueError("X has NaN or infinite entries")
        starts = episode_starts_of(episodes, len(X))
        if self.prior is None or len(self.library) == 0 or len(X) == 0:
            return np.full(len(X), -1, dtype=np.int64)
        Xs = X[:, self._sel]
        lib = self.library
        L = np.column_stack([lib.loglik(Xs), lib.prior_loglik(Xs)])
        L[:, -1] -= self.config["unknown_penalty"]
        gross = np.array([self.detector._prior_distance(x) for x in Xs])
        L[gross > self.detector.gross_sigmas**2] = 0.0
        n = L.shape[1]
        path = viterbi(L, sticky_transition(n, 1.0 / self.config["hazard_lambda"]), starts)
        return np.where(path == n - 1, -1, path)

    def segment(self, X: np.ndarray, episodes: np.ndarray | None = None) -> list[int]:
        """MAP segmentation of a whole series: the rows (not 0, not episode starts) where the
        MAP situation of :meth:`map_labels` changes within an episode."""
        ids = self.map_labels(X, episodes)
        same = np.ones(max(len(ids) - 1, 0), dtype=bool)
        if episodes is not None:
            e = np.asarray(episodes)
            same = e[1:] == e[:-1]
        return [int(t) + 1 for t in np.flatnonzero((ids[1:] != ids[:-1]) & same)]

    # ------------------------------------------------------------------ learning
    def _close(self, run: np.ndarray) -> int | None:
        """Grow or refine the library with a closed run (training only)."""
        c = self.config
        if len(run) < c["min_support"] or not isinstance(self.library, DynamicsLibrary):
            return None
        lib = self.library
        fresh = self.prior.log_marginal_likelihood(run) + c["novelty"]
        scores = [e.log_marginal_likelihood(run) for e in lib.entries]
        # growth may exceed n_situations between refits (capping it there lowered the tuning
        # seed's NMI on E3 from 0.60 to 0.57): the refit brings the library back to it
        if (not scores or fresh > max(scores)) and len(lib) < self.max_situations:
            return lib.add_run(run)
        if scores:
            lib.merge_run(int(np.argmax(scores)), run)
        return None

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
                and c["refit_every"] > 0
                and self._since_refit >= c["refit_every"]
                and len(self._buffer) >= c["refit_min"]
            ):
                self.refit()
        self._episode += 1
        self._reset_run()
        return created

    def refit(self) -> None:
        """EM over the buffered training vectors (see the module docstring)."""
        c = self.config
        X = np.array(self._buffer)
        ep = np.array(self._buffer_episodes)
        K = c["n_situations"] or int(np.clip(len(self.library), 2, self.max_situations))
        inits: list[np.ndarray | None] = []
        if len(self.library) >= 1:
            L = self.library.loglik(X)
            starts = np.r_[True, ep[1:] != ep[:-1]]
            g, _, _ = forward_backward(
                L, sticky_transition(L.shape[1], 1.0 / c["hazard_lambda"]), starts
            )
            labels = g.argmax(axis=1)
            if len(np.unique(labels)) >= K:
                inits.append(labels)
        windows = c["em_windows"]
        n_restarts = max(c["em_restarts"], 0 if inits else 1)
        for r in range(len(inits), len(inits) + n_restarts):  # seeds as before em_windows
            w = windows[r % len(windows)]
            inits.append(smoothed_residual_labels(X, self.n_inputs, K, ep, w, c["seed"] + r))
        best = None
        for init in inits:
            fit = self._em(X, ep, K, init)
            if best is None or fit.log_likelihood > best.log_likelihood:
                best = fit
        best = self._merge_close(X, ep, best)
        keep = best.responsibilities.sum(axis=0) >= c["min_support"]
        entries = [e for e, k in zip(best.library.entries, keep, strict=True) if k]
        supports = [s for s, k in zip(best.library.supports, keep, strict=True) if k]
        if entries:
            self.library.set_entries(entries, supports)
        self._since_refit = 0
        self._log_belief = None

    def _em(self, X: np.ndarray, ep: np.ndarray, K: int, init: np.ndarray) -> SwitchingFit:
        c = self.config
        return fit_switching_regression(
            X, self.n_inputs, K, episodes=ep, init_labels=init, tied_slopes=c["tied_slopes"],
            switch_prob=1.0 / c["hazard_lambda"], stickiness=c["stickiness"], prior=self.prior,
            seed=c["seed"],
        )  # fmt: skip

    def _merge_close(self, X: np.ndarray, ep: np.ndarray, fit: SwitchingFit) -> SwitchingFit:
        """Merge regimes the filter cannot tell apart, then refit with one fewer.

        The separation of two regimes is the smaller of the two directed mean log-likelihood
        ratios (:func:`regime_separation`): nats per step by which each one's own rows
        prefer it. Below ``merge_below`` the pair is one situation for the filter: a switch
        between them shows up as MAP flicker and false changepoints, not as identification.
        """
        c = self.config
        while c["merge_below"] > 0 and len(fit.library) > 1:
            S = regime_separation(fit.library.loglik(X), fit.responsibilities)
            i, j = np.unravel_index(np.argmin(S), S.shape)
            if S[i, j] >= c["merge_below"]:
                break
            labels = fit.labels.copy()
            labels[labels == max(i, j)] = min(i, j)
            labels = np.unique(labels, return_inverse=True)[1]
            fit = self._em(X, ep, len(fit.library) - 1, labels)
        return fit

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
        cfg = dict(self.config)
        fork = DynamicsIdentifier(self.dim, training=self.training, metadata=self.metadata, **cfg)
        fork.prior, fork.library, fork._root = self.prior, self.library, root
        fork.detector = fork._make_detector(self.prior)
        fork._generation = self.library.generation
        return fork

    def _absorb(self, rows: list[np.ndarray]) -> None:
        """A fork's finished episode joins the buffer as an episode of its own."""
        if not rows:
            return
        self._foreign += 1
        for x in rows:
            self._buffer.append(x)
            self._buffer_episodes.append(-self._foreign)  # never a neighbour's index
        self._since_refit += len(rows)
        over = len(self._buffer) - self.config["buffer_size"]
        if over > 0:
            del self._buffer[:over], self._buffer_episodes[:over]

    # ------------------------------------------------------------------ persistence
    def check_compatible(self, **expected) -> None:
        """``ValueError`` when saved metadata (platform, featurizer_dim, state_layout)
        differs from what the caller's env has; keys missing on either side are skipped."""
        check_metadata(self.metadata, expected)

    def save(self, path: str | Path) -> Path:
        """Prior, entries, configuration and metadata to a versioned ``.npz`` (atomic)."""
        if self.prior is None:
            raise RuntimeError("nothing to save yet: the prior is still warming up")
        meta, prior_arrays = self.prior.state()
        header = {
            "format": FORMAT, "version": VERSION, "dim": self.dim, "config": self.config,
            "prior": meta, "metadata": self.metadata,
        }  # fmt: skip
        arrays = {f"prior_{k}": v for k, v in prior_arrays.items()}
        arrays.update(self.library.to_arrays())
        return save_npz_atomic(path, header, arrays)

    @classmethod
    def load(cls, path: str | Path, training: bool = False, **expected) -> DynamicsIdentifier:
        """Load a saved identifier (frozen by default); ``expected`` metadata is checked."""
        header, arrays = load_npz_checked(path, FORMAT, VERSION)
        try:
            cfg = dict(header["config"])
            dim, metadata = saved_dim_and_metadata(header)
            ident = cls(dim, metadata=metadata, **cfg)
            prior_arrays = {k[6:]: v for k, v in arrays.items() if k.startswith("prior_")}
            prior = MatrixNormalInverseWishart.from_state(header["prior"], prior_arrays)
            if prior.dim != len(ident._sel) or prior.n_inputs != ident.n_inputs:
                raise ValueError("the prior does not match the configuration")
            q = prior.n_outputs
            if not prior.nu > q + 1:  # its E[Sigma] measures gross outliers
                raise ValueError(f"the prior needs nu > q + 1 = {q + 1}, got {prior.nu}")
            lib = DynamicsLibrary.from_arrays(prior, arrays)
            if len(lib) > ident.max_situations:
                raise ValueError(
                    f"the file holds {len(lib)} entries, more than max_situations="
                    f"{ident.max_situations}"
                )
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{path} is not a valid dynamics identifier file: {e}") from e
        ident.prior, ident.library = prior, lib
        ident.detector = ident._make_detector(prior)
        ident.set_training(training)
        ident.check_compatible(**expected)
        return ident
