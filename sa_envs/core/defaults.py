"""Settings several platforms share: the paper's planner presets and model choices.

Planner presets: the paper's (N 1500 ground / 1024 quadrotor, H 20, 2 iterations) and this
project's CPU preset (H 20 / N 500: at equal compute the longer horizon reaches more
obstacle scenes than H 10 / N 1000; docs/results.md, "Speed").
"""

from __future__ import annotations

from typing import Any


def planner_presets(paper_population: int) -> dict[str, dict[str, Any]]:
    """MPPI presets ``paper`` (the paper's population) and ``cpu`` (H 20 / N 500)."""
    return {
        "paper": {"horizon": 20, "population": int(paper_population), "iterations": 2},
        "cpu": {"horizon": 20, "population": 500, "iterations": 2},
    }


#: ``ModelSpec`` presets of platforms driven by ``[v, omega]``-like commands on a 12+-D
#: ground layout (the ground robot, the boat): the paper's SA and PETS models and the
#: paper's input ablations.
GROUND_MODELS: dict[str, str] = {
    "sa": "ground_sa",
    "pets": "ground_pets",
    "pe_y": "pe_y",
    "pe_rpy_vw": "pe_rpy_vw",
    "full": "full",
}
