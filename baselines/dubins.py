"""The Dubins / unicycle baseline: no learning, the kinematic model in the same MPPI.

``x' = x + v cos(yaw) dt``, ``y' = y + v sin(yaw) dt``, ``yaw' = yaw + omega dt``
(:class:`~sa_agents.pets.dynamics.DubinsDynamics`). It plans from the first step (there is
nothing to fit) and knows nothing about slopes or surfaces, which is what it is compared for:
how much do the learned models add over the commanded kinematics?
"""

from __future__ import annotations

import numpy as np
import torch

from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.costs import task_cost
from sa_agents.pets.dynamics import DubinsDynamics
from sa_envs.core.platform import platform_of


def control_dt(env) -> float:
    """Seconds per env step (the env's platform descriptor)."""
    return platform_of(env).control_dt


class DubinsAgent(SAPETSAgent):
    """SA-PETS's loop and planner with the unicycle in place of the learned ensemble.

    Training records transitions (for logging and a fair episode count) but fits nothing.
    Only for ``[v, omega]`` action spaces (ground robot, boat).
    """

    def __init__(self, env, config=None, **kw):
        super().__init__(env, config, **kw)
        if self.platform.action_names not in (("v", "omega"), ("thrust", "yaw")):
            raise ValueError(
                f"the Dubins baseline needs a [v, omega]-commanded env, not "
                f"{self.platform.name} {self.platform.action_names}"
            )
        self.kinematics = DubinsDynamics(control_dt(env), self.layout)

    def train_model(self) -> dict:
        """Nothing to fit (the same keys as a fit, so loggers need no special case)."""
        return {"train_loss": [float("nan")], "best_val_loss": float("nan"), "epochs": 0}

    def dynamics(self):
        return self.kinematics

    def act(self, state: np.ndarray, info: dict) -> np.ndarray:
        cost = task_cost(self.env, info, self.config.cost)
        return self.planner.plan(np.asarray(state, dtype=np.float64), self.kinematics, cost)

    def predict_next(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        s = torch.as_tensor(np.asarray(state, dtype=np.float32)).reshape(1, -1)
        a = torch.as_tensor(np.asarray(action, dtype=np.float32)).reshape(1, -1)
        return self.kinematics(s, a, 0)[0].double().numpy()
