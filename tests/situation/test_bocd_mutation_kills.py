"""Exact behaviour of :class:`RunLengthDetector` that the mutation run of ``bocd.py`` found
unpinned (issue 14): the constructor's checks, messages, bounds and defaults; the state after
``reset``; the capacity growth of an uncapped detector; the answer for a gross outlier; the
pruning rule (its thresholds, the runs it keeps, when it compacts); the change criterion and
the outlier guard step by step; ``segment()``'s checks, the detector it builds and its
decoding; and the module helpers ``_drop_short`` and ``_logsumexp``.

Each test's docstring names the mutants it targets (numbers N of
``bocd.xǁRunLengthDetectorǁ<method>__mutmut_N`` or ``bocd.x__<function>__mutmut_N``); which test
kills which mutant first is recorded with the justification of the equivalent ones.
"""

from __future__ import annotations

import math
import re
import signal
from typing import ClassVar

import numpy as np
import pytest

from sa_agents.situation import MultivariateBOCD, NormalWishart, RegressionBOCD
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW
from sa_agents.situation.run_length import _drop_short, _logsumexp


def _prior(d: int = 2) -> NormalWishart:
    return NormalWishart(np.zeros(d), kappa=0.5, nu=d + 3.0, scale=np.eye(d) * (d + 1.0))


@pytest.fixture(autouse=True)
def _no_hang():
    """Fail instead of hanging: several mutants of the decoding loops never end."""

    def _raise(signum, frame):
        raise TimeoutError("the test did not finish within 20 s")

    old = signal.signal(signal.SIGALRM, _raise)
    signal.setitimer(signal.ITIMER_REAL, 20.0)
    yield
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    signal.signal(signal.SIGALRM, old)


# ------------------------------------------------------------------ constructor
def test_constructor_defaults_and_the_types_it_stores():
    """__init__ 1-7, 37-52, 69-84: every default, the stored (converted) settings and the
    log hazard terms."""
    prior = _prior(3)
    det = MultivariateBOCD(prior)
    got = (
        det.hazard_lambda,
        det.max_run_length,
        det.confirm,
        det.start_tolerance,
        det.outlier_guard,
        det.refactor_every,
        det.prune_mass,
        det.gross_sigmas,
    )
    assert got == (60.0, 300, 5, 2, True, 100, None, 1000.0)
    assert det.prior is prior and det.dim == 3
    assert det._log_h == -math.log(60.0)
    assert det._log_1mh == math.log1p(-1.0 / 60.0)
    other = MultivariateBOCD(
        prior,
        hazard_lambda=7,
        max_run_length=np.int64(9),
        confirm=np.int32(3),
        start_tolerance=np.int64(1),
        outlier_guard=0,
        refactor_every=np.int64(11),
        prune_mass=np.float32(0.0625),
        gross_sigmas=50,
    )
    stored = (
        other.hazard_lambda,
        other.max_run_length,
        other.confirm,
        other.start_tolerance,
        other.outlier_guard,
        other.refactor_every,
        other.prune_mass,
        other.gross_sigmas,
    )
    assert stored == (7.0, 9, 3, 1, False, 11, 0.0625, 50.0)
    assert [type(v) for v in stored] == [float, int, int, int, bool, int, float, float]
    assert other._log_h == -math.log(7.0) and other._log_1mh == math.log1p(-1.0 / 7.0)
    assert MultivariateBOCD(prior, max_run_length=None).max_run_length is None
    # P(r_t = 0 | x) = H after every step
    post = MultivariateBOCD(prior, hazard_lambda=4.0).update(np.zeros(3)).run_length_posterior
    assert post[0] == pytest.approx(0.25, rel=1e-14)


def test_the_prior_type_is_checked_by_name():
    """__init__ 8-10."""
    with pytest.raises(TypeError, match=re.escape("prior must be a NormalWishart, got dict")):
        MultivariateBOCD({"mu": 0})
    mniw = MNIW(np.zeros((2, 1)), np.eye(2), 4.0, np.eye(1), 1)
    msg = "prior must be a MatrixNormalInverseWishart, got NormalWishart"
    with pytest.raises(TypeError, match=re.escape(msg)):
        RegressionBOCD(_prior(2))
    assert RegressionBOCD(mniw).prior is mniw


_SETTINGS = "confirm and refactor_every must be >= 1, start_tolerance >= 0"


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"hazard_lambda": 1.0}, "hazard_lambda must be > 1 (H = 1/lambda), got 1.0"),
        ({"hazard_lambda": 0.5}, "hazard_lambda must be > 1 (H = 1/lambda), got 0.5"),
        ({"hazard_lambda": math.inf}, "hazard_lambda must be > 1 (H = 1/lambda), got inf"),
        ({"hazard_lambda": math.nan}, "hazard_lambda must be > 1 (H = 1/lambda), got nan"),
        ({"max_run_length": 0}, "max_run_length must be >= 1 or None, got 0"),
        ({"max_run_length": -3}, "max_run_length must be >= 1 or None, got -3"),
        ({"confirm": 0}, _SETTINGS),
        ({"start_tolerance": -1}, _SETTINGS),
        ({"refactor_every": 0}, _SETTINGS),
        ({"prune_mass": 0.0}, "prune_mass must be in (0, 0.1) or None, got 0.0"),
        ({"prune_mass": 0.1}, "prune_mass must be in (0, 0.1) or None, got 0.1"),
        ({"prune_mass": 0.5}, "prune_mass must be in (0, 0.1) or None, got 0.5"),
        ({"prune_mass": -0.01}, "prune_mass must be in (0, 0.1) or None, got -0.01"),
        ({"prune_mass": math.nan}, "prune_mass must be in (0, 0.1) or None, got nan"),
        ({"prune_mass": math.inf}, "prune_mass must be in (0, 0.1) or None, got inf"),
        ({"gross_sigmas": 1.0}, "gross_sigmas must be > 1, got 1.0"),
        ({"gross_sigmas": math.inf}, "gross_sigmas must be > 1, got inf"),
        ({"gross_sigmas": math.nan}, "gross_sigmas must be > 1, got nan"),
    ],
)
def test_each_setting_is_rejected_with_its_own_message(kw, message):
    """__init__ 11-12, 16-18, 22-24, 34-36, 53-56, 59-62, 64, 66, 68."""
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        MultivariateBOCD(_prior(1), **kw)


@pytest.mark.parametrize(
    "kw",
    [
        {"hazard_lambda": math.nextafter(1.0, 2.0)},
        {"hazard_lambda": 1.5},
        {"max_run_length": 1},
        {"max_run_length": None},
        {"confirm": 1},
        {"start_tolerance": 0},
        {"refactor_every": 1},
        {"prune_mass": 1e-300},
        {"prune_mass": 0.0999, "hazard_lambda": 10.0},
        {"gross_sigmas": math.nextafter(1.0, 2.0)},
        {"gross_sigmas": 1.5},
    ],
)
def test_the_smallest_accepted_settings_make_a_working_detector(kw):
    """__init__ 13-15, 17, 19-21, 25-33, 57-58, 65, 67: the bounds are exclusive/inclusive
    exactly as documented, and the detector runs with them."""
    det = MultivariateBOCD(_prior(1), **kw)
    for x in np.linspace(-1.0, 1.0, 5):
        step = det.update(np.array([x]))
    assert step.t == 4 and step.run_length_posterior.sum() == pytest.approx(1.0)


# ------------------------------------------------------------------ reset and growth
def test_a_new_or_reset_detector_holds_one_run_and_forgets_everything():
    """reset 1-33: the capacity (max_run_length + 1, or 64 uncapped), one run of mass 1, no
    observation, no evidence, segment start 0, an empty guard and no Viterbi state; a reset
    detector then repeats a fresh one exactly."""
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(0, 1, (40, 2)), rng.normal(4, 1, (30, 2))])
    capped = MultivariateBOCD(_prior(2), hazard_lambda=10.0, max_run_length=20)
    uncapped = MultivariateBOCD(_prior(2), hazard_lambda=10.0, max_run_length=None)
    for det, cap, cap_x in ((capped, 21, 20), (uncapped, 64, 64)):
        assert (det._cap, det._n, det._head, det.t) == (cap, 1, 0, 0)
        assert det._xbuf.shape == (cap_x, 2) and not det._xbuf.any()
        assert det.log_evidence == 0.0 and det.segment_start == 0
        assert det._recent_starts == [] and det._outliers == set()
        assert det._guard_cache is None and det._vit is None and det._vit_back == []
        np.testing.assert_array_equal(det.run_length_posterior, [1.0])
        assert det._logp[0] == 0.0 and np.all(det._logp[1:] == -np.inf)
    first = [capped.update(x) for x in X]
    assert any(s.changepoint for s in first) and capped.segment_start > 0
    capped.reset()
    fresh = MultivariateBOCD(_prior(2), hazard_lambda=10.0, max_run_length=20)
    for x in X:
        a, b = capped.update(x), fresh.update(x)
        assert (a.t, a.changepoint, a.changepoint_at, a.segment_start) == (
            b.t,
            b.changepoint,
            b.changepoint_at,
            b.segment_start,
        )
        np.testing.assert_array_equal(a.run_length_posterior, b.run_length_posterior)
    assert capped.log_evidence == fresh.log_evidence


def test_an_uncapped_detector_doubles_its_capacity_and_keeps_every_run():
    """_grow_capacity 7 (and the growth path as a whole): 64 slots, then 128, then 256; every
    run's statistics and mass are those of a detector that never had to grow."""
    rng = np.random.default_rng(1)
    X = np.vstack([rng.normal(0, 1, (70, 2)), rng.normal(3, 1, (70, 2))])
    grow = MultivariateBOCD(_prior(2), 10.0, max_run_length=None, refactor_every=1000)
    big = MultivariateBOCD(_prior(2), 10.0, max_run_length=1000, refactor_every=1000)
    caps = []
    for x in X:
        a, b = grow.update(x), big.update(x)
        np.testing.assert_array_equal(a.run_length_posterior, b.run_length_posterior)
        caps.append(grow._cap)
    assert caps[62] == 64 and caps[63] == 128 and caps[127] == 256 and caps[-1] == 256
    assert sorted(set(caps)) == [64, 128, 256]
    for s1, s2 in zip(grow._stats(), big._stats(), strict=True):
        np.testing.assert_array_equal(s1[grow._slots()], s2[big._slots()])
    assert grow.log_evidence == big.log_evidence


# ------------------------------------------------------------------ gross outliers
def test_a_gross_outliers_step_reports_the_unchanged_state():
    """_outlier_step 1-6, 19: every field of the step, after a change moved the segment start."""
    rng = np.random.default_rng(2)
    X = np.vstack([rng.normal(0, 1, (40, 2)), rng.normal(5, 1, (25, 2))])
    det = MultivariateBOCD(_prior(2), hazard_lambda=20.0)
    steps = [det.update(x) for x in X]
    assert any(s.changepoint for s in steps) and det.segment_start > 0
    before = det.run_length_posterior
    out = det.update(np.array([1e9, -1e9]))
    assert out.outlier is True and out.changepoint is False and out.changepoint_at is None
    assert out.t == 64 and out.segment_start == det.segment_start == steps[-1].segment_start
    assert isinstance(out.run_length_posterior, np.ndarray)
    np.testing.assert_array_equal(out.run_length_posterior, before)
    np.testing.assert_array_equal(det.run_length_posterior, before)
    assert out.map_run_length == int(np.argmax(before)) == steps[-1].map_run_length
    assert out.map_run_length > 0


def test_the_gross_outlier_threshold_is_gross_sigmas_squared_exactly():
    """update 10-13: the prior distance of x here is x^2 (mu 0, T 1, kappa 1, df 2); an
    observation is left out when that exceeds gross_sigmas^2, not when it equals it."""
    prior = NormalWishart(np.zeros(1), kappa=1.0, nu=2.0, scale=np.eye(1))
    det = MultivariateBOCD(prior, gross_sigmas=2.0)
    assert det._prior_distance(np.array([2.0])) == 4.0
    assert not det.update(np.array([2.0])).outlier  # distance 4 == 2^2: kept
    assert det.update(np.array([-2.0000001])).outlier
    det3 = MultivariateBOCD(prior, gross_sigmas=3.0)
    assert not det3.update(np.array([math.sqrt(7.0)])).outlier  # 7 < 9
    assert det3.update(np.array([math.sqrt(10.0)])).outlier  # 10 > 9 (but < 27)


# ------------------------------------------------------------------ pruning
def _filled(n_runs: int, **kw) -> MultivariateBOCD:
    """An unpruned detector holding ``n_runs`` run lengths; pruning switched on afterwards."""
    rng = np.random.default_rng(3)
    det = MultivariateBOCD(_prior(2), 10.0, max_run_length=200, **kw)
    for x in rng.normal(size=(n_runs - 1, 2)):
        det.update(x)
    assert det._n == n_runs
    det.prune_mass = 0.0625
    return det


def _held(det: MultivariateBOCD) -> list[int]:
    """Run lengths whose log mass is still finite."""
    return [int(k) for k in np.flatnonzero(det._logp[det._slots()] > -np.inf)]


def test_prune_keeps_a_run_whose_mass_equals_prune_mass():
    """_prune 2: the threshold is inclusive; the dropped runs are renormalised away."""
    det = _filled(12)
    post = np.zeros(12)
    post[[0, 1, 2, 3]] = [0.5, 0.0625, 0.03125, 0.40625]
    got = det._prune(post.copy())
    want = np.where(np.arange(12) == 2, 0.0, post)
    np.testing.assert_array_equal(got, want / want.sum())
    assert _held(det) == [0, 1, 3] and det._n == 12  # 12 - 9 < 8: no compaction


def _with_viterbi(det: MultivariateBOCD, v_by_run: np.ndarray) -> None:
    det._vit = np.full(det._cap, -np.inf)
    det._vit[det._slots()] = v_by_run


def test_prune_keeps_the_runs_within_prune_mass_of_the_best_viterbi_score():
    """_prune 6-9: a run is kept when its mass or its Viterbi score (relative to the best,
    inclusive) clears prune_mass; dropped runs lose both."""
    post = np.zeros(12)
    post[[0, 1]] = [0.75, 0.25]
    det = _filled(12)
    v = np.full(12, -50.0)
    v[[4, 6, 8]] = [0.0, math.log(0.0625), -2.9]  # best; exactly on the bound; below it
    _with_viterbi(det, v)
    np.testing.assert_array_equal(det._prune(post.copy()), post)
    assert _held(det) == [0, 1, 4, 6]
    assert list(np.flatnonzero(det._vit[det._slots()] > -np.inf)) == [0, 1, 4, 6]
    det = _filled(12)
    v = np.full(12, -60.0)
    v[[4, 6, 8]] = [-10.0, -11.0, -13.0]  # relative -1 kept, -3 dropped
    _with_viterbi(det, v)
    det._prune(post.copy())
    assert _held(det) == [0, 1, 4, 6]


def test_prune_compacts_to_the_runs_the_criterion_needs():
    """_prune 43-45: mass only in the shortest runs still keeps confirm + start_tolerance + 2
    run lengths (4 + 3 + 2 = 9); the kept runs keep their statistics and mass."""
    det = _filled(30, confirm=4, start_tolerance=3)
    mu_before = det._mu[det._slots()[:2]].copy()
    logp_before = det._logp[det._slots()[:2]].copy()
    post = np.zeros(30)
    post[[0, 1]] = [0.25, 0.75]
    got = det._prune(post.copy())
    np.testing.assert_array_equal(got, post[:9])
    assert det._n == 9 and det._head == 8 and len(det.run_length_posterior) == 9
    assert _held(det) == [0, 1]
    np.testing.assert_array_equal(det._mu[det._slots()[:2]], mu_before)
    np.testing.assert_array_equal(det._logp[det._slots()[:2]], logp_before)
    assert np.all(det._logp[9:] == -np.inf)


def test_prune_cuts_the_tail_right_after_the_longest_kept_run():
    """_prune 36: the longest kept run is run 20, so 21 run lengths remain."""
    det = _filled(30)
    post = np.zeros(30)
    post[[0, 20]] = [0.125, 0.875]
    got = det._prune(post.copy())
    np.testing.assert_array_equal(got, post[:21])
    assert det._n == 21 and _held(det) == [0, 20]


def test_prune_compacts_only_when_eight_or_more_runs_would_go():
    """_prune 47-48: 17 runs keeping 9 compacts (8 go); 16 runs keeping 9 does not (7)."""
    post = np.zeros(17)
    post[[0, 1]] = [0.5, 0.5]
    det = _filled(17)
    assert len(det._prune(post.copy())) == 9 and det._n == 9
    det = _filled(16)
    assert len(det._prune(post[:16].copy())) == 16 and det._n == 16
    assert _held(det) == [0, 1]


# ------------------------------------------------------------------ the change criterion
def _criterion_detector(**kw) -> MultivariateBOCD:
    det = MultivariateBOCD(_prior(1), hazard_lambda=10.0, outlier_guard=False, **kw)
    det.t = 100
    return det


def _run(det: MultivariateBOCD, starts: list[int]) -> list[tuple[bool, int | None]]:
    """Feed the criterion MAP runs that start at ``starts`` (one per step, from t = 100)."""
    out = []
    for s in starts:
        det.t += 1
        out.append(det._criterion(det.t - s))
    return out


def test_the_criterion_fires_after_confirm_close_starts():
    """_criterion 1-4, 6, 8-10, 12-13, 16-17, 21, 24: with confirm 3 and start_tolerance 1 the
    change fires at the third start after the segment start whose spread is at most 1."""
    det = _criterion_detector(confirm=3, start_tolerance=1)
    det.segment_start = 50
    assert _run(det, [50, 40]) == [(False, None), (False, None)]  # not after the start
    assert det._recent_starts == []
    assert _run(det, [90, 96, 96]) == [(False, None)] * 3  # spread 6 > 1
    assert det._recent_starts == [90, 96, 96]
    assert _run(det, [97]) == [(True, 97)]  # window [96, 96, 97]: spread 1 == tolerance
    assert det.segment_start == 97 and det._recent_starts == []
    # a start at (or before) the new segment start clears the window again
    assert _run(det, [99, 97]) == [(False, None), (False, None)] and det._recent_starts == []


def test_the_criterion_needs_confirm_starts_and_a_run_of_confirm_observations():
    """_criterion 9-11: fewer than confirm starts never fire, however long the run; a MAP
    run of exactly confirm observations may."""
    det = _criterion_detector(confirm=3, start_tolerance=5)
    assert _run(det, [60]) == [(False, None)]
    assert _run(det, [60]) == [(False, None)]
    assert _run(det, [60]) == [(True, 60)]
    # MAP runs of 0, 1, 2 observations: three equal starts but too short; then 3: fires
    det = _criterion_detector(confirm=3, start_tolerance=0)
    det.t = 98
    assert _run(det, [99, 99, 99]) == [(False, None)] * 3
    assert _run(det, [99]) == [(True, 99)]


def test_the_outlier_guard_is_asked_only_when_enabled_and_about_the_start():
    """_criterion 18-20, 22-23: a guarded candidate is re-tested (no change, window kept);
    without the guard the guard is not consulted; on a change the outliers before the new
    start are forgotten (those at or after it kept)."""
    asked = []

    def says_outlier(start):
        asked.append(start)
        return True

    det = _criterion_detector(confirm=2, start_tolerance=0)
    det._looks_like_outlier = says_outlier
    assert _run(det, [80, 80]) == [(False, None), (True, 80)]
    assert asked == []
    det = _criterion_detector(confirm=2, start_tolerance=0)
    det.outlier_guard = True
    det._looks_like_outlier = says_outlier
    assert _run(det, [80, 80, 80]) == [(False, None), (False, None), (False, None)]
    assert asked == [80, 80] and det.segment_start == 0 and det._recent_starts == [80, 80]
    det._looks_like_outlier = lambda start: False
    det._outliers = {78, 79, 80, 85}
    assert _run(det, [80]) == [(True, 80)]
    assert det._outliers == {80, 85}


class _StubPosterior:
    def __init__(self, owner, value):
        self.owner, self.value = owner, value

    def log_marginal_likelihood(self, rows):
        self.owner.scored.append(np.array(rows))
        return self.value


class _StubPrior:
    """Stands in for the prior inside the guard: records the rows it is given and returns
    fixed log evidences (``old`` for the old segment's posterior, ``fresh`` for the prior)."""

    def __init__(self, old: float, fresh: float):
        self.old, self.fresh = old, fresh
        self.batches, self.scored = [], []

    def update_batch(self, rows):
        self.batches.append(np.array(rows))
        return _StubPosterior(self, self.old)

    def log_marginal_likelihood(self, rows):
        self.scored.append(np.array(rows))
        return self.fresh


def _guard_detector(n: int, lam: float = 4.0, max_run_length: int | None = 300):
    rng = np.random.default_rng(4)
    X = rng.normal(size=(n, 2))
    det = MultivariateBOCD(_prior(2), lam, max_run_length=max_run_length)
    for x in X:
        det.update(x)
    det.segment_start, det._outliers, det._guard_cache = 0, set(), None
    return det, X


def test_the_guard_compares_the_two_evidences_with_their_hazard_terms():
    """_looks_like_outlier 49-55, 59-60: continued = old + log(1 - H) against
    fresh = prior + log H (lambda 4: the margin is log 3); a tie is not an outlier."""
    lh, l1 = math.log(0.25), math.log(0.75)
    for d, want in [(-1.0, True), (-1.2, False), (0.0, True), (1.7, True), (-30.0, False)]:
        det, _ = _guard_detector(30)
        det.prior = _StubPrior(old=d, fresh=0.0)
        assert det._looks_like_outlier(20) is want, d
        assert (d + l1 > lh) is want
    det, _ = _guard_detector(30, lam=2.0)
    assert det._log_h == det._log_1mh
    det.prior = _StubPrior(old=-3.5, fresh=-3.5)
    assert det._looks_like_outlier(20) is False


def test_the_guard_scores_the_rows_after_the_boundary_against_the_old_segment():
    """_looks_like_outlier 1-23, 30-34, 45-47, 56-58: the old segment is the held rows from
    the segment start up to two before the candidate start, without known outliers; the new
    rows start one after it; an outlier verdict marks both boundary rows."""
    det, X = _guard_detector(30)
    det.segment_start = 3
    det._outliers = {5, 9}
    stub = det.prior = _StubPrior(old=0.0, fresh=-5.0)
    assert det._looks_like_outlier(20) is True
    old = [i for i in range(3, 19) if i not in (5, 9)]
    np.testing.assert_array_equal(stub.batches[0], X[old])
    np.testing.assert_array_equal(stub.scored[0], X[21:30])  # continued
    np.testing.assert_array_equal(stub.scored[1], X[21:30])  # fresh
    assert det._outliers == {5, 9, 19, 20}
    assert det._guard_cache[0] == tuple(old)
    # a capped buffer holds only the last max_run_length rows: the old segment starts there
    det, X = _guard_detector(60, max_run_length=25)
    stub = det.prior = _StubPrior(old=-5.0, fresh=0.0)
    assert det._looks_like_outlier(50) is False
    np.testing.assert_array_equal(stub.batches[0], X[35:49])
    np.testing.assert_array_equal(stub.scored[0], X[51:60])
    assert det._outliers == set()


def test_the_guard_needs_two_old_rows_and_one_new_row():
    """_looks_like_outlier 24-29: with one old row or no new row the guard says no outlier
    without scoring; two old rows and one new row are enough."""
    det, X = _guard_detector(10)
    stub = det.prior = _StubPrior(old=0.0, fresh=-5.0)
    assert det._looks_like_outlier(2) is False  # old rows [0]: one
    assert det._looks_like_outlier(9) is False  # new rows: none (start + 1 == t)
    assert stub.batches == [] and stub.scored == []
    assert det._looks_like_outlier(3) is True  # old rows [0, 1], new rows 4..9
    np.testing.assert_array_equal(stub.batches[0], X[:2])
    det._outliers = set()
    assert det._looks_like_outlier(8) is True  # new row [9] alone
    np.testing.assert_array_equal(stub.scored[-1], X[9:10])


def test_the_guard_computes_the_old_segments_posterior_once_per_old_segment():
    """_looks_like_outlier 35-48: a re-test with the same old segment reuses the cached
    posterior (the same object, no new batch update); another old segment recomputes it."""
    det, X = _guard_detector(30)
    stub = det.prior = _StubPrior(old=-5.0, fresh=0.0)
    assert det._looks_like_outlier(20) is False
    key, post = det._guard_cache
    assert key == tuple(range(19)) and isinstance(post, _StubPosterior)
    assert det._looks_like_outlier(20) is False
    assert len(stub.batches) == 1 and det._guard_cache[1] is post
    assert det._looks_like_outlier(15) is False
    assert len(stub.batches) == 2 and det._guard_cache[0] == tuple(range(14))
    np.testing.assert_array_equal(stub.batches[1], X[:14])
    # the real prior: the cached posterior is the batch posterior of the old rows
    det, X = _guard_detector(30)
    det._looks_like_outlier(20)
    want = det.prior.update_batch(X[:19])
    np.testing.assert_array_equal(det._guard_cache[1].mu, want.mu)
    np.testing.assert_array_equal(det._guard_cache[1].scale, want.scale)


# ------------------------------------------------------------------ segment()
def _spiky_series() -> np.ndarray:
    """One-observation spikes at rows 0 and 12 and a level shift at 20 (1-D)."""
    rng = np.random.default_rng(0)
    X = rng.normal(0, 0.3, size=(30, 1))
    X[0] = 9.0
    X[12] = 9.0
    X[20:] += 4.0
    return X


def _spiky_detector(cls=MultivariateBOCD, **kw):
    prior = NormalWishart(np.zeros(1), kappa=0.5, nu=4.0, scale=np.eye(1) * 2.0)
    return cls(prior, hazard_lambda=10.0, **kw)


def test_segment_keeps_one_observation_segments_by_default():
    """segment 1, 71: the default min_length is 1, so both spikes are their own segments,
    the first row's included (a segment starting at absorbed index 1)."""
    det = _spiky_detector()
    X = _spiky_series()
    assert det.segment(X) == [1, 12, 13, 20]
    assert det.segment(X, min_length=1) == [1, 12, 13, 20]
    assert det.segment(X, min_length=2) == [20]


@pytest.mark.parametrize("bad", [0, -2, True, False])
def test_segment_rejects_a_min_length_below_one_or_a_bool(bad):
    """segment 2-6."""
    det = _spiky_detector()
    msg = f"min_length must be an integer >= 1, got {bad!r}"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        det.segment(_spiky_series(), min_length=bad)


def test_segment_checks_the_shape_and_infinite_entries_with_exact_messages():
    """segment 12-22."""
    det = MultivariateBOCD(_prior(2))
    with pytest.raises(ValueError, match=re.escape("X must have shape (n, 2), got (4, 3)")):
        det.segment(np.zeros((4, 3)))
    with pytest.raises(ValueError, match=re.escape("X must have shape (n, 2), got (4,)")):
        det.segment(np.zeros(4))
    X = np.zeros((4, 2))
    X[2, 1] = -np.inf
    msg = "X has infinite entries (use NaN to mark missing values)"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        det.segment(X)


def test_segment_reads_a_nested_list_as_floats_none_being_missing():
    """segment 9-11: X is converted to float64 first, so a row of None is a missing row."""
    det = _spiky_detector()
    X = _spiky_series()
    rows = [[float(v)] for v in X[:, 0]]
    rows.insert(5, [None])
    assert det.segment(rows) == [1, 13, 14, 21]
    Xn = np.insert(X, 5, np.nan, axis=0)
    assert det.segment(Xn) == [1, 13, 14, 21]


class _Recording(MultivariateBOCD):
    made: ClassVar[list[dict]] = []

    def __init__(self, prior, **kw):
        _Recording.made.append(kw)
        super().__init__(prior, **kw)


def test_segment_runs_an_uncapped_pruned_detector_with_this_ones_settings():
    """segment 23-39: the offline detector gets this detector's hazard, refactor_every,
    gross_sigmas and prune_mass (1e-12 when this one does not prune), and no cap."""
    X = _spiky_series()
    det = _spiky_detector(_Recording, refactor_every=13, gross_sigmas=50.0)
    _Recording.made.clear()
    det.segment(X)
    want = {
        "hazard_lambda": 10.0,
        "max_run_length": None,
        "refactor_every": 13,
        "prune_mass": 1e-12,
        "gross_sigmas": 50.0,
    }
    assert _Recording.made == [want]
    det = _spiky_detector(_Recording, prune_mass=1e-3)
    _Recording.made.clear()
    det.segment(X)
    assert _Recording.made[0]["prune_mass"] == 1e-3
    assert _Recording.made[0]["gross_sigmas"] == 1000.0
    assert _Recording.made[0]["refactor_every"] == 100
    # the gross outlier rule is this detector's: with gross_sigmas 5 the spikes (distance
    # 54 > 25) are left out and only the level shift remains
    assert _spiky_detector(gross_sigmas=5.0).segment(X) == [20]


def test_segment_leaves_the_online_state_alone_and_decodes_min_length():
    """segment 79-86: min_length reaches _drop_short with the number of absorbed rows."""
    det = _spiky_detector()
    X = _spiky_series()
    det.update(X[1])
    post = det.run_length_posterior
    assert det.segment(X, min_length=3) == [20]
    assert det.segment(X[:16], min_length=3) == []  # [0,1) [1,12) [12,13) [13,16)
    assert det.segment(X[:16]) == [1, 12, 13]
    assert det.t == 1 and det._vit is None
    np.testing.assert_array_equal(det.run_length_posterior, post)
    assert det.segment(np.full((3, 1), np.nan)) == []


# ------------------------------------------------------------------ module helpers
def test_drop_short_removes_short_segments_shortest_first():
    """_drop_short 1-21: hand-worked cases: an interior short segment loses both of its
    boundaries, one at an end its inner boundary; a segment exactly min_length long stays."""
    assert _drop_short([3, 7], 10, 3) == [3, 7]  # lengths 3, 4, 3: all kept
    assert _drop_short([5, 6], 10, 2) == []  # [5, 6) is one long
    assert _drop_short([1, 40], 100, 3) == [40]  # first segment of one
    assert _drop_short([5, 98], 100, 3) == [5]  # last segment of two
    assert _drop_short([10, 11, 40], 100, 3) == [40]  # interior spike
    assert _drop_short([10, 12, 40], 100, 3) == [40]
    assert _drop_short([10, 40], 100, 1) == [10, 40]
    assert _drop_short([], 2, 3) == []  # nothing to drop, even when n < min_length
    assert _drop_short([], 10, 3) == []
    starts = [4, 6]
    assert _drop_short(starts, 10, 3) == [] and starts == [4, 6]  # input untouched
    assert isinstance(_drop_short((2, 8), 10, 2), list)


def test_logsumexp_is_exact_and_does_not_overflow():
    """_logsumexp 1-7."""
    assert _logsumexp(np.array([0.0, 0.0])) == math.log(2.0)
    assert _logsumexp(np.array([-np.inf, 1.5])) == 1.5
    assert _logsumexp(np.array([1000.0, 1000.0])) == 1000.0 + math.log(2.0)
    assert _logsumexp(np.array([-3.0, -1.0])) == pytest.approx(
        math.log(math.exp(-3) + math.exp(-1))
    )


# ------------------------------------------------------------------ update()
def test_update_checks_x_with_messages_naming_x():
    """update 1-9: x is checked by name and against the detector's dimension."""
    det = MultivariateBOCD(_prior(3))
    with pytest.raises(ValueError, match=r"^x must have length 3, got 2$"):
        det.update(np.zeros(2))
    with pytest.raises(ValueError, match=re.escape("x must be a 1-D vector, got shape (1, 3)")):
        det.update(np.zeros((1, 3)))
    with pytest.raises(ValueError, match=re.escape("x has non-finite entries (NaN or inf)")):
        det.update(np.array([0.0, np.nan, 1.0]))
    assert det.t == 0
    assert det.update([1, 2, 3]).t == 0  # a list of ints is a float vector


class _NaNAtStep3(MultivariateBOCD):
    """A run model whose predictive density of the 4th observation is NaN for one run."""

    def _predict_and_update(self, x, live, rl):
        out = super()._predict_and_update(x, live, rl)
        if self.t == 3:
            out[-1] = np.nan
        return out


def test_a_non_finite_predictive_density_raises_naming_the_step_and_the_largest_entry():
    """update 42-47."""
    det = _NaNAtStep3(_prior(2))
    for x in ([0.5, -0.25], [0.1, 0.2], [-0.3, 0.0]):
        det.update(np.array(x))
    msg = "observation 3: a run's predictive density is not finite (largest |x| entry 2.5)"
    with pytest.raises(FloatingPointError, match=f"^{re.escape(msg)}$"):
        det.update(np.array([1.0, -2.5]))


def _lml(prior: NormalWishart, rows: np.ndarray) -> float:
    return prior.log_marginal_likelihood(rows) if len(rows) else 0.0


def test_log_evidence_is_the_sum_over_the_segmentations_of_three_observations():
    """update 63-69: log p(x_1:3) by hand: four segmentations, each with its hazard terms."""
    prior = _prior(2)
    X = np.array([[0.3, -0.1], [1.2, 0.4], [-0.8, 2.0]])
    det = MultivariateBOCD(prior, hazard_lambda=4.0)
    evid = [det.update(x) and det.log_evidence for x in X]
    lh, l1 = math.log(0.25), math.log(0.75)
    assert evid[0] == pytest.approx(_lml(prior, X[:1]), rel=1e-12)
    two = np.logaddexp(l1 + _lml(prior, X[:2]), lh + _lml(prior, X[:1]) + _lml(prior, X[1:2]))
    assert evid[1] == pytest.approx(two, rel=1e-12)
    terms = [
        2 * l1 + _lml(prior, X),
        l1 + lh + _lml(prior, X[:2]) + _lml(prior, X[2:]),
        lh + l1 + _lml(prior, X[:1]) + _lml(prior, X[1:]),
        2 * lh + _lml(prior, X[:1]) + _lml(prior, X[1:2]) + _lml(prior, X[2:]),
    ]
    assert evid[2] == pytest.approx(float(np.logaddexp.reduce(terms)), rel=1e-12)


def _capped_reference(prior, X, lam, R):
    """The capped recursion from scratch: run R + 1 folds into run R, whose predictive is
    that of the last R observations; densities from batch marginal likelihoods."""
    lh, l1 = math.log(1 / lam), math.log1p(-1 / lam)
    logp, out = np.array([0.0]), []
    for t, x in enumerate(X):
        pred = []
        for k in range(len(logp)):
            run = X[t - k : t]
            pred.append(_lml(prior, np.vstack([run, x])) - _lml(prior, run))
        joint = logp + np.array(pred)
        new = np.concatenate([[lh + np.logaddexp.reduce(joint)], joint + l1])
        if len(new) > R + 1:
            new = np.concatenate([new[:R], [np.logaddexp(new[R], new[R + 1])]])
        logp = new - np.logaddexp.reduce(new)
        out.append(np.exp(logp))
    return out


@pytest.mark.parametrize("R", [1, 2, 4])
def test_a_capped_detector_folds_the_oldest_run_into_the_capped_one(R):
    """update 86-98, 100-101, 115, 117-122, 128-138: the capped posterior step by step
    against the recursion from scratch (the ring wraps several times)."""
    rng = np.random.default_rng(7)
    prior = _prior(2)
    X = np.vstack([rng.normal(0, 1, (7, 2)), rng.normal(2, 1, (7, 2))])
    det = MultivariateBOCD(prior, hazard_lambda=3.0, max_run_length=R, refactor_every=5)
    for step, ref in zip(map(det.update, X), _capped_reference(prior, X, 3.0, R), strict=True):
        np.testing.assert_allclose(step.run_length_posterior, ref, rtol=1e-9, atol=1e-12)
        assert step.run_length_posterior[0] == pytest.approx(1 / 3.0, rel=1e-12)


def _full_capped(R: int = 6, n_rows: int = 20):
    """A capped detector with pruning switched on (so dead runs are skipped) and a full ring."""
    rng = np.random.default_rng(8)
    X = rng.normal(size=(n_rows + 1, 2))
    det = MultivariateBOCD(_prior(2), 10.0, max_run_length=R, prune_mass=1e-3, refactor_every=10**6)
    for x in X[:n_rows]:
        det.update(x)
    assert det._n == det._cap == R + 1
    return det, X


def test_the_capped_run_takes_the_oldest_runs_statistics_when_its_own_were_dropped():
    """update 99, 102-104, 107-108, 110, 116: run R - 1 dropped: after the step run R is the
    continuation of the old run R (its R + 1 observations) with that run's mass."""
    R = 6
    det, X = _full_capped(R)
    slots = det._slots()
    det._logp[slots[R - 1]] = -np.inf  # as pruning leaves it
    det.update(X[20])
    capped = det._slots()[R]
    assert capped == slots[R - 1]
    want = det.prior.update_batch(X[21 - (R + 1) : 21])
    np.testing.assert_allclose(det._mu[capped], want.mu, rtol=1e-10)
    np.testing.assert_allclose(det._tinv[capped] @ want.scale, np.eye(2), atol=1e-9)
    assert det.run_length_posterior[R] > 0


def test_a_dropped_oldest_run_leaves_the_capped_run_as_it_is():
    """update 109, 111-112: the oldest run dropped: nothing is copied; with run R - 1
    dropped too, the capped run stays dropped and its statistics untouched."""
    R = 6
    det, X = _full_capped(R)
    slots = det._slots()
    det._logp[slots[R]] = -np.inf
    det.update(X[20])
    capped = det._slots()[R]
    want = det.prior.update_batch(X[21 - R : 21])  # its own R observations
    np.testing.assert_allclose(det._mu[capped], want.mu, rtol=1e-10)
    det, X = _full_capped(R)
    slots = det._slots()
    det._logp[slots[R]] = det._logp[slots[R - 1]] = -np.inf
    frozen = [a[slots[R - 1]].copy() for a in det._stats()]
    det.update(X[20])
    capped = det._slots()[R]
    assert det._logp[capped] == -np.inf
    for a, a0 in zip(det._stats(), frozen, strict=True):
        np.testing.assert_array_equal(a[capped], a0)


def test_refactoring_happens_every_refactor_every_observations():
    """update 139-144: the statistics are rebuilt after observation refactor_every, 2 *
    refactor_every, ..., also when the detector holds only two runs."""
    rng = np.random.default_rng(9)
    X = rng.normal(size=(13, 2))
    for kw, want in [
        ({"refactor_every": 4, "max_run_length": None}, [4, 8, 12]),
        ({"refactor_every": 1, "max_run_length": 1}, list(range(1, 14))),
        ({"refactor_every": 5, "max_run_length": 3}, [5, 10]),
    ]:
        det = MultivariateBOCD(_prior(2), 10.0, **kw)
        calls, orig = [], det._refactor
        det._refactor = lambda orig=orig, det=det, calls=calls: (calls.append(det.t), orig())
        for x in X:
            det.update(x)
        assert calls == want, kw


def test_the_windowed_statistics_after_a_refactor_are_the_batch_posteriors():
    """_window 1-7, update 70-84: the refactor rebuilds every run from the stored rows (capped
    ring before and after wrapping; uncapped buffer after it doubled)."""
    rng = np.random.default_rng(10)
    X = rng.normal(size=(140, 2)) * [1.0, 3.0]
    prior = _prior(2)
    for R, every, t in [(10, 7, 7), (10, 7, 35), (None, 66, 132)]:
        det = MultivariateBOCD(prior, 10.0, max_run_length=R, refactor_every=every)
        for x in X[:t]:
            det.update(x)
        if R is None:
            np.testing.assert_array_equal(det._window(t), X[:t])
        slots = det._slots()
        for k in {1, 3, det._n - 1}:
            want = prior.update_batch(X[t - k : t])
            np.testing.assert_allclose(det._mu[slots[k]], want.mu, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(det._tinv[slots[k]] @ want.scale, np.eye(2), atol=1e-10)


def test_pruning_starts_once_the_detector_holds_seventeen_runs():
    """update 145-151: up to 16 runs nothing is pruned; at 17 the light runs go, and the
    step returns the pruned posterior."""
    rng = np.random.default_rng(5)
    X = rng.normal(size=(18, 2))
    prior = NormalWishart(np.zeros(2), kappa=0.5, nu=5.0, scale=np.eye(2) * 3.0)
    det = MultivariateBOCD(prior, 60.0)
    det.prune_mass = 0.09  # above the hazard (the constructor refuses it): prunes at once
    steps = [det.update(x) for x in X]
    assert [np.count_nonzero(s.run_length_posterior) for s in steps[:15]] == list(range(2, 17))
    assert len(steps[15].run_length_posterior) == 17
    assert np.count_nonzero(steps[15].run_length_posterior) == 1
    np.testing.assert_array_equal(steps[-1].run_length_posterior, det.run_length_posterior)
    assert steps[-1].map_run_length == int(np.argmax(det.run_length_posterior))


def test_a_change_step_reports_where_the_new_segment_starts():
    """update 152-170: every field of the steps of a stream with one change."""
    rng = np.random.default_rng(2)
    X = np.vstack([rng.normal(0, 1, (40, 2)), rng.normal(5, 1, (25, 2))])
    det = MultivariateBOCD(_prior(2), hazard_lambda=20.0)
    steps = [det.update(x) for x in X]
    assert [s.t for s in steps] == list(range(65))
    fired = [s for s in steps if s.changepoint]
    assert len(fired) == 1 and fired[0].changepoint is True
    s = fired[0]
    assert s.changepoint_at == s.segment_start == 40 and s.outlier is False
    assert s.t - s.changepoint_at + 1 >= det.confirm
    assert all(q.changepoint is False and q.changepoint_at is None for q in steps if q is not s)
    assert [q.segment_start for q in steps] == [0] * s.t + [40] * (65 - s.t)
    for q in steps[-3:]:
        assert q.map_run_length == int(np.argmax(q.run_length_posterior))


def test_dropped_runs_are_neither_scored_nor_updated():
    """_live 1, 8, 16 (and update 19-41): runs that pruning dropped keep their statistics."""
    rng = np.random.default_rng(11)
    X = rng.normal(size=(61, 2))
    prior = NormalWishart(np.zeros(2), kappa=0.5, nu=5.0, scale=np.eye(2) * 3.0)
    det = MultivariateBOCD(prior, 30.0, max_run_length=1000)
    det.prune_mass = 0.05  # above the hazard (the constructor refuses it): many runs drop
    for x in X[:60]:
        det.update(x)
    slots = det._slots()
    dead = slots[det._logp[slots] == -np.inf]
    assert len(dead) > 5
    frozen = [a[dead].copy() for a in det._stats()]
    n = det._n
    det.update(X[60])
    assert det._n >= n  # no compaction moved them
    assert np.all(det._logp[dead] == -np.inf)
    for a, a0 in zip(det._stats(), frozen, strict=True):
        np.testing.assert_array_equal(a[dead], a0)


class _Keeping(MultivariateBOCD):
    made: ClassVar[list[MultivariateBOCD]] = []

    def __init__(self, prior, **kw):
        super().__init__(prior, **kw)
        _Keeping.made.append(self)


# ------------------------------------------------------------------ segment(): decoding
def _brute_force_map(prior, X, lam):
    """Best segmentation by enumerating every set of boundaries."""
    lh, l1 = math.log(1 / lam), math.log1p(-1 / lam)
    best, arg = -np.inf, None
    for mask in range(2 ** (len(X) - 1)):
        starts = [i + 1 for i in range(len(X) - 1) if mask >> i & 1]
        bounds = [0, *starts, len(X)]
        lp = len(starts) * lh + (len(X) - 1 - len(starts)) * l1
        lp += sum(
            prior.log_marginal_likelihood(X[a:b])
            for a, b in zip(bounds[:-1], bounds[1:], strict=True)
        )
        if lp > best:
            best, arg = lp, starts
    return best, arg


@pytest.mark.parametrize("lam", [1.5, 2.0, 5.0])
def test_segment_is_the_brute_force_map_segmentation_for_any_hazard(lam):
    """segment 55-78, update 50-62: also for a hazard above 1/2, where the best path closes
    a run at the last observation (run length 0 wins at the end)."""
    rng = np.random.default_rng(12)
    X = np.vstack([rng.normal(0, 1, (4, 1)), rng.normal(4, 0.5, (3, 1)), rng.normal(-3, 1, (3, 1))])
    prior = NormalWishart(np.zeros(1), kappa=0.5, nu=4.0, scale=np.eye(1) * 2.0)
    det = _Keeping(prior, hazard_lambda=lam)
    best, want = _brute_force_map(prior, X, lam)
    _Keeping.made.clear()
    assert det.segment(X) == want
    assert want  # not the trivial answer
    # the offline detector's Viterbi scores: float64, the best is the best path's log joint
    # (plus the last step's transition)
    inner = _Keeping.made[-1]
    v = inner._vit[inner._slots()]
    assert inner._vit.dtype == np.float64
    lh, l1 = math.log(1 / lam), math.log1p(-1 / lam)
    assert v.max() == pytest.approx(best + max(lh, l1), rel=1e-10)


def test_segment_of_one_long_regime_holds_more_than_64_runs():
    """_alloc 8-20: 150 rows of one regime: the offline detector's capacity doubles twice
    (with its Viterbi scores) and the answer is one segment."""
    rng = np.random.default_rng(3)
    X = rng.normal(size=(150, 1))
    det = _Keeping(NormalWishart(np.zeros(1), 0.5, 4.0, np.eye(1) * 2.0), hazard_lambda=30.0)
    _Keeping.made.clear()
    assert det.segment(X) == []
    inner = _Keeping.made[-1]
    assert inner is not det and inner._cap == 256 and len(inner._vit) == 256
    assert inner._vit.dtype == np.float64
