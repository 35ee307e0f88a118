"""The planner's task-cost settings as one typed, validated, frozen config.

:class:`CostConfig` holds every tunable of both task costs
(:class:`~sa_agents.pets.costs.GoalCost` for the ground robot and the boat,
:class:`~sa_agents.pets.costs.GatesCost` for the quadrotor), with the costs' defaults; the
task geometry (goal, obstacles, gates and their frames) is not a setting: it comes from the
env's task at every plan. Users may still give a plain dict (presets, JSON, saved agents):
:meth:`CostConfig.coerce` converts it once, with a ``ValueError`` naming unknown keys or
bad values, so a typo cannot silently fall back to a default.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

#: per numeric setting: (lower bound, bound excluded, inf allowed, None allowed)
_RULES: dict[str, tuple[float, bool, bool, bool]] = {
    "rho": (0.0, False, False, False),
    "barrier_range": (0.0, True, False, False),
    "min_clearance": (0.0, True, False, False),
    "flip_angle": (0.0, True, False, False),
    "failure_penalty": (0.0, False, False, False),
    "reach_distance": (0.0, True, False, True),
    "crash_height": (-math.inf, False, False, False),
    "tilt_limit": (0.0, True, False, False),
    "out_of_range": (0.0, True, False, False),
    "dt": (0.0, True, False, True),
    "lateral_weight": (0.0, False, False, False),
    "speed_limit": (0.0, False, True, False),
    "speed_weight": (0.0, False, False, False),
    "terminal_weight": (0.0, False, False, False),
    "aim_offset": (0.0, False, False, False),
    "aim_reach": (0.0, True, True, False),
    "action_weight": (0.0, False, False, False),
    "bar_margin": (0.0, False, False, False),
    "bar_radius": (0.0, False, False, False),
    "bar_weight": (0.0, False, False, False),
}

#: the settings each cost reads (the others must stay at their defaults for that task)
GOAL_SETTINGS = ("rho", "barrier_range", "min_clearance", "flip_angle", "failure_penalty")
GATES_SETTINGS = (
    "failure_penalty", "reach_distance", "crash_height", "tilt_limit", "out_of_range", "dt",
    "lateral_weight", "speed_limit", "speed_weight", "terminal_weight", "aim_offset",
    "aim_reach", "action_low", "action_high", "action_weight", "bar_margin", "bar_radius",
    "bar_weight",
)  # fmt: skip


def _number(name: str, value: object) -> float | None:
    """``value`` as a float within ``_RULES[name]``; ``ValueError`` naming what was given."""
    low, strict, inf_ok, none_ok = _RULES[name]
    if value is None and none_ok:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"cost setting {name} must be a number, got {value!r}")
    v = float(value)
    above = v > low if strict else v >= low
    if math.isnan(v) or not above or (math.isinf(v) and not inf_ok):
        bound = f"{'>' if strict else '>='} {low}" + ("" if inf_ok else ", finite")
        raise ValueError(f"cost setting {name} must be {bound}, got {value!r}")
    return v


def _bounds(name: str, value: object) -> tuple[float, ...] | None:
    """An action bound as a tuple of finite floats (hashable; lists from JSON allowed)."""
    if value is None:
        return None
    try:
        v = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"cost setting {name} must be numbers, got {value!r}") from None
    if v.size == 0 or not np.isfinite(v).all() or np.asarray(value).dtype == bool:
        raise ValueError(f"cost setting {name} must be finite numbers, got {value!r}")
    return tuple(float(x) for x in v)


@dataclass(frozen=True)
class CostConfig:
    """Settings of the planner's task cost (the meaning of each: the cost classes' docs).

    Ground robot and boat (:class:`~sa_agents.pets.costs.GoalCost`): ``rho``,
    ``barrier_range``, ``min_clearance``, ``flip_angle``; both costs: ``failure_penalty``;
    the rest is the quadrotor's (:class:`~sa_agents.pets.costs.GatesCost`).
    ``reach_distance`` / ``dt``: ``None`` takes the task's gate radius and the platform's
    control step. A setting the task's cost does not read must stay at its default
    (:meth:`settings_for` says so otherwise).
    """

    rho: float = 1.0
    barrier_range: float = 1.0
    min_clearance: float = 1e-3
    flip_angle: float = 0.9
    failure_penalty: float = 100.0
    reach_distance: float | None = None
    crash_height: float = 0.1
    tilt_limit: float = 1.2
    out_of_range: float = 8.0
    dt: float | None = None
    lateral_weight: float = 0.0
    speed_limit: float = math.inf
    speed_weight: float = 0.0
    terminal_weight: float = 0.0
    aim_offset: float = 0.0
    aim_reach: float = math.inf
    action_low: tuple[float, ...] | None = None
    action_high: tuple[float, ...] | None = None
    action_weight: float = 0.0
    bar_margin: float = 0.0
    bar_radius: float = 0.07
    bar_weight: float = 10.0

    def __post_init__(self) -> None:
        for name in _RULES:
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        for name in ("action_low", "action_high"):
            object.__setattr__(self, name, _bounds(name, getattr(self, name)))
        lo, hi = self.action_low, self.action_high
        if lo is not None and hi is not None and len(lo) != len(hi):
            raise ValueError(f"action_low has {len(lo)} entries, action_high {len(hi)}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CostConfig:
        """From a dict of settings (missing ones: the defaults); ``ValueError`` naming any
        key that is not a setting."""
        if not isinstance(d, Mapping):
            raise ValueError(f"cost settings must be a mapping, got {d!r}")
        unknown = sorted(set(d) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(
                f"unknown cost settings {unknown}; the settings are {[f.name for f in fields(cls)]}"
            )
        return cls(**d)

    @classmethod
    def coerce(cls, value: CostConfig | Mapping[str, Any] | None) -> CostConfig:
        """``value`` as a config: a config as is, a dict through :meth:`from_dict`, ``None``
        the defaults."""
        if isinstance(value, cls):
            return value
        return cls() if value is None else cls.from_dict(value)

    def to_dict(self) -> dict[str, Any]:
        """Every setting, JSON-ready (tuples as lists); :meth:`from_dict` inverts it."""
        d = asdict(self)
        for name in ("action_low", "action_high"):
            if d[name] is not None:
                d[name] = list(d[name])
        return d

    def changed(self) -> dict[str, Any]:
        """The settings that differ from the defaults."""
        default = _DEFAULT.to_dict()
        return {k: v for k, v in self.to_dict().items() if v != default[k]}

    def with_(self, **changes: Any) -> CostConfig:
        """A copy with ``changes`` applied (``ValueError`` for unknown names)."""
        return CostConfig.from_dict({**self.to_dict(), **changes})

    def settings_for(self, names: tuple[str, ...], task: str) -> dict[str, Any]:
        """The keyword arguments of the cost reading ``names`` (``None`` ones left out, for
        the task to fill); ``ValueError`` if a setting it does not read was changed."""
        ignored = sorted(set(self.changed()) - set(names))
        if ignored:
            raise ValueError(f"cost settings {ignored} do not apply to a {task} task")
        return {n: v for n in names if (v := getattr(self, n)) is not None}


_DEFAULT = CostConfig()
