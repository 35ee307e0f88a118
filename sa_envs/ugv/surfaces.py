"""The hidden terrain classes: what each surface does to the wheels.

Each class is a :class:`~sa_envs.core.latent.Condition` whose params the physics applies
directly (see :mod:`sa_envs.ugv.robot`):

* ``friction``: Coulomb coefficient of the wheel-ground contact (pybullet lateral friction;
  the terrain body has friction 1 and Bullet multiplies the two, so this is the contact's).
  It sets the traction limit *and* the skid-steer turning resistance: turning on the spot,
  each wheel skids sideways and the motors must push against ``friction * load``, so a turn
  on concrete takes over four times the torque of one on wet leaves.
* ``rolling_resistance``: dimensionless coefficient C_rr; the wheel gets pybullet rolling
  friction ``C_rr * wheel_radius`` (a resisting torque of C_rr * N * r). On soft ground C_rr
  is mostly the work of compacting the soil under the tyre (sinkage), so it stands for both.
  The motors pay it out of their torque limit, so mud slows the robot uphill.
* ``bump_height``: peak height (m) of the small random bumps added to the heightfield inside
  patches of this class (loose gravel, tufts of grass); 0 for smooth surfaces.

Sources (tyre on surface; the Jackal's small pneumatic tyres are taken to behave like them):

* [W1] J. Y. Wong, *Theory of Ground Vehicles*, 4th ed., Wiley 2008, Table 1.3, average
  coefficients of road adhesion (peak / sliding): dry asphalt and concrete 0.8-0.9 / 0.75,
  gravel 0.6 / 0.55, earth road dry 0.68 / 0.65, earth road wet 0.55 / 0.4-0.5,
  snow (hard-packed) 0.2 / 0.15.
* [W2] Wong, Table 1.1 (after Bekker), coefficients of rolling resistance, passenger-car
  tyres: concrete 0.015, medium-hard soil 0.08, sand 0.30.
* [G] T. D. Gillespie, *Fundamentals of Vehicle Dynamics*, SAE 1992, ch. 4: rolling
  resistance on loose, dry ground rises with sinkage well beyond the paved-road 0.01-0.02.

Values (friction, C_rr):

* concrete 0.9 / 0.015: dry concrete, [W1] peak, [W2].
* grass 0.45 / 0.08: turf over firm soil; no textbook row. Friction: the sliding value of a
  wet earth road [W1] (grass blades lubricate like a wet surface); C_rr: medium-hard soil
  [W2]. Its tufts are ``bump_height`` 1 cm.
* gravel 0.6 / 0.04: [W1] gravel; C_rr between paved (0.015) and soil (0.08) [W2, G],
  for a firm, loose-topped gravel road; 3 cm stones.
* mud 0.55 / 0.30: wet earth road, peak adhesion [W1] (Bullet has one Coulomb coefficient;
  peak values are used throughout, as for concrete and gravel); C_rr of sand [W2], the
  soft-soil end of the table, for a tyre sinking in. Up a 15 deg mud slope at 1 m/s the
  motors reach their torque limit before the tyres lose grip, so the robot slows.
* wet leaves 0.25 / 0.05: no textbook row; a wet, slimy film between hard-packed snow (0.2)
  and a wet earth road's sliding adhesion (0.4) [W1], so the robot slips on slopes beyond
  14 deg; C_rr of a thin soft layer on firm ground, between paved and soil [W2].
"""

from __future__ import annotations

from sa_envs.core.latent import Condition, ConditionSet

TERRAIN_CLASSES = ConditionSet(
    [
        Condition("concrete", {"friction": 0.9, "rolling_resistance": 0.015, "bump_height": 0.0}),
        Condition("grass", {"friction": 0.45, "rolling_resistance": 0.08, "bump_height": 0.01}),
        Condition("gravel", {"friction": 0.6, "rolling_resistance": 0.04, "bump_height": 0.03}),
        Condition("mud", {"friction": 0.55, "rolling_resistance": 0.30, "bump_height": 0.0}),
        Condition("wet_leaves", {"friction": 0.25, "rolling_resistance": 0.05, "bump_height": 0.0}),
    ]
)
"""Latent id = index in this set (``info["latent"]``)."""
