"""Offline MAP segmentation and the online criterion on series shaped like real logs."""

import numpy as np
import pytest
from segment_series import evaluate  # benchmarks/ (on pytest's pythonpath)

from sa_agents.situation.metrics import changepoint_f1, covering
from sa_agents.situation.run_length import _drop_short


def test_covering_matches_a_hand_computed_value():
    # truth [0,50) [50,100); found [0,40) [40,100): 50/100 * 40/50 + 50/100 * 50/60
    assert covering([50], [40], 100) == pytest.approx(0.5 * 0.8 + 0.5 * 50 / 60)
    assert covering([50], [50], 100) == 1.0
    assert covering([], [], 10) == 1.0


def test_drop_short_merges_spikes_and_keeps_real_segments():
    assert _drop_short([10, 11, 40], 100, 3) == [40]  # a one-point spike at 10
    assert _drop_short([1, 40], 100, 3) == [40]  # a short first segment
    assert _drop_short([10, 40], 100, 3) == [10, 40]


@pytest.mark.parametrize("seed", [0, 1])
def test_levels_with_spikes_and_gaps(seed):
    rows = {r["method"]: r for r in evaluate("levels", seed)}
    assert rows["segment"]["f1"] >= 0.7 and rows["segment"]["covering"] >= 0.8
    assert rows["online"]["f1"] >= rows["map-drop"]["f1"]
    assert rows["online"]["covering"] >= rows["map-drop"]["covering"]


def test_nile_shaped_record():
    rows = {r["method"]: r for r in evaluate("nile", 0)}
    assert rows["segment"]["f1"] == 1.0 and rows["online"]["f1"] == 1.0


def test_f1_helper_on_the_changepoint_lists():
    f = changepoint_f1(np.array([10, 50]), np.array([12, 80]), margin=5)
    assert (f["precision"], f["recall"]) == (0.5, 0.5)
