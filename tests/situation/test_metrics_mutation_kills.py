"""Exact behaviour of sa_agents.situation.metrics, pinned to kill surviving mutants (issue 14).

Hand-worked F1 / lag / covering cases (matches exactly at the margin boundary), empty and
one-cluster inputs, and NMI against hand-computed values and (optionally) scikit-learn.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from sa_agents.situation.metrics import (
    changepoint_f1,
    covering,
    detection_lags,
    normalized_mutual_information,
)

NMI_MSG = "labelings must be non-empty and of equal length"


# --------------------------------------------------------------------------- changepoint_f1


def test_f1_is_a_maximum_matching_not_nearest_first():
    """8 is nearer 10 than 0, but 8 -> 0 and 12 -> 10 match both (a nearest-first matching
    took 8 -> 10 and left 12 with nothing: tp 1, the defect this pins)."""
    out = changepoint_f1(np.array([0, 10]), np.array([8, 12]), margin=10)
    assert out == {"precision": 1.0, "recall": 1.0, "f1": 1.0, "tp": 2.0}
    out = changepoint_f1(np.array([10, 13]), np.array([12, 14]), margin=3)
    assert out == {"precision": 1.0, "recall": 1.0, "f1": 1.0, "tp": 2.0}


def test_f1_a_detection_takes_the_earliest_change_within_its_margin():
    """5 is within 5 of 0 and 10: it takes 0, so 14 can still take 10; 6 within 5 of 4 and
    10 takes 4, and 11 takes 10. Unsorted inputs give the same."""
    for truth, found in (([0, 10], [5, 14]), ([4, 10], [6, 11]), ([10, 4], [11, 6])):
        out = changepoint_f1(np.array(truth), np.array(found), margin=5)
        assert out == {"precision": 1.0, "recall": 1.0, "f1": 1.0, "tp": 2.0}


def test_f1_true_positives_equal_a_maximum_bipartite_matching():
    """Against scipy's assignment solver on random cases: the most pairs (true change,
    detection) within the margin that a one-to-one matching allows."""
    from scipy.optimize import linear_sum_assignment

    rng = np.random.default_rng(0)
    for _ in range(300):
        truth = rng.choice(60, size=rng.integers(0, 8), replace=False)
        found = rng.integers(0, 60, size=rng.integers(0, 10))
        margin = int(rng.integers(0, 6))
        ok = np.abs(truth[:, None] - found[None, :]) <= margin
        want = 0
        if ok.size:
            r, c = linear_sum_assignment(-ok.astype(float))
            want = int(ok[r, c].sum())
        assert changepoint_f1(truth, found, margin)["tp"] == want, (truth, found, margin)


def test_f1_negative_margin_is_an_error():
    with pytest.raises(ValueError, match="margin must be >= 0, got -1"):
        changepoint_f1(np.array([1]), np.array([1]), margin=-1)


def test_f1_each_true_change_matched_at_most_once():
    """Two detections next to one true change: only one counts.
    Kills changepoint_f1 26 (used.add(None) lets the true change match twice)."""
    out = changepoint_f1(np.array([5]), np.array([5, 6]), margin=2)
    assert out["tp"] == 1.0
    assert out["precision"] == 0.5
    assert out["recall"] == 1.0
    assert out["f1"] == pytest.approx(2 * 0.5 * 1.0 / 1.5, rel=1e-15)


def test_f1_margin_boundary_counts():
    """Distance == margin matches; margin + 1 does not (boundary pin; no listed survivor)."""
    assert changepoint_f1(np.array([10]), np.array([13]), margin=3)["tp"] == 1.0
    assert changepoint_f1(np.array([10]), np.array([7]), margin=3)["tp"] == 1.0
    assert changepoint_f1(np.array([10]), np.array([14]), margin=3)["tp"] == 0.0


def test_f1_empty_truth_and_empty_detections_is_perfect():
    """Nothing to find and nothing found: precision = recall = f1 = 1.
    Kills changepoint_f1 34 (precision 0), 36 (precision 2), 37 (precision 0), 43 (recall 2)."""
    out = changepoint_f1(np.array([], dtype=int), np.array([], dtype=int), margin=3)
    assert out == {"precision": 1.0, "recall": 1.0, "f1": 1.0, "tp": 0.0}


def test_f1_no_detections_with_true_changes_has_zero_precision():
    """Missed everything: precision 0, recall 0, f1 0.
    Kills changepoint_f1 35 (or True), 37 (not dropped), 38 (else 1.0)."""
    out = changepoint_f1(np.array([5, 20]), np.array([], dtype=int), margin=3)
    assert out == {"precision": 0.0, "recall": 0.0, "f1": 0.0, "tp": 0.0}


def test_f1_detections_without_true_changes_has_recall_one_precision_zero():
    """No true changes, one false alarm: precision 0, recall 1 (not a division by zero), f1 0.
    Kills changepoint_f1 41 (tp / 0) and 43 (recall 2.0)."""
    out = changepoint_f1(np.array([], dtype=int), np.array([3]), margin=3)
    assert out == {"precision": 0.0, "recall": 1.0, "f1": 0.0, "tp": 0.0}


def test_f1_is_harmonic_mean_of_precision_and_recall():
    """One of two true changes found, no false alarm: p=1, r=1/2, f1 = 2/3.
    Kills changepoint_f1 52 (2 * p / r / (p + r) gives 8/3)."""
    out = changepoint_f1(np.array([5, 50]), np.array([6]), margin=2)
    assert out["precision"] == 1.0
    assert out["recall"] == 0.5
    assert out["f1"] == pytest.approx(2.0 / 3.0, rel=1e-15)


# --------------------------------------------------------------------------- detection_lags


def test_lags_reject_declared_and_located_of_different_length():
    """declared_at and located_at must pair up one to one.
    Kills detection_lags 5, 8, 9 (zip without strict silently truncates)."""
    with pytest.raises(ValueError, match=re.escape("zip() argument 2 is shorter than argument 1")):
        detection_lags(np.array([10]), np.array([12, 30]), np.array([10]), margin=2)


def test_lags_need_the_location_within_margin_not_just_a_later_declaration():
    """A detection declared after the change but located far from it is no hit.
    Kills detection_lags 10 (or instead of and)."""
    out = detection_lags(np.array([10]), np.array([20]), np.array([50]), margin=2)
    assert out.shape == (1,)
    assert np.isnan(out[0])


def test_lags_location_exactly_margin_away_counts():
    """|loc - t| == margin is a hit (<=); margin + 1 is not.
    Kills detection_lags 13 (< margin)."""
    out = detection_lags(np.array([10, 40]), np.array([15, 45]), np.array([12, 43]), margin=2)
    assert out[0] == 5.0
    assert np.isnan(out[1])


def test_lags_declaration_at_the_change_itself_is_lag_zero():
    """d == t counts (lag 0); a declaration before the change does not.
    Kills detection_lags 14 (d > t)."""
    out = detection_lags(np.array([10]), np.array([10]), np.array([10]), margin=0)
    assert out.tolist() == [0.0]
    before = detection_lags(np.array([10]), np.array([9]), np.array([10]), margin=0)
    assert np.isnan(before[0])


def test_lags_are_float64_even_when_every_change_is_hit_with_int_inputs():
    """The earliest hit wins, and the result is float64 (room for NaN) even from int arrays.
    Kills detection_lags 21, 23 (dtype None would give int64)."""
    out = detection_lags(
        np.array([10, 40]), np.array([14, 12, 41]), np.array([10, 11, 40]), margin=1
    )
    assert out.dtype == np.float64
    assert out.tolist() == [2.0, 1.0]


# --------------------------------------------------------------------------- NMI


def test_nmi_rejects_unequal_lengths_with_exact_message():
    """Kills normalized_mutual_information 4 (and), 8, 9, 10 (message)."""
    with pytest.raises(ValueError, match=f"^{re.escape(NMI_MSG)}$"):
        normalized_mutual_information(np.array([0, 1]), np.array([0, 1, 2]))


def test_nmi_rejects_empty_labelings_with_exact_message():
    """Kills normalized_mutual_information 4 (and lets empty through to a max() error), 8-10."""
    with pytest.raises(ValueError, match=f"^{re.escape(NMI_MSG)}$"):
        normalized_mutual_information(np.array([]), np.array([]))


def test_nmi_single_point_is_one():
    """One point, one cluster each: NMI 1 (not rejected).
    Kills normalized_mutual_information 7 (size == 1 rejected), 76-81 (both entropies 0)."""
    assert normalized_mutual_information(np.array([3]), np.array([7])) == 1.0


def test_nmi_both_one_cluster_is_one():
    """Both labelings constant (both entropies 0): 1.0.
    Kills normalized_mutual_information 77, 78, 79, 80 (fall through to 0.0), 81 (2.0)."""
    assert normalized_mutual_information(np.zeros(6), np.full(6, 4)) == 1.0


def test_nmi_one_cluster_against_two_is_zero():
    """Only one labeling constant: no shared information, NMI 0.
    Kills normalized_mutual_information 76 (or), 77 and 79 (!= flips which side may be 0)."""
    assert normalized_mutual_information(np.array([0, 0, 1, 1]), np.array([5, 5, 5, 5])) == 0.0
    assert normalized_mutual_information(np.array([5, 5, 5, 5]), np.array([0, 0, 1, 1])) == 0.0


def test_nmi_hand_value_refinement_is_two_thirds():
    """a = [0,0,1,1], b = [0,1,2,3]: H(a) = ln 2, H(b) = ln 4, MI = ln 2, so
    NMI = 2 ln2 / (ln2 + 2 ln2) = 2/3, in both argument orders.
    Kills normalized_mutual_information 60, 70 (p / log p), 88 (ha - hb > 0)."""
    a, b = np.array([0, 0, 1, 1]), np.array([0, 1, 2, 3])
    assert normalized_mutual_information(a, b) == pytest.approx(2.0 / 3.0, rel=1e-12)
    assert normalized_mutual_information(b, a) == pytest.approx(2.0 / 3.0, rel=1e-12)


def test_nmi_hand_value_skewed_partial_agreement():
    """a = [0,0,0,1], b = [0,0,1,1]: joint (1/2, 1/4; 0, 1/4). Hand entropies and MI."""
    a, b = np.array([0, 0, 0, 1]), np.array([0, 0, 1, 1])
    ha = -(0.75 * math.log(0.75) + 0.25 * math.log(0.25))
    hb = math.log(2.0)
    mi = 0.5 * math.log(0.5 / (0.75 * 0.5)) + 0.25 * math.log(0.25 / (0.75 * 0.5))
    mi += 0.25 * math.log(0.25 / (0.25 * 0.5))
    expected = 2.0 * mi / (ha + hb)
    assert normalized_mutual_information(a, b) == pytest.approx(expected, rel=1e-12)
    assert normalized_mutual_information(b, a) == pytest.approx(expected, rel=1e-12)


def test_nmi_identical_low_entropy_labelings_are_one():
    """Nine of one label, one of another: H = 0.325 nats, H(a) + H(b) < 1, NMI(a, a) = 1.
    Kills normalized_mutual_information 90 (ha + hb > 1)."""
    a = np.array([0] * 9 + [1])
    assert normalized_mutual_information(a, a) == pytest.approx(1.0, rel=1e-12)
    # relabelled copy: same partition
    assert normalized_mutual_information(a, 7 - 3 * a) == pytest.approx(1.0, rel=1e-12)


def test_nmi_matches_sklearn_on_random_labelings():
    """Independent reference: scikit-learn's arithmetic NMI (optional dependency).
    Kills normalized_mutual_information 60, 70, 76, 79, 88 again, on generic inputs."""
    sk = pytest.importorskip("sklearn.metrics")
    rng = np.random.default_rng(0)
    for n, ka, kb in [(30, 3, 4), (50, 2, 5), (12, 6, 2), (20, 1, 3), (40, 4, 4)]:
        a = rng.integers(0, ka, size=n)
        b = np.where(rng.random(n) < 0.6, a, rng.integers(0, kb, size=n))
        ref = sk.normalized_mutual_info_score(a, b, average_method="arithmetic")
        assert normalized_mutual_information(a, b) == pytest.approx(ref, rel=1e-9, abs=1e-12)


# --------------------------------------------------------------------------- covering


def test_covering_true_start_at_one_splits_off_a_length_one_segment():
    """true [1] on n=4: segments (0,1), (1,4) against the single found (0,4):
    (1 * 1/4 + 3 * 3/4) / 4 = 0.625.  Kills covering 5 (1 < s drops the start at 1)."""
    assert covering([1], [], 4) == pytest.approx(0.625, rel=1e-15)
    assert covering([1], [1], 4) == 1.0


def test_covering_starts_at_or_outside_the_ends_are_ignored():
    """Starts 0, n, negatives and beyond n add no boundary (pins what covering 6, 7 touch:
    both are equivalent, as 0 and n are in the boundary set anyway)."""
    assert covering([0, 4, -2, 9], [], 4) == 1.0
    assert covering([2], [0, 2, 4, 7], 4) == 1.0


def test_covering_disjoint_found_segments_score_zero():
    """true (0,5),(5,6),(6,10) vs found (0,4),(4,5),(5,10): best overlaps 4/5, 1/5, 4/5,
    covering (5*.8 + 1*.2 + 4*.8)/10 = 0.74.  Kills covering 25 (max(1, ...) would give the
    disjoint (4,5) a score 1/2 for (5,6), covering 0.77)."""
    assert covering([5, 6], [4, 5], 10) == pytest.approx(0.74, rel=1e-12)
