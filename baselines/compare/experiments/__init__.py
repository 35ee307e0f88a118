"""The experiments of ``sa-compare``: one job function per subcommand, one call per job.

A job is ``(experiment, method, env, seed)`` (:class:`~.common.Job`); it builds everything
it needs, runs, and returns plain rows. Tables and figures are made from those rows
afterwards (:mod:`baselines.compare.report`), never inside a job, so an interrupted
comparison resumes from the jobs already written. One module per experiment
(:mod:`.navigation`: navigate and curves; :mod:`.quadrotor`; :mod:`.prediction`;
:mod:`.detection`); the data they train on comes from :mod:`baselines.compare.streams`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sa_envs  # noqa: F401  (registers the IDs)
from baselines.compare.experiments.common import (
    DEFAULT_CONTEXT,
    PAIR_SEED,
    QUAD_EVAL_SEED,
    Job,
    JobContext,
)
from baselines.compare.experiments.detection import DETECTORS, detect, detection_scores
from baselines.compare.experiments.navigation import curves, navigate
from baselines.compare.experiments.prediction import predict
from baselines.compare.experiments.quadrotor import quadx
from baselines.compare.presets import Preset

__all__ = [
    "DEFAULT_CONTEXT", "DETECTORS", "EXPERIMENTS", "PAIR_SEED", "QUAD_EVAL_SEED", "Experiment",
    "Job", "JobContext", "curves", "detect", "detection_scores", "navigate", "predict", "quadx",
]  # fmt: skip


@dataclass(frozen=True)
class Experiment:
    """A subcommand: its job function, defaults, and the metrics its table shows."""

    name: str
    run: Callable[[Job, Preset, JobContext], list[dict]]
    envs: tuple[str, ...]
    methods: tuple[str, ...]
    metrics: tuple[str, ...]
    help: str


EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment(
            "navigate", navigate,
            tuple(f"sa_envs/UGV-Terrain-D{i}-v0" for i in range(1, 5)),
            ("SA-PETS", "PETS", "Dubins"),
            ("success_rate", "position_jerk", "orientation_vibration", "orientation_jerk",
             "control_inconsistency", "time_to_goal_s", "plan_ms"),
            "goal reaching over seeded start/goal pairs on the difficulty worlds",
        ),
        Experiment(
            "curves", curves, ("sa_envs/UGV-InspectionWorld-v0",), ("SA-PETS", "PETS"),
            ("waypoints", "episode_time_s", "situations"),
            "learning curves in the Inspection World (waypoints, time to each)",
        ),
        Experiment(
            "quadx", quadx, ("sa_envs/QuadX-GatesWind-E3-v0",), ("SA-PETS", "PETS"),
            ("reward", "gates_reached", "success_rate", "episode_steps", "situations"),
            "quadrotor gates task reward after a fixed transition budget",
        ),
        Experiment(
            "predict", predict,
            ("sa_envs/QuadX-GatesWind-E3-v0", "sa_envs/UGV-Terrain-D4-v0"),
            ("SA-PETS", "PETS"),
            ("nll", "mse", "mse_normalized", "situations", "test_nmi"),
            "held-out one-step NLL / MSE on switching data",
        ),
        Experiment(
            "detect", detect,
            ("sa_envs/UGV-Terrain-D4-v0", "sa_envs/QuadX-GatesWind-E3-v0",
             "sa_envs/ASV-LakeWaves-v0"),
            DETECTORS,
            ("true_switches", "detections", "precision", "recall", "f1", "median_lag",
             "situations", "nmi"),
            "situation detection against info['latent'] (F1, lag, NMI)",
        ),
    )
}  # fmt: skip
