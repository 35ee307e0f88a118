"""The segment-level permutation test of baselines.validity."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.validity import permutation_test, segment_ids, segment_summaries


def test_segments_break_at_label_and_episode_changes():
    labels = np.array([0, 0, 1, 1, 1, 0, 0, 0])
    episodes = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    assert segment_ids(labels, episodes).tolist() == [0, 0, 1, 1, 2, 3, 3, 3]


def test_summaries_are_segment_mean_and_std():
    f = np.array([[1.0], [3.0], [10.0], [10.0], [10.0]])
    s, lab = segment_summaries(f, np.array([0, 0, 1, 1, 1]), min_len=2)
    np.testing.assert_allclose(s, [[2.0, 1.0], [10.0, 0.0]])
    assert lab.tolist() == [0, 1]


def _stream(shift: float, spread: float, rng: np.random.Generator, segments: int = 24):
    """Alternating conditions in 30-step segments; condition 1 shifts feature 1's mean by
    ``shift`` and scales feature 2's spread by ``spread``."""
    feats, labels = [], []
    for k in range(segments):
        c = k % 2
        f = rng.normal(size=(30, 3))
        f[:, 1] += shift * c
        f[:, 2] *= spread if c else 1.0
        feats.append(f)
        labels += [c] * 30
    return np.concatenate(feats), np.array(labels)


def test_a_mean_shift_is_found_at_the_smallest_p():
    f, lab = _stream(1.0, 1.0, np.random.default_rng(0))
    res = permutation_test(f, lab, permutations=199)
    assert res.p_value == pytest.approx(1 / 200)
    assert res.column == 1  # the mean of feature 1
    # ranks separate the classes completely: ranks 0-11 against 12-23, so between-class SS
    # 2 * 12 * 6^2 = 864 over total SS sum((r - 11.5)^2) = 1150
    assert res.statistic == pytest.approx(864 / 1150)


def test_a_spread_change_is_found_too():
    f, lab = _stream(0.0, 3.0, np.random.default_rng(1))
    res = permutation_test(f, lab, permutations=199)
    assert res.p_value == pytest.approx(1 / 200)
    assert res.column == 3 + 2  # the std of feature 2


def test_no_effect_gives_uniform_p_values():
    rng = np.random.default_rng(2)
    ps = [permutation_test(*_stream(0.0, 1.0, rng), permutations=99, seed=s).p_value
          for s in range(40)]  # fmt: skip
    assert np.mean(np.array(ps) < 0.05) <= 0.15  # size ~5 %, 40 draws
    assert 0.35 < np.mean(ps) < 0.65


def test_bad_input_is_rejected():
    f, lab = _stream(0.0, 1.0, np.random.default_rng(3))
    with pytest.raises(ValueError, match="two conditions"):
        permutation_test(f, np.zeros_like(lab))
    with pytest.raises(ValueError, match="non-finite"):
        permutation_test(np.full_like(f, np.nan), lab)
    with pytest.raises(ValueError, match=r"\(T, F\)"):
        permutation_test(f[:10], lab)
