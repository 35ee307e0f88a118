"""The boat's platform descriptor (see :mod:`sa_envs.core.platform`)."""

from __future__ import annotations

from sa_envs.asv.simulator import ASVSimulator
from sa_envs.core.defaults import GROUND_MODELS, dynamics_preset, planner_presets
from sa_envs.core.explorer import GroundExplorer
from sa_envs.core.platform import Platform, goal_task
from sa_envs.core.state import GROUND_STATE_LAYOUT

#: The paper has no boat; its identifier settings are the constructor defaults (lambda 60,
#: tau 80, support 60), as before. Dynamics preset: the sea state moves the hull in heave,
#: roll and pitch (it changes their spread, not their mean); switches every 50-150 steps.
ASV = Platform(
    name="asv",
    state_layout=GROUND_STATE_LAYOUT,
    action_names=("thrust", "yaw"),
    action_doc="normalised forward thrust and differential (yaw) thrust, each in [-1, 1]",
    control_dt=0.1,
    identifier={
        "paper": {"hazard_lambda": 60.0, "tau": 80.0, "min_support": 60},
        "dynamics": dynamics_preset(
            ("vz", "wx", "wy"), hazard_lambda=100.0, tau=2.0, min_support=30
        ),  # fmt: skip
        "filter": {
            "kind": "filter",
            "hazard_lambda": 100.0,
            "n_situations": 3,
            "merge_below": 2.0,
            "confirm": 10,
        },  # fmt: skip
    },
    planner=planner_presets(1500),
    models=GROUND_MODELS,
    explorer=GroundExplorer,
    task=goal_task,
    episode_cap=200,
    simulator=ASVSimulator,
)
