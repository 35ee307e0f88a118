"""The run-length recursion of Bayesian online changepoint detection (Adams & MacKay 2007)
and its change criterion, for any run model.

Run-length convention: after observation ``x_t`` the run length ``r_t = k`` means the last ``k``
observations form the current run; ``r_t = 0`` means ``x_t`` closed the previous run and the
next observation starts a new one from the prior. With a constant hazard ``H = 1/lambda``::

    P(r_t = k + 1, x_1:t) = P(r_{t-1} = k, x_1:t-1) p(x_t | run k) (1 - H)
    P(r_t = 0,     x_1:t) = H * sum_k P(r_{t-1} = k, x_1:t-1) p(x_t | run k)

so ``P(r_t = 0 | x_1:t) = H`` at every step: "changepoint probability > growth probability"
can never fire and is not used here. The change criterion (see :class:`RunLengthDetector`)
looks instead at where the most probable current run *started*. The run models are in
:mod:`sa_agents.situation.bocd`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sa_agents.situation.validation import as_vector


@dataclass(frozen=True)
class BOCDStep:
    """What one observation told the detector.

    ``run_length_posterior[k] = P(r_t = k | x_1:t)``; ``changepoint`` is True at the step the
    criterion fires, and ``changepoint_at`` is then the index (0-based, counting observations
    absorbed by this detector) of the first observation of the new segment. ``outlier``: the
    observation was a gross outlier (see :class:`RunLengthDetector`) and was left out: nothing
    changed and it got no index.
    """

    t: int
    changepoint: bool
    changepoint_at: int | None
    run_length_posterior: np.ndarray
    map_run_length: int
    segment_start: int
    outlier: bool = False


class RunLengthDetector:
    """Bayesian online changepoint detection with the change criterion below, for any
    conjugate run model (subclasses hold the per-run statistics and their predictive).

    Change criterion (fires on sustained changes, not on single outliers):

    1. Let ``c_t = t + 1 - argmax_k P(r_t = k | x_1:t)`` be where the most probable current run
       started. A *candidate* change exists when ``c_t`` lies after the current segment's start.
    2. It is *confirmed* when, for ``confirm`` consecutive steps, the most probable run started
       after the segment start at positions spanning at most ``start_tolerance`` steps, and the
       new run holds at least ``confirm`` observations.
    3. Outlier guard: the candidate run, without the two points at its boundary, must be better
       explained by a fresh run from the prior than by a continuation of the old segment
       (closed-form Bayes factor of two evidences under the run model). A lone outlier makes
       BOCD start a run at or right after itself, but the points after it fit the old segment,
       so the guard rejects it (and leaves it out of later comparisons).

    Then ``changepoint`` is True, ``changepoint_at = c_t`` and the segment start moves there.

    Gross outliers: a finite observation farther than ``gross_sigmas`` (default 1000)
    predictive standard deviations from the prior (a sensor glitch such as 1e10 in a
    unit-scale stream) would wreck the rank-one updates of every run (precision lost, then
    NaN). It is left out instead: the step returns ``outlier=True`` and changes nothing. Any
    non-finite statistic after an update raises ``FloatingPointError`` naming the step.

    Pruning (``prune_mass``): the longest run lengths whose posterior mass is below it are
    dropped (after a change the old runs hold almost none), so a step costs what the runs
    that matter cost instead of ``max_run_length`` hypotheses.
    """

    prior_type: type = object

    def __init__(
        self,
        prior,
        hazard_lambda: float = 60.0,
        max_run_length: int | None = 300,
        confirm: int = 5,
        start_tolerance: int = 2,
        outlier_guard: bool = True,
        refactor_every: int = 100,
        prune_mass: float | None = None,
        gross_sigmas: float = 1e3,
    ):
        if not isinstance(prior, self.prior_type):
            raise TypeError(
                f"prior must be a {self.prior_type.__name__}, got {type(prior).__name__}"
            )
        if not (math.isfinite(hazard_lambda) and hazard_lambda > 1.0):
            raise ValueError(f"hazard_lambda must be > 1 (H = 1/lambda), got {hazard_lambda}")
        if max_run_length is not None and int(max_run_length) < 1:
            raise ValueError(f"max_run_length must be >= 1 or None, got {max_run_length}")
        if int(confirm) < 1 or int(start_tolerance) < 0 or int(refactor_every) < 1:
            raise ValueError("confirm and refactor_every must be >= 1, start_tolerance >= 0")
        self.prior = prior
        self.hazard_lambda = float(hazard_lambda)
        self.max_run_length = None if max_run_length is None else int(max_run_length)
        self.confirm = int(confirm)
        self.start_tolerance = int(start_tolerance)
        self.outlier_guard = bool(outlier_guard)
        self.refactor_every = int(refactor_every)
        if prune_mass is not None and not (math.isfinite(prune_mass) and 0.0 < prune_mass < 0.1):
            raise ValueError(f"prune_mass must be in (0, 0.1) or None, got {prune_mass}")
        if prune_mass is not None:
            check_prune_below_hazard(prune_mass, self.hazard_lambda)
        if not (math.isfinite(gross_sigmas) and gross_sigmas > 1.0):
            raise ValueError(f"gross_sigmas must be > 1, got {gross_sigmas}")
        #: run lengths whose posterior mass (and Viterbi score, in :meth:`segment`) falls
        #: below this are dropped from the tail (None: keep up to ``max_run_length``)
        self.prune_mass = None if prune_mass is None else float(prune_mass)
        #: an observation farther than this many predictive standard deviations from the
        #: prior (squared Mahalanobis distance > gross_sigmas^2 * dim) is a gross outlier
        self.gross_sigmas = float(gross_sigmas)
        self.dim = prior.dim
        self._log_h = -math.log(self.hazard_lambda)
        self._log_1mh = math.log1p(-1.0 / self.hazard_lambda)
        self._prepare_prior()
        self.reset()

    # hooks a run model implements ------------------------------------------------
    def _prepare_prior(self) -> None:
        """Precompute what every new run starts from."""
        raise NotImplementedError

    def _alloc_stats(self, cap: int) -> None:
        """Allocate per-slot statistics for ``cap`` hypotheses, all set to the prior."""
        raise NotImplementedError

    def _stats(self) -> tuple[np.ndarray, ...]:
        """The per-slot statistic arrays (slot on axis 0)."""
        raise NotImplementedError

    def _set_prior(self, slot: int) -> None:
        raise NotImplementedError

    def _predict_and_update(
        self, x: np.ndarray, live: slice | np.ndarray, rl: np.ndarray
    ) -> np.ndarray:
        """Log predictive density of ``x`` under the runs in slots ``live`` (a slice, or an
        index array when pruning has dropped runs between them; run lengths ``rl``), then
        fold ``x`` into each of them. Must be O(runs * cost of one rank-one step)."""
        raise NotImplementedError

    def _refactor(self) -> None:
        """Rebuild every held run's statistics exactly from the data window."""
        raise NotImplementedError

    def _prior_distance(self, x: np.ndarray) -> float:
        """Squared Mahalanobis distance of ``x`` under the prior predictive, per dimension."""
        raise NotImplementedError

    # ------------------------------------------------------------------ state
    # Hypotheses live in a ring of ``cap`` slots; the slot of run length k is (head - k) % cap.
    def reset(self) -> None:
        """Forget everything: the next observation starts a run from the prior (P(r_0=0) = 1)."""
        cap = 64 if self.max_run_length is None else self.max_run_length + 1
        self._alloc(cap)
        self._n = 1  # active hypotheses (run lengths 0..n-1)
        self._head = 0  # slot of run length 0
        self._logp[0] = 0.0
        self.t = 0  # observations seen
        self.log_evidence = 0.0
        self.segment_start = 0
        self._recent_starts: list[int] = []
        self._outliers: set[int] = set()  # indices the guard judged outliers
        self._guard_cache: tuple | None = None  # (old segment's rows, its posterior)
        cap_x = 64 if self.max_run_length is None else self.max_run_length
        self._xbuf = np.zeros((cap_x, self.dim))
        self._vit: np.ndarray | None = None  # Viterbi scores per slot (only in segment())
        self._vit_back: list[int] = []

    def _alloc(self, cap: int) -> None:
        self._cap = cap
        self._logp = np.full(cap, -np.inf)
        if getattr(self, "_vit", None) is not None:
            self._vit = np.full(cap, -np.inf)
        self._alloc_stats(cap)

    def _arrays(self) -> tuple[np.ndarray, ...]:
        """Every per-slot array: the run statistics, the log masses and the Viterbi scores."""
        extra = () if self._vit is None else (self._vit,)
        return (*self._stats(), self._logp, *extra)

    def _slots(self) -> np.ndarray:
        """Slot index of run lengths 0..n-1."""
        return (self._head - np.arange(self._n)) % self._cap

    def _grow_capacity(self) -> None:
        order = self._slots()[::-1]  # oldest first: afterwards run length k sits at n-1-k
        old = [a[order] for a in self._arrays()]
        self._alloc(2 * self._cap)
        n = self._n
        for new, values in zip(self._arrays(), old, strict=True):
            new[:n] = values
        self._head = n - 1

    def _live(self, n: int) -> slice | np.ndarray:
        """Slots (of ``0..n-1``) whose run is still held: all of them (a slice) unless
        pruning dropped some between the live ones (their log mass is ``-inf``)."""
        if self.prune_mass is None:
            return slice(0, n)
        held = self._logp[:n] > -np.inf
        if self._vit is not None:
            held |= self._vit[:n] > -np.inf
        return slice(0, n) if held.all() else np.flatnonzero(held)

    def _prune(self, post: np.ndarray) -> np.ndarray:
        """Drop the run lengths with negligible mass (and Viterbi score): the tail is cut
        off (keeping at least the runs the change criterion looks at); a dropped run between
        live ones gets log mass ``-inf`` and is no longer scored or updated. In a long
        segment only the few shortest runs and those near the segment's length hold mass, so
        a step costs what those cost instead of one rank-one update per step of the run.
        Returns the run-length posterior afterwards."""
        keep_mask = post >= self.prune_mass
        # a posterior spread thinner than prune_mass everywhere (possible for a prune_mass
        # near its 0.1 bound) must not lose every run: the most probable one stays
        keep_mask[int(np.argmax(post))] = True
        slots = self._slots()
        if self._vit is not None:
            v = self._vit[slots]
            keep_mask |= v - v.max() >= math.log(self.prune_mass)
        drop = slots[~keep_mask]
        if len(drop):
            self._logp[drop] = -np.inf
            if self._vit is not None:
                self._vit[drop] = -np.inf
            post = np.where(keep_mask, post, 0.0)
            post /= post.sum()
        keep = int(np.flatnonzero(keep_mask)[-1]) + 1 if keep_mask.any() else 1
        keep = max(keep, self.confirm + self.start_tolerance + 2)
        if self._n - keep < 8:  # compaction copies every run: only when it pays
            return post
        order = slots[:keep][::-1]  # oldest kept first
        for a in self._arrays():
            a[:keep] = a[order]
        self._logp[keep:] = -np.inf
        self._n, self._head = keep, keep - 1
        return post[:keep]

    def _window(self, k: int) -> np.ndarray:
        """The last ``k`` observations, oldest first."""
        cap = self._xbuf.shape[0]
        idx = (self.t - k + np.arange(k)) % cap
        return self._xbuf[idx]

    # ------------------------------------------------------------------ API
    def update(self, x: np.ndarray) -> BOCDStep:
        """Feed one observation; returns the run-length posterior and the change decision."""
        x = as_vector(x, "x", self.dim)
        if self._prior_distance(x) > self.gross_sigmas**2:
            return self._outlier_step()
        cap, head, n = self._cap, self._head, self._n
        # active slots are always 0..n-1 (the ring only wraps once it is full)
        rl = (head - np.arange(n)) % cap  # run length held by each slot
        live = self._live(n)
        if isinstance(live, slice):
            lp = logpdf = self._predict_and_update(x, live, rl)
        else:  # pruning dropped runs between the live ones: only those are scored
            lp = self._predict_and_update(x, live, rl[live])
            logpdf = np.full(n, -np.inf)
            logpdf[live] = lp
        if not np.isfinite(lp).all():
            raise FloatingPointError(
                f"observation {self.t}: a run's predictive density is not finite "
                f"(largest |x| entry {float(np.max(np.abs(x))):.3g})"
            )
        joint = self._logp[:n] + logpdf
        if self._vit is not None:
            vj = self._vit[:n] + logpdf
            best = int(np.argmax(vj))
            self._vit_back.append(int(rl[best]))  # the closed run held rl + 1 observations
            v_fresh = float(vj[best]) + self._log_h
            self._vit[:n] = vj + self._log_1mh
        step_evidence = _logsumexp(joint)
        self.log_evidence += step_evidence
        growth = joint + (self._log_1mh - step_evidence)

        self._store(x)
        self._advance(growth, v_fresh if self._vit is not None else None)

        if self.t % self.refactor_every == 0 and self._n > 1:
            self._refactor()

        post = self.run_length_posterior
        if self.prune_mass is not None and self._n > 16:
            post = self._prune(post)
        map_r = int(np.argmax(post))
        changepoint, changepoint_at = self._criterion(map_r)
        return BOCDStep(
            t=self.t - 1,
            changepoint=changepoint,
            changepoint_at=changepoint_at,
            run_length_posterior=post,
            map_run_length=map_r,
            segment_start=self.segment_start,
        )

    def _store(self, x: np.ndarray) -> None:
        """Keep ``x`` in the window of observations (grown when runs are unbounded)."""
        cap_x = self._xbuf.shape[0]
        if self.max_run_length is None and self.t >= cap_x:
            self._xbuf = np.concatenate([self._xbuf, np.zeros_like(self._xbuf)])
            cap_x = self._xbuf.shape[0]
        self._xbuf[self.t % cap_x] = x
        self.t += 1

    def _advance(self, growth: np.ndarray, v_fresh: float | None) -> None:
        """Run k becomes run k + 1 (``growth``: their new log masses); a fresh slot takes
        the prior with mass H (and, tracking the MAP path, ``v_fresh``)."""
        cap, head, n = self._cap, self._head, self._n
        self._logp[:n] = growth
        if n == cap and self.max_run_length is not None:
            new_slot = self._fold_oldest(head, cap)
        else:
            if n == cap:
                self._grow_capacity()
            new_slot = self._n
            self._n += 1
        self._head = new_slot
        self._set_prior(new_slot)
        self._logp[new_slot] = self._log_h
        if self._vit is not None:
            self._vit[new_slot] = v_fresh

    def _fold_oldest(self, head: int, cap: int) -> int:
        """Run max_run_length + 1 folds into run max_run_length ("at least that long"),
        whose statistics are those of the last max_run_length observations; returns the
        slot it frees."""
        oldest = (head + 1) % cap
        if cap > 1:
            second = (head + 2) % cap
            dead = self._logp[second] == -np.inf and (
                self._vit is None or self._vit[second] == -np.inf
            )
            held = self._logp[oldest] > -np.inf or (
                self._vit is not None and self._vit[oldest] > -np.inf
            )
            if dead and held:
                # pruning dropped run max_run_length - 1, so its statistics are stale:
                # the folded run keeps the oldest one's (one observation more, and one
                # more per step like this, until the next _refactor rebuilds the window)
                for a in self._stats():
                    a[second] = a[oldest]
            self._logp[second] = np.logaddexp(self._logp[second], self._logp[oldest])
            if self._vit is not None:
                self._vit[second] = max(self._vit[second], self._vit[oldest])
        return oldest

    def _outlier_step(self) -> BOCDStep:
        """The answer for a gross outlier: nothing absorbed, nothing changed."""
        post = self.run_length_posterior
        return BOCDStep(
            t=self.t - 1,
            changepoint=False,
            changepoint_at=None,
            run_length_posterior=post,
            map_run_length=int(np.argmax(post)),
            segment_start=self.segment_start,
            outlier=True,
        )

    def segment(self, X: np.ndarray, min_length: int = 1) -> list[int]:
        """MAP segmentation of a whole series: the rows where a new segment starts (not 0).

        The most probable sequence of run lengths given all of ``X`` (Viterbi on the
        run-length lattice, decoded backwards; Adams & MacKay's model, the "bocpd" of
        benchmark tables), under this detector's prior and hazard, with no run-length cap.
        Rows with NaN are missing: skipped, as are gross outliers (the class docstring).
        Does not touch this detector's online state. ``min_length > 1`` then removes the
        segments of fewer observations: an interior one (a burst of spikes) merges with both
        neighbours, one at either end with its neighbour.
        """
        if isinstance(min_length, bool) or int(min_length) < 1:
            raise ValueError(f"min_length must be an integer >= 1, got {min_length!r}")
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"X must have shape (n, {self.dim}), got {X.shape}")
        if np.isinf(X).any():
            raise ValueError("X has infinite entries (use NaN to mark missing values)")
        det = type(self)(
            self.prior,
            hazard_lambda=self.hazard_lambda,
            max_run_length=None,
            refactor_every=self.refactor_every,
            prune_mass=self.prune_mass or 1e-12,
            gross_sigmas=self.gross_sigmas,
        )
        det._vit = np.full(det._cap, -np.inf)
        det._vit[0] = 0.0
        rows = []  # row of X of every absorbed observation
        for i, x in enumerate(X):
            if np.isnan(x).any():
                continue
            if not det.update(x).outlier:
                rows.append(i)
        if not rows:
            return []
        v = det._vit[det._slots()]
        r = int(np.argmax(v))  # the last segment holds the last r observations
        j = len(rows) - r  # absorbed index of its first observation
        starts = []
        if r == 0:  # the best path closed a run exactly at the end
            j = len(rows) - 1 - det._vit_back[len(rows) - 1]
        while j > 0:
            starts.append(j)
            j = j - 1 - det._vit_back[j - 1]
        return [rows[s] for s in _drop_short(sorted(starts), len(rows), int(min_length))]

    def _criterion(self, map_r: int) -> tuple[bool, int | None]:
        start = self.t - map_r  # index of the first observation of the MAP run
        if start <= self.segment_start:
            self._recent_starts.clear()
            return False, None
        self._recent_starts.append(start)
        if len(self._recent_starts) > self.confirm:
            self._recent_starts.pop(0)
        if len(self._recent_starts) < self.confirm or map_r < self.confirm:
            return False, None
        if max(self._recent_starts) - min(self._recent_starts) > self.start_tolerance:
            return False, None
        if self.outlier_guard and self._looks_like_outlier(start):
            return False, None  # re-tested next step, with one more observation
        self.segment_start = start
        self._recent_starts.clear()
        self._outliers = {i for i in self._outliers if i >= start}
        return True, start

    def _looks_like_outlier(self, start: int) -> bool:
        """True when the candidate run is explained by the old segment once the boundary is cut.

        A lone outlier either opens a run at itself or, absorbed by the old run, inflates its
        covariance so that a run right after it wins. Both boundary points (``start - 1`` and
        ``start``) are therefore left out, as are points already judged outliers, and the
        remaining new points are scored as "continuing the old segment" against "a new run
        from the prior" by their evidences under the run model and the hazard terms.
        """
        first_held = max(self.segment_start, self.t - self._xbuf.shape[0])
        old_idx = [i for i in range(first_held, start - 1) if i not in self._outliers]
        new_idx = list(range(start + 1, self.t))
        if len(old_idx) < 2 or len(new_idx) < 1:
            return False
        cap = self._xbuf.shape[0]
        rest = self._xbuf[np.array(new_idx) % cap]
        # a candidate the guard rejected is re-tested every step with the same old segment
        # (until it is accepted or the MAP run moves): its posterior is computed once
        key = tuple(old_idx)
        cached = self._guard_cache
        if cached is not None and cached[0] == key:
            old_post = cached[1]
        else:
            old_post = self.prior.update_batch(self._xbuf[np.array(old_idx) % cap])
            self._guard_cache = (key, old_post)
        continued = old_post.log_marginal_likelihood(rest) + self._log_1mh
        fresh = self.prior.log_marginal_likelihood(rest) + self._log_h
        if continued > fresh:
            self._outliers.update((start - 1, start))
            return True
        return False

    @property
    def run_length_posterior(self) -> np.ndarray:
        """P(r_t = k | x_1:t) for k = 0 .. number of hypotheses - 1."""
        logp = self._logp[self._slots()]
        return np.exp(logp - _logsumexp(logp))


def check_prune_below_hazard(prune_mass: float, hazard_lambda: float) -> None:
    """``ValueError`` unless ``prune_mass < 1/hazard_lambda``: a fresh run's mass is exactly
    the hazard H, so a larger prune_mass prunes every new run at every step and no change
    can be found."""
    if prune_mass >= 1.0 / hazard_lambda:
        raise ValueError(
            f"prune_mass must be below the hazard 1/hazard_lambda = {1.0 / hazard_lambda:.6g}, "
            f"got {prune_mass}: a fresh run's mass is the hazard, so every new run would be "
            "pruned and no change found"
        )


def _drop_short(starts: list[int], n: int, min_length: int) -> list[int]:
    """Remove segments shorter than ``min_length`` (in absorbed observations), shortest
    first: an interior one loses both boundaries, one at an end its inner boundary."""
    starts = list(starts)
    while starts and min_length > 1:
        b = [0, *starts, n]
        lengths = np.diff(b)
        i = int(np.argmin(lengths))
        if lengths[i] >= min_length:
            break
        drop = {b[i], b[i + 1]} - {0, n}
        starts = [s for s in starts if s not in drop]
    return starts


def _logsumexp(a: np.ndarray) -> float:
    """log(sum(exp(a))) for a 1-D array with at least one finite entry (faster than scipy's)."""
    m = float(a.max())
    return m + math.log(float(np.exp(a - m).sum()))
