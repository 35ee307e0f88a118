"""``info["situation"]`` with one type per key on every step, so vector envs can stack it.

Gymnasium's vector envs batch each info key into an array whose dtype comes from the first
sub-env's value: a key that is ``None`` on most steps and an ``int`` on others
(``changepoint_at``, ``created``) breaks that aggregation (``int(None)``), and a float that
is sometimes an int would be truncated. :func:`situation_info` is the one place the wrappers
build the dict: every key has one Python type on every step of every env, and the step
indices that do not exist on a step are :data:`NO_INDEX` instead of ``None``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the dataclass moves between modules; only its as_info() is used
    from sa_agents.situation.base import SituationStep

#: ``changepoint_at`` on a step without a changepoint, ``created`` when no situation was
#: created (both are ``>= 0`` otherwise)
NO_INDEX = -1

#: The type each scalar key of ``info["situation"]`` has on every step; ``symbol`` and
#: ``posterior`` are float64 arrays of a length fixed per identifier.
SCALAR_TYPES: dict[str, type] = {
    "id": int,
    "distance": float,
    "changepoint": bool,
    "changepoint_at": int,
    "run_length": int,
    "created": int,
    "probability": float,
}
ARRAY_KEYS = ("symbol", "posterior")


def situation_info(step: SituationStep) -> dict[str, Any]:
    """``step.as_info()`` with fixed types: the scalars of :data:`SCALAR_TYPES` as those
    Python types (``None`` indices as :data:`NO_INDEX`), the arrays as float64 copies."""
    info = step.as_info()
    for key, kind in SCALAR_TYPES.items():
        value = info[key]
        info[key] = NO_INDEX if value is None and kind is int else kind(value)
    for key in ARRAY_KEYS:
        info[key] = np.array(info[key], dtype=np.float64)
    return info
