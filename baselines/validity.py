"""Does a hidden condition change what the robot feels? A segment-level permutation test.

Per-step features of a stream are cut into *segments*: maximal runs of one condition inside
one episode (a segment is the unit that can be exchanged under the null hypothesis, since
steps inside it are correlated). Each segment is summarised by the mean and the standard
deviation of every feature, so a condition that changes the spread of the motion (waves on a
boat) counts as much as one that shifts its mean (a slope, a headwind). Each summary column
is rank-transformed, and its share of variance explained by the condition labels is computed
(one-way ANOVA R^2 on ranks, the Kruskal-Wallis statistic up to scale). The test statistic is
the largest share over columns: "at least one thing the robot feels differs". Its null
distribution comes from shuffling the condition labels over segments, which accounts for
looking at many columns at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PermutationResult:
    """``p_value`` (add-one: never 0), the observed statistic, and which summary column
    carries it (``column`` indexes ``[means..., stds...]`` of the features)."""

    p_value: float
    statistic: float
    column: int
    segments: int
    permutations: int


def segment_ids(labels: np.ndarray, episodes: np.ndarray | None = None) -> np.ndarray:
    """Segment index of each step: a new segment starts where the label or episode changes."""
    labels = np.asarray(labels)
    if labels.ndim != 1 or len(labels) == 0:
        raise ValueError(f"labels must be a non-empty 1-D array, got shape {labels.shape}")
    new = np.ones(len(labels), dtype=bool)
    new[1:] = labels[1:] != labels[:-1]
    if episodes is not None:
        episodes = np.asarray(episodes)
        if episodes.shape != labels.shape:
            raise ValueError(f"episodes {episodes.shape} and labels {labels.shape} differ")
        new[1:] |= episodes[1:] != episodes[:-1]
    return np.cumsum(new) - 1


def segment_summaries(
    features: np.ndarray, labels: np.ndarray, episodes: np.ndarray | None = None, min_len: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """(summaries (S, 2F): per-segment mean and std of each feature, labels (S,)) for the
    segments of at least ``min_len`` steps."""
    features = np.asarray(features, dtype=np.float64)
    if features.ndim != 2 or features.shape[0] != len(labels):
        raise ValueError(
            f"features must be (T, F) with T = {len(labels)} steps, got {features.shape}"
        )
    if not np.all(np.isfinite(features)):
        raise ValueError("features have non-finite entries")
    seg = segment_ids(labels, episodes)
    rows, seg_labels = [], []
    for s in range(int(seg[-1]) + 1):
        idx = np.flatnonzero(seg == s)
        if len(idx) >= min_len:
            f = features[idx]
            rows.append(np.concatenate([f.mean(axis=0), f.std(axis=0)]))
            seg_labels.append(np.asarray(labels)[idx[0]])
    if not rows:
        return np.zeros((0, 2 * features.shape[1])), np.zeros(0)
    return np.array(rows), np.array(seg_labels)


def _ranks(x: np.ndarray) -> np.ndarray:
    """Column-wise ranks (ties broken by order; continuous data has none to speak of)."""
    return np.argsort(np.argsort(x, axis=0, kind="stable"), axis=0).astype(np.float64)


def _explained_share(ranked: np.ndarray, codes: np.ndarray, n_classes: int) -> np.ndarray:
    """Per column: between-class sum of squares / total sum of squares."""
    centred = ranked - ranked.mean(axis=0)
    total = np.sum(centred**2, axis=0)
    counts = np.bincount(codes, minlength=n_classes).astype(np.float64)
    sums = np.zeros((n_classes, ranked.shape[1]))
    np.add.at(sums, codes, centred)
    between = np.sum(sums[counts > 0] ** 2 / counts[counts > 0, None], axis=0)
    return np.where(total > 0, between / np.maximum(total, 1e-300), 0.0)


def permutation_test(
    features: np.ndarray,
    labels: np.ndarray,
    episodes: np.ndarray | None = None,
    permutations: int = 999,
    min_len: int = 5,
    seed: int = 0,
) -> PermutationResult:
    """Segment-level permutation test of "the condition does not change these features"."""
    if permutations < 1:
        raise ValueError(f"permutations must be >= 1, got {permutations}")
    summaries, seg_labels = segment_summaries(features, labels, episodes, min_len)
    _, codes = np.unique(seg_labels, return_inverse=True)
    k = int(codes.max()) + 1 if len(codes) else 0
    if k < 2:
        raise ValueError(
            f"need segments of at least two conditions (of >= {min_len} steps); got {k}"
        )
    ranked = _ranks(summaries)
    observed = _explained_share(ranked, codes, k)
    stat = float(observed.max())
    rng = np.random.default_rng(seed)
    null = np.array(
        [_explained_share(ranked, rng.permutation(codes), k).max() for _ in range(permutations)]
    )
    p = (1.0 + np.sum(null >= stat - 1e-12)) / (1.0 + permutations)
    return PermutationResult(float(p), stat, int(observed.argmax()), len(codes), permutations)
