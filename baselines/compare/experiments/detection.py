"""``sa-compare detect``: changepoint F1 (+-10 steps), median lag and NMI of situation ids
against the true latent, on the platform's exploratory stream."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from baselines.compare.experiments.common import DEFAULT_CONTEXT, Job, JobContext, row
from baselines.compare.presets import Preset
from baselines.compare.streams import ORACLE_MIN_STEPS, stream_oracle
from sa_agents.rollout import ExplorerPolicy, run_steps

#: detect's "methods": the paper's joint detector, the conditional (dynamics-only) one, the
#: "dynamics" identifier preset (conditional on the entries a condition acts on), the
#: "filter" preset (dynamics models + sticky-HMM filter, learned online) and its "oracle"
#: (the same entries fitted on info["latent"] of another stream, the same filter).
DETECTORS = ("joint", "conditional", "dynamics", "filter", "oracle")

METRICS = ("true_switches", "detections", "precision", "recall", "f1", "median_lag",
           "situations", "nmi")  # fmt: skip


def detect(job: Job, preset: Preset, ctx: JobContext = DEFAULT_CONTEXT) -> list[dict]:
    """Changepoint F1 (+-10 steps), median lag and NMI of situation ids vs the true latent.

    ``job.method``: one of :data:`DETECTORS` or an identifier preset of the env's platform
    (``sa_agents.situation.presets``: a user's kind as well); the stream is exploratory
    driving / flying (:mod:`sa_envs.exploration`), episodes reset on termination (a reset
    is not a hidden switch).
    """
    sc = detection_scores(job.env, job.method, preset.detect_steps, job.seed, preset)
    return [row(job, k, sc[k]) for k in METRICS]


def filter_featurizer(env_id: str):
    """The featurizer the "filter" preset's wrapper builds for ``env_id`` (the one the
    oracle's entries read; ``ValueError`` where the platform has no such preset)."""
    from sa_agents.wrappers import SituationObservationWrapper

    probe = SituationObservationWrapper(gym.make(env_id), preset="filter")
    try:
        return probe.featurizer
    finally:
        probe.close()


def _detector_env(
    env_id: str, detector: str, steps: int = 0, seed: int = 0, preset: Preset | None = None
) -> gym.Env:
    """The env wrapped with the identifier of one of :data:`DETECTORS`; the oracle's entries
    are fitted on the labels of a separate exploratory stream (env seeds from
    ``1000 seed + 700``), frozen."""
    from sa_agents.wrappers import SituationObservationWrapper

    if detector not in DETECTORS or detector in ("dynamics", "filter"):  # a platform preset
        return SituationObservationWrapper(gym.make(env_id), preset=detector)
    if detector == "oracle":
        steps = max(int(steps), ORACLE_MIN_STEPS)
        ident = stream_oracle(env_id, steps, 1000 * seed + 700, preset)
        feat = filter_featurizer(env_id)
        return SituationObservationWrapper(gym.make(env_id), identifier=ident, featurizer=feat)
    return SituationObservationWrapper(gym.make(env_id), preset="paper", detector=detector)


class _Detection(ExplorerPolicy):
    """The platform's explorer, scoring ``info["situation"]`` against ``info["latent"]``."""

    def __init__(self, env_id: str, rng: np.random.Generator):
        from sa_agents.situation.evaluation import DetectionLog
        from sa_envs.exploration import explorer_for

        super().__init__(explorer_for(env_id), rng)
        self.log = DetectionLog()

    def start_episode(self, train: bool) -> None:
        super().start_episode(train)
        self.log.reset()  # a reset is not a hidden switch

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        self.log.step(info["latent"], info["situation"])


def detection_scores(
    env_id: str, detector: str, steps: int, seed: int, preset: Preset | None = None
) -> dict:
    """One of :data:`DETECTORS` on ``steps`` steps of the platform's exploratory stream
    (episode ``e`` reset with ``1000 seed + e``, explorer RNG seeded ``seed``): the
    :class:`~sa_agents.situation.evaluation.DetectionLog` scores within 10 steps, and the
    number of situations the library grew (the oracle's: the conditions of its stream)."""
    env = _detector_env(env_id, detector, steps, seed, preset)
    policy = _Detection(env_id, np.random.default_rng(seed))
    try:
        run_steps(env, policy, steps, 1000 * seed)
    finally:
        env.close()
    return {**policy.log.scores(margin=10), "situations": env.identifier.n_situations}
