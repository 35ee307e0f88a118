"""The three wind scenarios of the paper's quadrotor study (Table "wind field configurations").

Each scenario is a :class:`~sa_envs.core.latent.ConditionSet` (index = ``info["latent"]``)
plus the switching interval in agent steps. Condition parameters are the keyword arguments
of :func:`sa_envs.quadx.wind.make_field`; directions are compass bearings the wind blows
FROM (see :mod:`sa_envs.quadx.wind`).

Departure from the paper: E1's thermal has strength 3.0 (the paper's 1.0 is kept by name in
:data:`PAPER_E1_THERMAL_STRENGTH`). At 1.0 the updraft pushes the drone with 4 % of its
weight, which its altitude hold absorbs, so E1's hidden condition would not change what the
drone feels; 3.0 changes it under exploratory flight and under a hover policy alike, with a
margin (``tests/envs/test_quadx_wind.py``; the permutation tests of each strength:
``docs/results.md``, "E1's thermal"). It is E3's thermal (2.6 m/s at 1.35 m), a moderate
convective updraft (thermals of 1-5 m/s: M. J. Allen, "Updraft model for development of
autonomous soaring uninhabited air vehicles", AIAA 2006-1510).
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
PAPER_E1_THERMAL_STRENGTH = 1.0
E1_THERMAL_STRENGTH = 3.0

SCENARIOS: dict[str, WindScenario] = {
    "E1": WindScenario(
        "E1",
        ConditionSet(
            [
                _NOMINAL,
                Condition(
                    f"thermal_{E1_THERMAL_STRENGTH}",
                    {"kind": "thermal", "strength": E1_THERMAL_STRENGTH},
                ),
            ]
        ),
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
