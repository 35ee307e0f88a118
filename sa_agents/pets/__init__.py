"""SA-PETS: situation-conditioned probabilistic ensembles, datasets, and (elsewhere) MPPI.

One re-export per line (``name as name``) so that modules can add theirs without merging.
"""

from sa_agents.pets.buffer import TransitionDataset as TransitionDataset
from sa_agents.pets.buffer import annotate_situations as annotate_situations
from sa_agents.pets.buffer import collect as collect
from sa_agents.pets.buffer import read_dataset as read_dataset
from sa_agents.pets.buffer import write_dataset as write_dataset
from sa_agents.pets.ensemble import BatchedLinear as BatchedLinear
from sa_agents.pets.ensemble import ProbabilisticEnsemble as ProbabilisticEnsemble
from sa_agents.pets.ensemble import gaussian_nll as gaussian_nll
from sa_agents.pets.model import DynamicsModel as DynamicsModel
from sa_agents.pets.model import ModelSpec as ModelSpec
from sa_agents.pets.model import situation_weights as situation_weights
