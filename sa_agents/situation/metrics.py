"""Detection quality against ground truth: changepoint F1 within a margin, lag, id agreement."""

from __future__ import annotations

import numpy as np


def changepoint_f1(true_cps: np.ndarray, detected: np.ndarray, margin: int) -> dict[str, float]:
    """Precision, recall and F1 where a detection matches a true change within ``margin``
    steps, each true change and each detection matched at most once.

    The matching is a maximum one (the most true positives any one-to-one pairing within the
    margin allows): detections in time order, each taking the earliest unmatched true change
    within its margin. With windows of equal width this greedy rule is optimal (the earliest
    change is the one whose window ends first). Matching each detection to its *nearest*
    change is not: true ``[10, 13]``, detected ``[12, 14]``, margin 3 pairs 12 with 13 and
    leaves 14 unmatched, where 12-10 and 14-13 match both.
    """
    if margin < 0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    true_cps = sorted(int(c) for c in true_cps)
    detected = sorted(int(c) for c in detected)
    used = [False] * len(true_cps)
    tp, first = 0, 0  # first: no true change before it can match a later detection
    for c in detected:
        while first < len(true_cps) and true_cps[first] < c - margin:
            first += 1
        for i in range(first, len(true_cps)):
            if true_cps[i] > c + margin:
                break
            if not used[i]:
                used[i] = True
                tp += 1
                break
    precision = tp / len(detected) if detected else (1.0 if not true_cps else 0.0)
    recall = tp / len(true_cps) if true_cps else 1.0
    f1 = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return {"precision": precision, "recall": recall, "f1": f1, "tp": float(tp)}


def detection_lags(
    true_cps: np.ndarray, declared_at: np.ndarray, located_at: np.ndarray, margin: int
) -> np.ndarray:
    """For each true change, steps from its start until a detection located within ``margin``
    was declared (NaN when missed)."""
    lags = []
    for t in true_cps:
        hits = [
            d
            for d, loc in zip(declared_at, located_at, strict=True)
            if abs(loc - t) <= margin and d >= t
        ]
        lags.append(min(hits) - t if hits else np.nan)
    return np.array(lags, dtype=float)


def normalized_mutual_information(a: np.ndarray, b: np.ndarray) -> float:
    """NMI (arithmetic normalisation) between two labelings of the same points."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.size == 0:
        raise ValueError("labelings must be non-empty and of equal length")
    _, ai = np.unique(a, return_inverse=True)
    _, bi = np.unique(b, return_inverse=True)
    joint = np.zeros((ai.max() + 1, bi.max() + 1))
    np.add.at(joint, (ai, bi), 1.0)
    joint /= joint.sum()
    pa, pb = joint.sum(axis=1), joint.sum(axis=0)
    nz = joint > 0
    mi = float(np.sum(joint[nz] * np.log(joint[nz] / np.outer(pa, pb)[nz])))
    ha = -float(np.sum(pa[pa > 0] * np.log(pa[pa > 0])))
    hb = -float(np.sum(pb[pb > 0] * np.log(pb[pb > 0])))
    if ha == 0.0 and hb == 0.0:
        return 1.0
    return 2.0 * mi / (ha + hb) if ha + hb > 0 else 0.0


def covering(true_starts: list[int], found_starts: list[int], n: int) -> float:
    """Segmentation covering (Arbelaez et al. 2011; the TCPDBench metric): the length-weighted
    mean, over true segments, of the best Jaccard overlap with a found segment. 1 is perfect."""

    def segments(starts):
        b = sorted({0, *[int(s) for s in starts if 0 < s < n], n})
        return [(b[i], b[i + 1]) for i in range(len(b) - 1)]

    found = segments(found_starts)
    total = 0.0
    for a0, a1 in segments(true_starts):
        best = 0.0
        for b0, b1 in found:
            inter = max(0, min(a1, b1) - max(a0, b0))
            if inter:
                best = max(best, inter / (max(a1, b1) - min(a0, b0)))
        total += (a1 - a0) * best
    return total / n
