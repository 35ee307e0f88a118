"""Per-platform settings of the dynamics identifier (until the platform descriptors hold them).

``targets``: the state entries the hidden condition acts on (the regression's outputs; the
regressors are all of ``f(s_prev)`` and the action). A wind is a force: the quadrotor's
velocities. Sea state changes the spread of the boat's whole motion, not one velocity's
mean: every state feature. Surface acts on the ground robot through slip: forward speed and
yaw rate. Chosen on the tuning streams (seed 9: env seeds 9000 / 9500), never on the
evaluation seeds.
"""

from __future__ import annotations

from typing import Any

from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT, StateLayout

DYNAMICS_PRESETS: dict[str, dict[str, Any]] = {
    "quadx": {"targets": ("vx", "vy", "vz"), "hazard_lambda": 30.0},
    "asv": {"targets": None, "hazard_lambda": 100.0},
    "ugv": {"targets": ("vx", "wz"), "hazard_lambda": 60.0},
}


def platform_of(env_id: str) -> str:
    """``"quadx"``, ``"asv"`` or ``"ugv"`` for an ``sa_envs`` ID."""
    for key, name in (("QuadX", "quadx"), ("ASV", "asv"), ("UGV", "ugv")):
        if key in env_id:
            return name
    raise ValueError(f"{env_id!r} is not an sa_envs platform")


def dynamics_settings(env_id: str) -> tuple[StateLayout, dict[str, Any], tuple[str, ...] | None]:
    """(state layout, identifier settings, targets) of the platform of ``env_id``."""
    name = platform_of(env_id)
    cfg = dict(DYNAMICS_PRESETS[name])
    targets = cfg.pop("targets")
    layout = QUADX_STATE_LAYOUT if name == "quadx" else GROUND_STATE_LAYOUT
    return layout, cfg, targets
