"""The online situation core: changepoint detection, situation library, symbol."""

from sa_agents.situation.bocd import BOCDStep, MultivariateBOCD, RegressionBOCD
from sa_agents.situation.features import TransitionFeaturizer
from sa_agents.situation.identifier import SituationIdentifier, SituationStep
from sa_agents.situation.library import Situation, SituationLibrary
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.regressor_features import RegressorFeaturizer, featurizer_for
from sa_agents.situation.stats import shrunk_covariance
from sa_agents.situation.stream import StreamPass, feed_stream
from sa_agents.situation.symbol import SymbolEncoder

__all__ = [
    "BOCDStep",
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
    "featurizer_for",
    "feed_stream",
    "shrunk_covariance",
]
