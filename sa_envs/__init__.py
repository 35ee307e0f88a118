"""Gymnasium environments whose dynamics are changed by hidden conditions.

``import sa_envs`` registers every ID in :data:`ENV_IDS`. Each env reports its 12-D state in
``info["state"]`` (layout at ``env.unwrapped.state_layout``) and the true hidden condition in
``info["latent"]`` / ``info["latent_name"]`` for evaluation only.
"""

from gymnasium.envs.registration import register, registry

from sa_envs.asv import REGISTRATIONS as _ASV
from sa_envs.quadx import REGISTRATIONS as _QUADX
from sa_envs.ugv import REGISTRATIONS as _UGV

ENV_IDS: tuple[str, ...] = tuple(env_id for env_id, _, _ in (*_UGV, *_QUADX, *_ASV))

for _env_id, _entry_point, _kwargs in (*_UGV, *_QUADX, *_ASV):
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry_point, kwargs=_kwargs)

__all__ = ["ENV_IDS"]
