"""The hidden terrain classes: what each surface does to the wheels.

Each class is a :class:`~sa_envs.core.latent.Condition` whose params the physics applies
directly (see :mod:`sa_envs.ugv.robot`):

* ``friction``: Coulomb coefficient of the wheel-ground contact (pybullet lateral friction;
  the terrain body has friction 1 and Bullet multiplies the two, so this is the contact's).
* ``rolling_resistance``: dimensionless coefficient C_rr; the wheel gets pybullet rolling
  friction ``C_rr * wheel_radius`` (a resisting torque of C_rr * N * r).
* ``bump_height``: peak height (m) of the small random bumps added to the heightfield inside
  patches of this class (loose gravel, tufts of grass); 0 for smooth surfaces.

Values are textbook tyre-on-surface figures: dry concrete ~1.0 / 0.015, grass ~0.6 / 0.06,
gravel ~0.6 / 0.08, mud ~0.35 / 0.15, wet leaves ~0.25 / 0.05.
"""

from __future__ import annotations

from sa_envs.core.latent import Condition, ConditionSet

TERRAIN_CLASSES = ConditionSet(
    [
        Condition("concrete", {"friction": 1.0, "rolling_resistance": 0.015, "bump_height": 0.0}),
        Condition("grass", {"friction": 0.6, "rolling_resistance": 0.06, "bump_height": 0.01}),
        Condition("gravel", {"friction": 0.6, "rolling_resistance": 0.08, "bump_height": 0.03}),
        Condition("mud", {"friction": 0.35, "rolling_resistance": 0.15, "bump_height": 0.0}),
        Condition("wet_leaves", {"friction": 0.25, "rolling_resistance": 0.05, "bump_height": 0.0}),
    ]
)
"""Latent id = index in this set (``info["latent"]``)."""
