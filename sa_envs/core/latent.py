"""Hidden conditions: WHICH condition is active, and WHEN it switches.

Following NS-Gym, the scheduler (when a hidden parameter changes) is kept apart from what it
changes to: a :class:`ConditionSet` names the conditions and their parameters (CARL-style
context with ground truth reported in ``info``), and a :class:`SwitchingSchedule` decides,
from the env's seeded generator, at which steps the active one changes. Environments apply
the active condition's parameters to their physics themselves.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Condition:
    """One hidden condition: a name and the physical parameters it sets."""

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))


class ConditionSet(Sequence[Condition]):
    """An ordered, immutable set of named conditions; the index is the latent id."""

    def __init__(self, conditions: Sequence[Condition]):
        if not conditions:
            raise ValueError("a ConditionSet needs at least one condition")
        names = [c.name for c in conditions]
        if len(set(names)) != len(names):
            raise ValueError(f"condition names must be unique, got {names}")
        self._conditions = tuple(conditions)

    def __getitem__(self, i):  # type: ignore[override]
        return self._conditions[i]

    def __len__(self) -> int:
        return len(self._conditions)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self._conditions)

    def id_of(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"unknown condition {name!r}; have {self.names}") from None

    def resolve(self, value: object, what: str = "condition") -> int:
        """The index of the condition ``value`` names: a name, or an index as an integer
        (numpy's too; never a bool or a float, which ``int()`` would silently truncate);
        ``ValueError`` naming what was given otherwise. ``what`` names it in the message
        (e.g. ``"sea_state"``)."""
        if isinstance(value, str):
            if value not in self.names:
                raise ValueError(f"unknown {what} {value!r}; have {list(self.names)}")
            return self.names.index(value)
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise ValueError(
                f"{what} must be a name in {list(self.names)} or an integer index, "
                f"got {value!r} ({type(value).__name__})"
            )
        if not 0 <= int(value) < len(self):
            raise ValueError(f"{what} index {int(value)} out of range [0, {len(self)})")
        return int(value)

    def info(self, latent: int) -> dict[str, Any]:
        """The ground-truth entries every env puts in ``info``."""
        return {"latent": int(latent), "latent_name": self._conditions[latent].name}


class SwitchingSchedule:
    """Switches the active condition after random intervals drawn from ``[low, high]`` steps.

    Each switch picks uniformly among the *other* conditions, so a switch always changes the
    dynamics. ``initial`` fixes the first condition (default: drawn uniformly). All randomness
    comes from the generator passed to :meth:`reset`, so the env's seed fixes the schedule.
    """

    def __init__(self, n_conditions: int, interval: tuple[int, int], initial: int | None = None):
        low, high = (int(v) for v in interval)
        if n_conditions < 1:
            raise ValueError("n_conditions must be >= 1")
        if not 1 <= low <= high:
            raise ValueError(f"interval must satisfy 1 <= low <= high, got {interval}")
        if initial is not None and not 0 <= initial < n_conditions:
            raise ValueError(f"initial condition {initial} out of range [0, {n_conditions})")
        self.n_conditions = n_conditions
        self.interval = (low, high)
        self.initial = initial
        self._rng: np.random.Generator | None = None
        self.active = 0
        self.steps_left = 0
        self.switch_steps: list[int] = []
        self._t = 0

    def _draw_interval(self) -> int:
        assert self._rng is not None
        return int(self._rng.integers(self.interval[0], self.interval[1] + 1))

    def reset(self, rng: np.random.Generator) -> int:
        """Start a new episode; returns the active condition."""
        self._rng = rng
        self._t = 0
        self.switch_steps = []
        if self.initial is not None:
            self.active = self.initial
        else:
            self.active = int(rng.integers(self.n_conditions))
        self.steps_left = self._draw_interval()
        return self.active

    def step(self) -> tuple[int, bool]:
        """Advance one control step; returns (active condition, whether it just switched)."""
        if self._rng is None:
            raise RuntimeError("SwitchingSchedule.step() called before reset()")
        self._t += 1
        self.steps_left -= 1
        switched = False
        if self.steps_left <= 0 and self.n_conditions > 1:
            offset = int(self._rng.integers(1, self.n_conditions))
            self.active = (self.active + offset) % self.n_conditions
            self.steps_left = self._draw_interval()
            self.switch_steps.append(self._t)
            switched = True
        elif self.steps_left <= 0:
            self.steps_left = self._draw_interval()
        return self.active, switched
