"""Wind fields for the quadrotor: a logarithmic wind gradient and a thermal updraft.

PyFlyt asks a wind field for the air velocity at a set of points: ``field(t, positions)``
with ``positions`` an ``(n, 3)`` array in the world frame and the result an ``(n, 3)`` array
in m/s. Its body-drag model (``BoringBodies``) then uses the air-relative velocity, so a wind
field here only has to describe the air, never forces.

Conventions (PyFlyt's world frame is ENU):

- ``x`` points east, ``y`` north, ``z`` up; heights are metres above the ground plane.
- A wind direction is meteorological: the compass bearing, in degrees clockwise from north,
  that the wind blows FROM. "From 270 deg" is a westerly wind, blowing towards +x (east);
  "from 180 deg" blows towards +y (north). The air velocity is
  ``-u * (sin(theta), cos(theta), 0)``.

All fields are deterministic and time invariant; any randomness (which field is active, and
when it switches) lives in the env's seeded :class:`~sa_envs.core.latent.SwitchingSchedule`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: ``(time [s], positions (n, 3) [m]) -> air velocity (n, 3) [m/s]``, PyFlyt's wind signature.
WindFunction = Callable[[float, np.ndarray], np.ndarray]


def direction_unit_vector(from_deg: float) -> np.ndarray:
    """Horizontal unit vector the air moves along, for a wind blowing FROM ``from_deg``.

    Example: ``direction_unit_vector(270.0)`` is ``[1, 0, 0]`` (a westerly blows east).
    """
    theta = math.radians(from_deg)
    return np.array([-math.sin(theta), -math.cos(theta), 0.0])


def log_wind_speed(z: np.ndarray, u_ref: float, z_ref: float, z0: float) -> np.ndarray:
    """Logarithmic wind profile ``u(z) = u_ref * ln(z / z0) / ln(z_ref / z0)``.

    ``z0`` is the aerodynamic roughness length: the profile reaches zero at ``z = z0``, and
    below it (inside the roughness layer, or under the ground) the speed is held at zero
    instead of going negative and then to ``-inf`` at the ground.
    """
    z = np.asarray(z, dtype=np.float64)
    ratio = np.maximum(z, z0) / z0
    return u_ref * np.log(ratio) / math.log(z_ref / z0)


def thermal_updraft_speed(z: np.ndarray, strength: float, scale_height: float = 1.0) -> np.ndarray:
    """Vertical air speed of a thermal: ``w(z) = strength * ln(1 + max(z, 0) / scale_height)``.

    PyFlyt's own example thermal, ``strength * ln(z)``, is negative below 1 m and ``-inf`` at
    the ground. Shifting the argument by one scale height keeps the same logarithmic growth
    with height (``w ~ strength * ln(z)`` for ``z >> scale_height``) while making the updraft
    zero at the ground, non-negative and finite everywhere. At ``z = scale_height`` it is
    ``strength * ln 2``. The updraft is horizontally uniform over the gates course.
    """
    z = np.asarray(z, dtype=np.float64)
    return strength * np.log1p(np.maximum(z, 0.0) / scale_height)


class WindField:
    """Base class: a callable PyFlyt wind field ``(t, positions) -> velocities``."""

    def velocity(self, positions: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, time: float, positions: np.ndarray) -> np.ndarray:
        p = positions
        if not (isinstance(p, np.ndarray) and p.dtype == np.float64 and p.ndim == 2):
            p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        return self.velocity(p)


class CalmAir(WindField):
    """No wind (the nominal condition)."""

    def velocity(self, positions: np.ndarray) -> np.ndarray:
        return np.zeros_like(positions)

    def __repr__(self) -> str:
        return "CalmAir()"


@dataclass(frozen=True)
class LogWindGradient(WindField):
    """Horizontal wind with a logarithmic profile in height (see :func:`log_wind_speed`).

    Args:
        u_ref: wind speed [m/s] at the reference height.
        z_ref: reference height [m].
        from_deg: compass direction the wind blows FROM, degrees clockwise from north.
        z0: roughness length [m], ``0 < z0 < z_ref``.
    """

    u_ref: float
    z_ref: float
    from_deg: float
    z0: float = 0.1

    def __post_init__(self) -> None:
        if not (self.z0 > 0 and self.z_ref > self.z0):
            raise ValueError(f"need 0 < z0 < z_ref, got z0={self.z0}, z_ref={self.z_ref}")
        if not math.isfinite(self.u_ref) or self.u_ref < 0:
            raise ValueError(f"u_ref must be finite and >= 0, got {self.u_ref}")
        # cached: the field is queried at every physics step
        object.__setattr__(self, "_unit", direction_unit_vector(self.from_deg))

    def velocity(self, positions: np.ndarray) -> np.ndarray:
        if positions.shape[0] == 1:  # PyFlyt's crazyflie has one drag body: skip array math
            z = float(positions[0, 2])
            ratio = max(z, self.z0) / self.z0
            speed = self.u_ref * math.log(ratio) / math.log(self.z_ref / self.z0)
            return (speed * self._unit)[None, :]
        speed = log_wind_speed(positions[:, 2], self.u_ref, self.z_ref, self.z0)
        return speed[:, None] * self._unit[None, :]


@dataclass(frozen=True)
class ThermalUpdraft(WindField):
    """Vertical updraft growing with height (see :func:`thermal_updraft_speed`).

    Args:
        strength: updraft speed scale [m/s]; ``w = strength * ln 2`` at ``z = scale_height``.
        scale_height: height scale [m] of the profile.
    """

    strength: float
    scale_height: float = 1.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.strength) or self.strength < 0:
            raise ValueError(f"strength must be finite and >= 0, got {self.strength}")
        if not self.scale_height > 0:
            raise ValueError(f"scale_height must be > 0, got {self.scale_height}")

    def velocity(self, positions: np.ndarray) -> np.ndarray:
        out = np.zeros_like(positions)
        if positions.shape[0] == 1:  # one drag body: skip array math
            z = float(positions[0, 2])
            out[0, 2] = self.strength * math.log1p(max(z, 0.0) / self.scale_height)
            return out
        out[:, 2] = thermal_updraft_speed(positions[:, 2], self.strength, self.scale_height)
        return out


class SwitchableWind:
    """The one wind function registered with the Aviary; it delegates to the active field.

    The env registers this object once per reset and, when the hidden condition switches,
    only changes :attr:`active`, so a switch costs nothing and cannot be lost by PyFlyt
    rebuilding its world.
    """

    def __init__(self, fields: list[WindField], active: int = 0):
        if not fields:
            raise ValueError("SwitchableWind needs at least one field")
        self.fields = list(fields)
        self.active = active

    def __call__(self, time: float, positions: np.ndarray) -> np.ndarray:
        return self.fields[self.active](time, positions)


def make_field(params: dict) -> WindField:
    """Build a field from a condition's parameters: ``{"kind": "calm" | "gradient" | "thermal",
    ...}`` with the constructor arguments of :class:`LogWindGradient` / :class:`ThermalUpdraft`.
    """
    p = dict(params)
    kind = p.pop("kind")
    if kind == "calm":
        return CalmAir()
    if kind == "gradient":
        return LogWindGradient(**p)
    if kind == "thermal":
        return ThermalUpdraft(**p)
    raise ValueError(f"unknown wind kind {kind!r}; use 'calm', 'gradient' or 'thermal'")
