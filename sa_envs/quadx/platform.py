"""The quadrotor's platform descriptor (see :mod:`sa_envs.core.platform`)."""

from __future__ import annotations

import numpy as np

from sa_envs.core.defaults import planner_presets
from sa_envs.core.platform import GatesTarget, Platform
from sa_envs.core.state import QUADX_STATE_LAYOUT
from sa_envs.quadx.explorer import HOVER_THRUST, QuadExplorer
from sa_envs.quadx.simulator import QuadXSimulator


def gates_task(env, info: dict) -> GatesTarget:
    """The remaining gates of PyFlyt's gates task, in order; ``ValueError`` if none is left."""
    gates = np.asarray(env.targets, dtype=np.float64).reshape(-1, 3)
    if len(gates) == 0:
        raise ValueError("the gates env has no remaining gates (call reset first)")
    frames, passed, passed_frames = None, None, None
    bodies, world = getattr(env, "gates", None), getattr(env, "env", None)
    if bodies and world is not None and len(bodies) == len(gates):
        frames = _poses(world, bodies)[1]
        # PyFlyt loads the gates one after another: the passed ones have the ids before
        n_passed = int(getattr(env, "num_targets", len(gates))) - len(bodies)
        if n_passed > 0:
            passed, passed_frames = _poses(world, range(bodies[0] - n_passed, bodies[0]))
    return GatesTarget(gates, float(env.goal_reach_distance), frames, passed, passed_frames)


def _poses(world, bodies) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``[n, 3]`` and rotations ``[n, 3, 3]`` (columns: local axes) of bodies."""
    poses = [world.getBasePositionAndOrientation(b) for b in bodies]
    pos = np.asarray([p for p, _ in poses], dtype=np.float64).reshape(-1, 3)
    rot = [world.getMatrixFromQuaternion(q) for _, q in poses]
    return pos, np.asarray(rot, dtype=np.float64).reshape(-1, 3, 3)


#: The quadrotor (identifier presets: :mod:`sa_agents.situation.presets`). The "cpu" planner
#: is meant for a 3 x 200 mlp (the paper's 1024-wide resmlp is seconds per step on a CPU).
QUADX = Platform(
    name="quadx",
    state_layout=QUADX_STATE_LAYOUT,
    action_names=("p", "q", "r", "thrust"),
    action_doc="body rates [rad/s] in [-pi, pi] and thrust in [0, 0.8] (PyFlyt mode 0)",
    control_dt=1.0 / 40.0,
    planner=planner_presets(1024),
    models={"sa": "quadx_sa", "pets": "quadx_pets"},
    explorer=QuadExplorer,
    task=gates_task,
    constants={"hover_thrust": HOVER_THRUST},
    episode_cap=400,
    simulator=QuadXSimulator,
)
