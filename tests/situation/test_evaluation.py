"""DetectionLog: stream scoring against the true latent, resets not counted as switches."""

from __future__ import annotations

import math

from sa_agents.situation.evaluation import DetectionLog


def _sit(sid: int, changepoint: bool = False, run_length: int = 1) -> dict:
    return {"id": sid, "changepoint": changepoint, "run_length": run_length}


def test_a_detection_located_at_the_switch_scores_perfectly():
    log = DetectionLog()
    for t in range(40):
        latent = 0 if t < 20 else 1
        # declared 3 steps late (t = 23) with a run that started at the switch (t = 20)
        log.step(latent, _sit(0 if t < 23 else 1, changepoint=t == 23, run_length=4))
    sc = log.scores(margin=2)
    assert (sc["true_switches"], sc["detections"]) == (1, 1)
    assert sc["precision"] == sc["recall"] == sc["f1"] == 1.0
    assert sc["median_lag"] == 3
    assert 0 < sc["nmi"] < 1  # the ids lag the truth by 3 steps


def test_a_reset_is_not_a_switch_and_a_miss_has_no_lag():
    log = DetectionLog()
    for latent in (0, 0, 0):
        log.step(latent, _sit(-1))
    log.reset()
    for latent in (1, 1, 2, 2):
        log.step(latent, _sit(-1))
    sc = log.scores()
    assert sc["true_switches"] == 1  # 1 -> 2 only; 0 -> 1 straddles the reset
    assert sc["recall"] == 0 and sc["median_lag"] is None
    assert sc["nmi"] == 0.0  # no situation id was ever given
    assert not math.isnan(sc["f1"])
