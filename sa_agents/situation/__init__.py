"""The online situation core: changepoint detection, situation library, symbol."""

from sa_agents.situation.base import Identifier, SituationStep
from sa_agents.situation.bocd import BOCDStep, MultivariateBOCD, RegressionBOCD
from sa_agents.situation.config import FilterConfig, IdentifierConfig, PaperConfig
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.features import TransitionFeaturizer
from sa_agents.situation.identifier import SituationIdentifier
from sa_agents.situation.library import Situation, SituationLibrary
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.registry import (
    identifier_kinds,
    load_identifier,
    make_identifier,
    register_identifier,
)
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.regressor_features import RegressorFeaturizer
from sa_agents.situation.stats import shrunk_covariance
from sa_agents.situation.stream import StreamPass, feed_stream
from sa_agents.situation.symbol import SymbolEncoder

__all__ = [
    "BOCDStep",
    "DynamicsIdentifier",
    "FilterConfig",
    "Identifier",
    "IdentifierConfig",
    "PaperConfig",
    "MatrixNormalInverseWishart",
    "MultivariateBOCD",
    "NormalWishart",
    "RegressionBOCD",
    "RegressorFeaturizer",
    "Situation",
    "SituationIdentifier",
    "SituationLibrary",
    "SituationStep",
    "StreamPass",
    "SymbolEncoder",
    "TransitionFeaturizer",
    "feed_stream",
    "identifier_kinds",
    "load_identifier",
    "make_identifier",
    "register_identifier",
    "shrunk_covariance",
]
