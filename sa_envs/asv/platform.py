"""The boat's platform descriptor (see :mod:`sa_envs.core.platform`)."""

from __future__ import annotations

from sa_envs.asv.simulator import ASVSimulator
from sa_envs.core.defaults import GROUND_MODELS, planner_presets
from sa_envs.core.explorer import GroundExplorer
from sa_envs.core.platform import Platform, goal_task
from sa_envs.core.state import GROUND_STATE_LAYOUT

#: The boat (identifier presets: :mod:`sa_agents.situation.presets`).
ASV = Platform(
    name="asv",
    state_layout=GROUND_STATE_LAYOUT,
    action_names=("thrust", "yaw"),
    action_doc="normalised forward thrust and differential (yaw) thrust, each in [-1, 1]",
    control_dt=0.1,
    planner=planner_presets(1500),
    models=GROUND_MODELS,
    explorer=GroundExplorer,
    task=goal_task,
    episode_cap=200,
    simulator=ASVSimulator,
)
