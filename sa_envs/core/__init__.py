"""Pieces every platform shares: state layout, hidden-condition schedule, pybullet world."""

from sa_envs.core.latent import Condition, ConditionSet, SwitchingSchedule
from sa_envs.core.state import (
    GROUND_STATE_LAYOUT,
    QUADX_STATE_LAYOUT,
    UGV_STATE_LAYOUT,
    StateLayout,
)

__all__ = [
    "Condition",
    "ConditionSet",
    "SwitchingSchedule",
    "StateLayout",
    "GROUND_STATE_LAYOUT",
    "QUADX_STATE_LAYOUT",
    "UGV_STATE_LAYOUT",
]
