"""Agents that learn online, unsupervised, which situation they are in.

``sa_agents.situation`` holds the core (multivariate BOCD on a Normal-Wishart model, the
situation library, the symbol, and :class:`SituationTracker`, the per-step logic every
consumer shares). :class:`SituationObservationWrapper` gives any single env's agent the
symbol; :class:`SituationVecEnvWrapper` gives it to SB3 agents trained on a vector env, with
one library for all sub-envs (the way to train SB3 agents with the symbol), and
:class:`SituationVectorWrapper` the same for Gymnasium's vector envs (``gym.make_vec``:
CleanRL, skrl, RLlib and any other client).
:mod:`sa_agents.rollout` is the one episode loop.
"""

from typing import Any

from sa_agents.situation.tracker import SituationTracker
from sa_agents.wrappers import SituationObservationWrapper, make_situation_env

__all__ = [
    "SituationObservationWrapper",
    "SituationTracker",
    "SituationVecEnvWrapper",
    "SituationVectorWrapper",
    "make_situation_env",
]


def __getattr__(name: str) -> Any:
    """The vector-env wrappers on first use (they import stable-baselines3)."""
    if name == "SituationVecEnvWrapper":
        from sa_agents.vec_wrapper import SituationVecEnvWrapper

        return SituationVecEnvWrapper
    if name == "SituationVectorWrapper":
        from sa_agents.gym_vector import SituationVectorWrapper

        return SituationVectorWrapper
    raise AttributeError(f"module 'sa_agents' has no attribute {name!r}")
