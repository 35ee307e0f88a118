"""Agents that learn online, unsupervised, which situation they are in.

``sa_agents.situation`` holds the core (multivariate BOCD on a Normal-Wishart model, the
situation library, the symbol); :class:`SituationObservationWrapper` gives any agent the symbol.
"""

from sa_agents.wrappers import SituationObservationWrapper, make_situation_env

__all__ = ["SituationObservationWrapper", "make_situation_env"]
