"""The ground robot's platform descriptor (see :mod:`sa_envs.core.platform`)."""

from __future__ import annotations

from sa_envs.core.defaults import GROUND_MODELS, dynamics_preset, planner_presets
from sa_envs.core.explorer import GroundExplorer
from sa_envs.core.platform import Platform, goal_task
from sa_envs.core.state import GROUND_STATE_LAYOUT, UGV_STATE_LAYOUT
from sa_envs.ugv.regressors import SKID_STEER_EFFORT
from sa_envs.ugv.sim import CONTROL_HZ
from sa_envs.ugv.simulator import UGVSimulator

#: The paper's identifier settings (its hyperparameter table) on the paper's 26-D situation
#: vector (``state_entries``: the 12 pose and velocity entries, without the motor readings)
#: and the dynamics preset: the surface acts through slip and the motors' effort, so on the
#: forward speed, the yaw rate and the two sides' torques. The filter preset's situation
#: models are inverse dynamics: the two sides' efforts given the motion they produced
#: (:mod:`sa_envs.ugv.regressors`), the conditional the surface shows in most. A surface
#: changes the slopes of that model (its resistances), not only a bias, so the regimes keep
#: their own slopes; five of them, one per surface class. Chosen on tuning seed 9 only (D1:
#: NMI 0.24 with tied slopes and 3 regimes, 0.35 with these; D4 0.03-0.05 either way).
UGV = Platform(
    name="ugv",
    state_layout=UGV_STATE_LAYOUT,
    action_names=("v", "omega"),
    action_doc="commanded forward speed [m/s] and yaw rate [rad/s] (skid-steer mixing)",
    control_dt=1.0 / CONTROL_HZ,
    identifier={
        "paper": {
            "hazard_lambda": 60.0,
            "tau": 80.0,
            "min_support": 60,
            "state_entries": GROUND_STATE_LAYOUT.names,
        },
        "filter": {
            "kind": "filter",
            "targets": ("torque_left", "torque_right"),
            "inputs": "regressors",
            "hazard_lambda": 60.0,
            "n_situations": 5,
            "tied_slopes": False,
        },  # fmt: skip
        "dynamics": dynamics_preset(
            ("vx", "wz", "torque_left", "torque_right"),
            hazard_lambda=60.0,
            tau=2.0,
            min_support=30,
        ),
    },
    planner=planner_presets(1500),
    models=GROUND_MODELS,
    explorer=GroundExplorer,
    task=goal_task,
    episode_cap=200,
    regressors=SKID_STEER_EFFORT,
    simulator=UGVSimulator,
)
