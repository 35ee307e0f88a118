"""The ground robot's platform descriptor (see :mod:`sa_envs.core.platform`)."""

from __future__ import annotations

from sa_envs.core.defaults import dynamics_preset, planner_presets
from sa_envs.core.explorer import GroundExplorer
from sa_envs.core.platform import Platform, goal_task
from sa_envs.core.state import GROUND_STATE_LAYOUT
from sa_envs.ugv.sim import CONTROL_HZ

#: The paper's identifier settings (its hyperparameter table) and the dynamics preset: the
#: surface acts through slip, so on the forward speed and the yaw rate.
UGV = Platform(
    name="ugv",
    state_layout=GROUND_STATE_LAYOUT,
    action_names=("v", "omega"),
    action_doc="commanded forward speed [m/s] and yaw rate [rad/s] (skid-steer mixing)",
    control_dt=1.0 / CONTROL_HZ,
    identifier={
        "paper": {"hazard_lambda": 60.0, "tau": 80.0, "min_support": 60},
        "dynamics": dynamics_preset(("vx", "wz"), hazard_lambda=60.0, tau=2.0, min_support=30),
    },
    planner=planner_presets(1500),
    models={
        "sa": "ground_sa",
        "pets": "ground_pets",
        "pe_y": "pe_y",
        "pe_rpy_vw": "pe_rpy_vw",
        "full": "full",
    },  # fmt: skip
    explorer=GroundExplorer,
    task=goal_task,
    episode_cap=200,
)
