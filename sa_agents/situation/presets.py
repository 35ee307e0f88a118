"""Per-platform settings of the dynamics identifier (until the platform descriptors hold them).

``targets``: the state entries the hidden condition acts on (the regression's outputs; the
regressors are all of ``f(s_prev)`` and the action). A wind is a force: the quadrotor's
velocities. Sea state changes the spread of the boat's whole motion, not one velocity's
mean: every state feature. Surface acts on the ground robot through slip: forward speed and
yaw rate. Chosen on the tuning streams (seed 9: env seeds 9000 / 9500), never on the
evaluation seeds: ``n_situations`` 3 vs 4 (quadrotor E3 / E2 NMI 0.55 / 0.56 at 3, 0.60 /
0.61 at 4; boat 0.37 at 3, 0.33 at 4); ``confirm`` (filter changepoints) 5 on the quadrotor,
the longest with a median lag <= 5 (F1 0.73 / 0.77 at 5, lag 4); the boat's switches
cross-fade over ~20 steps, so 10 there.
"""

from __future__ import annotations

from typing import Any

from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT, StateLayout

DYNAMICS_PRESETS: dict[str, dict[str, Any]] = {
    "quadx": {
        "targets": ("vx", "vy", "vz"),
        "hazard_lambda": 30.0,
        "n_situations": 4,
        "confirm": 5,
    },
    "asv": {"targets": None, "hazard_lambda": 100.0, "n_situations": 3, "confirm": 10},
    "ugv": {"targets": ("vx", "wz"), "hazard_lambda": 60.0, "n_situations": 3},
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
