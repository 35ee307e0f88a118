"""The ground robot's platform descriptor (see :mod:`sa_envs.core.platform`)."""

from __future__ import annotations

from sa_envs.core.defaults import GROUND_MODELS, planner_presets
from sa_envs.core.explorer import GroundExplorer
from sa_envs.core.platform import Platform, goal_task
from sa_envs.core.state import UGV_STATE_LAYOUT
from sa_envs.ugv.regressors import SKID_STEER_EFFORT
from sa_envs.ugv.sim import CONTROL_HZ
from sa_envs.ugv.simulator import UGVSimulator

#: The ground robot (identifier presets: :mod:`sa_agents.situation.presets`).
UGV = Platform(
    name="ugv",
    state_layout=UGV_STATE_LAYOUT,
    action_names=("v", "omega"),
    action_doc="commanded forward speed [m/s] and yaw rate [rad/s] (skid-steer mixing)",
    control_dt=1.0 / CONTROL_HZ,
    planner=planner_presets(1500),
    models=GROUND_MODELS,
    explorer=GroundExplorer,
    task=goal_task,
    episode_cap=200,
    regressors=SKID_STEER_EFFORT,
    simulator=UGVSimulator,
)
