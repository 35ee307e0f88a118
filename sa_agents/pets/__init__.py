"""SA-PETS: situation-conditioned ensembles, datasets, the MPPI planner and the agent.

One re-export per line (``name as name``) so that modules can add theirs without merging.
"""

from sa_agents.pets.agent import AgentConfig as AgentConfig
from sa_agents.pets.agent import SAPETSAgent as SAPETSAgent
from sa_agents.pets.buffer import TransitionDataset as TransitionDataset
from sa_agents.pets.buffer import annotate_situations as annotate_situations
from sa_agents.pets.buffer import collect as collect
from sa_agents.pets.buffer import read_dataset as read_dataset
from sa_agents.pets.buffer import write_dataset as write_dataset
from sa_agents.pets.cost_config import CostConfig as CostConfig
from sa_agents.pets.costs import GatesCost as GatesCost
from sa_agents.pets.costs import GoalCost as GoalCost
from sa_agents.pets.costs import task_cost as task_cost
from sa_agents.pets.dynamics import DubinsDynamics as DubinsDynamics
from sa_agents.pets.dynamics import EnsembleDynamics as EnsembleDynamics
from sa_agents.pets.ensemble import BatchedLinear as BatchedLinear
from sa_agents.pets.ensemble import ProbabilisticEnsemble as ProbabilisticEnsemble
from sa_agents.pets.model import DynamicsModel as DynamicsModel
from sa_agents.pets.mppi import MPPI as MPPI
from sa_agents.pets.mppi import MPPIConfig as MPPIConfig
from sa_agents.pets.spec import ModelSpec as ModelSpec
from sa_agents.pets.spec import TrainSettings as TrainSettings
from sa_agents.pets.trainer import AuxLoss as AuxLoss
from sa_agents.pets.trainer import EnsembleTrainer as EnsembleTrainer
from sa_agents.pets.trainer import gaussian_nll as gaussian_nll
from sa_agents.pets.trainer import situation_weights as situation_weights
