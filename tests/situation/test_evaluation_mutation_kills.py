"""DetectionLog.scores: the default margin is 10 steps."""

from __future__ import annotations

import math

import pytest

from sa_agents.situation.evaluation import DetectionLog


def _log_with_detection_at(distance: int) -> DetectionLog:
    """A switch at t = 20 and one change declared (and located, run_length 1) at 20 + distance."""
    log = DetectionLog()
    for t in range(50):
        cp = t == 20 + distance
        log.step(0 if t < 20 else 1, {"id": 0, "changepoint": cp, "run_length": 1})
    return log


def test_default_margin_counts_a_detection_exactly_10_steps_from_the_switch():
    """The lower side of the default margin: 10 steps is inside it (pins it is not below 10)."""
    sc = _log_with_detection_at(10).scores()
    assert (sc["true_switches"], sc["detections"]) == (1, 1)
    assert sc["precision"] == sc["recall"] == sc["f1"] == 1.0
    assert sc["median_lag"] == 10


def test_default_margin_rejects_a_detection_11_steps_from_the_switch():
    """Kills xǁDetectionLogǁscores__mutmut_1: 11 steps away is outside the default margin."""
    log = _log_with_detection_at(11)
    sc = log.scores()
    assert (sc["true_switches"], sc["detections"]) == (1, 1)
    assert sc["precision"] == sc["recall"] == sc["f1"] == 0.0
    assert sc["median_lag"] is None
    assert log.scores(margin=11)["f1"] == pytest.approx(1.0)  # the same log, a wider margin
    assert not math.isnan(sc["f1"])
