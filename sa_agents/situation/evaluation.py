"""Score an identifier on a live stream against the true hidden condition (``info["latent"]``).

:class:`DetectionLog` is fed, step by step, the true latent and the wrapper's
``info["situation"]``; episode resets are marked (a reset is not a hidden switch). It then
gives changepoint precision / recall / F1 within a margin, the median detection lag and the
NMI of situation ids against the truth (:mod:`sa_agents.situation.metrics`). The examples and
``sa-compare detect`` share it, so they score the same way.
"""

from __future__ import annotations

import numpy as np

from sa_agents.situation.metrics import (
    changepoint_f1,
    detection_lags,
    normalized_mutual_information,
)


class DetectionLog:
    """What happened on a stream: true switches, declared / located changes, ids, latents."""

    def __init__(self) -> None:
        self.t = 0
        self.prev: int | None = None
        self.latents: list[int] = []
        self.ids: list[int] = []
        self.true_cps: list[int] = []
        self.located: list[int] = []
        self.declared: list[int] = []

    def step(self, latent: int, situation: dict) -> None:
        """One env step: the true latent and the wrapper's ``info["situation"]``."""
        latent = int(latent)
        if self.prev is not None and latent != self.prev:
            self.true_cps.append(self.t)
        if situation["changepoint"]:
            # the new run started run_length - 1 steps ago (changepoint_at counts from the
            # episode start, so convert through the run length to a stream index)
            self.located.append(self.t - (int(situation["run_length"]) - 1))
            self.declared.append(self.t)
        self.latents.append(latent)
        self.ids.append(int(situation["id"]))
        self.prev = latent
        self.t += 1

    def reset(self) -> None:
        """An episode boundary: the next latent is not compared with the last one."""
        self.prev = None

    def scores(self, margin: int = 10) -> dict:
        """``true_switches, detections, precision, recall, f1, median_lag`` (None if no
        change was caught) and ``nmi`` (over steps with a situation id, 0 if none)."""
        true_cps, located = np.array(self.true_cps), np.array(self.located)
        f1 = changepoint_f1(true_cps, located, margin=margin)
        lags = detection_lags(true_cps, np.array(self.declared), located, margin=margin)
        ids, lat = np.array(self.ids), np.array(self.latents)
        known = ids >= 0
        nmi = normalized_mutual_information(lat[known], ids[known]) if known.any() else 0.0
        return {
            "true_switches": len(self.true_cps),
            "detections": len(self.located),
            "precision": f1["precision"],
            "recall": f1["recall"],
            "f1": f1["f1"],
            "median_lag": float(np.nanmedian(lags)) if np.isfinite(lags).any() else None,
            "nmi": float(nmi),
        }
