"""Gymnasium environments whose dynamics are changed by hidden conditions.

``import sa_envs`` registers every ID in :data:`ENV_IDS`. Each env carries its platform
descriptor at ``env.unwrapped.platform`` (:class:`~sa_envs.core.platform.Platform`: state
layout, actions, identifier and planner settings, explorer, task), reports its state in
``info["state"]`` and the true hidden condition in ``info["latent"]`` /
``info["latent_name"]`` for evaluation only; :func:`check_env` checks that contract.
"""

from __future__ import annotations

from functools import cache
from typing import Any

from gymnasium.envs.registration import register, registry

from sa_envs.asv import REGISTRATIONS as _ASV
from sa_envs.asv.platform import ASV
from sa_envs.core.contract import INFO_KEYS, check_env
from sa_envs.core.platform import GatesTarget, GoalTarget, Platform, platform_of
from sa_envs.quadx import REGISTRATIONS as _QUADX
from sa_envs.quadx.platform import QUADX
from sa_envs.ugv import REGISTRATIONS as _UGV
from sa_envs.ugv.platform import UGV

ENV_IDS: tuple[str, ...] = tuple(env_id for env_id, _, _ in (*_UGV, *_QUADX, *_ASV))

#: The descriptor of every registered ID (at its default control rate).
_PLATFORM_OF_ID: dict[str, Platform] = {
    **{env_id: UGV for env_id, _, _ in _UGV},
    **{env_id: QUADX for env_id, _, _ in _QUADX},
    **{env_id: ASV for env_id, _, _ in _ASV},
}

for _env_id, _entry_point, _kwargs in (*_UGV, *_QUADX, *_ASV):
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point, kwargs=_kwargs)


def platform_for(env_id: str | Platform | Any) -> Platform:
    """The platform descriptor of a registered env ID, of a (possibly wrapped) env, or a
    :class:`Platform` itself.

    ``sa_envs`` IDs are looked up directly; any other registered ID is made once (cached)
    and its ``env.unwrapped.platform`` read. ``TypeError`` if that env has none.
    """
    if isinstance(env_id, Platform):
        return env_id
    if not isinstance(env_id, str):
        return platform_of(env_id)
    if env_id in _PLATFORM_OF_ID:
        return _PLATFORM_OF_ID[env_id]
    return _made_platform(env_id)


@cache
def _made_platform(env_id: str) -> Platform:
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        return platform_of(env)
    finally:
        env.close()


__all__ = [
    "ENV_IDS",
    "INFO_KEYS",
    "GatesTarget",
    "GoalTarget",
    "Platform",
    "check_env",
    "platform_for",
    "platform_of",
]
