"""The exploratory data-collection policy of any env, from its platform descriptor.

Each platform names its explorer (``platform.explorer``): piecewise-constant commands for
the ground robot and the boat (:class:`~sa_envs.core.explorer.GroundExplorer`), attitude
and altitude hold with random set-points for the quadrotor
(:class:`~sa_envs.quadx.explorer.QuadExplorer`). Each is ``policy(obs, info, rng) ->
action`` with a ``reset()`` called at episode start.
"""

from __future__ import annotations

from typing import Any

from sa_envs.core.platform import Explorer


def explorer_for(env: Any, **kwargs: Any) -> Explorer:
    """A new exploratory policy for an env, an env ID or a :class:`Platform`
    (``kwargs`` go to its constructor, e.g. ``max_tilt`` for the quadrotor)."""
    import sa_envs

    return sa_envs.platform_for(env).explorer(**kwargs)
