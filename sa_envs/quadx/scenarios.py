"""The three wind scenarios of the paper's quadrotor study (Table "wind field configurations").

Each scenario is a :class:`~sa_envs.core.latent.ConditionSet` (index = ``info["latent"]``)
plus the switching interval in agent steps. Condition parameters are the keyword arguments
of :func:`sa_envs.quadx.wind.make_field`; directions are compass bearings the wind blows
FROM (see :mod:`sa_envs.quadx.wind`).
"""

from __future__ import annotations

from dataclasses import dataclass

from sa_envs.core.latent import Condition, ConditionSet


@dataclass(frozen=True)
class WindScenario:
    """Named wind conditions and the ``[low, high]`` steps between switches."""

    name: str
    conditions: ConditionSet
    interval: tuple[int, int]


_NOMINAL = Condition("nominal", {"kind": "calm"})

SCENARIOS: dict[str, WindScenario] = {
    "E1": WindScenario(
        "E1",
        ConditionSet([_NOMINAL, Condition("thermal_1.0", {"kind": "thermal", "strength": 1.0})]),
        (15, 45),
    ),
    "E2": WindScenario(
        "E2",
        ConditionSet(
            [
                _NOMINAL,
                Condition(
                    "gradient_2.0@10m_from180",
                    {"kind": "gradient", "u_ref": 2.0, "z_ref": 10.0, "from_deg": 180.0, "z0": 0.1},
                ),
                Condition(
                    "gradient_5.0@5m_from45",
                    {"kind": "gradient", "u_ref": 5.0, "z_ref": 5.0, "from_deg": 45.0, "z0": 0.1},
                ),
            ]
        ),
        (15, 45),
    ),
    "E3": WindScenario(
        "E3",
        ConditionSet(
            [
                _NOMINAL,
                Condition(
                    "gradient_5.0@10m_from270",
                    {"kind": "gradient", "u_ref": 5.0, "z_ref": 10.0, "from_deg": 270.0, "z0": 0.3},
                ),
                Condition(
                    "gradient_5.0@3m_from90",
                    {"kind": "gradient", "u_ref": 5.0, "z_ref": 3.0, "from_deg": 90.0, "z0": 0.1},
                ),
                Condition("thermal_3.0", {"kind": "thermal", "strength": 3.0}),
            ]
        ),
        (10, 50),
    ),
}
