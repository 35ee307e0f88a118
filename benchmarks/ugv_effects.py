"""What each surface does to the Jackal under a standard set of commands.

Each manoeuvre holds one command from rest on a plane of one surface class (flat, or facing
up a slope) and averages the control steps of a window after the start-up transient:
achieved forward speed and yaw rate, wheel slip, and motor effort, with their step-to-step
standard deviation (the noise a detector has to see through). ``condition_effects.py``
prints the table; the physics tests (tests/envs/test_ugv_*.py) use the same functions. A
library of functions, not a script: no CLI of its own.

Wheel slip is a speed (m/s): per side, the wheel rim speed ``r * omega_wheel`` minus the
ground speed of that side's track line ``vx -/+ wz * track / 2``, absolute and averaged over
the two sides. It is the same quantity for straight drives (where it is ``slip ratio x rim
speed``) and for turns on the spot (where the wheels must skid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sa_envs.ugv.robot import TRACK, WHEEL_RADIUS
from sa_envs.ugv.sim import UGVSim
from sa_envs.ugv.surfaces import TERRAIN_CLASSES
from sa_envs.ugv.terrain import Terrain

#: name -> (v m/s, omega rad/s): straight at 0.5 and 1.0 m/s, turn on the spot, an arc.
MANEUVERS: dict[str, tuple[float, float]] = {
    "straight 0.5": (0.5, 0.0),
    "straight 1.0": (1.0, 0.0),
    "turn on the spot": (0.0, 1.0),
    "arc": (0.6, 0.6),
}
WINDOW = (10, 40)
"""Control steps averaged: from 1 s after the start to 4 s."""

QUANTITIES = ("forward_speed", "yaw_rate", "slip", "effort")
"""Per step: body vx (m/s), body wz (rad/s), wheel slip (m/s), mean |motor effort| of the two
sides (N m at the wheels, per side)."""


def plane(slope_deg: float = 0.0, surface: str = "concrete", along_y: bool = False) -> Terrain:
    """A 30 m x 30 m inclined plane of one surface class, rising along +x (or +y)."""
    if not -85.0 < slope_deg < 85.0:
        raise ValueError(f"slope_deg must be within (-85, 85), got {slope_deg}")
    n, cell = 121, 0.25
    c = (np.arange(n) - (n - 1) / 2) * cell
    x, y = np.meshgrid(c, c)
    h = (y if along_y else x) * np.tan(np.radians(slope_deg))
    return Terrain(h - h.min(), np.full((n, n), TERRAIN_CLASSES.id_of(surface)), cell)


@dataclass(frozen=True)
class ManeuverEffect:
    """Mean and step-to-step std of each of :data:`QUANTITIES` over the window."""

    surface: str
    slope_deg: float
    maneuver: str
    mean: dict[str, float]
    std: dict[str, float]


def step_quantities(sim: UGVSim) -> np.ndarray:
    """The :data:`QUANTITIES` of the control step just run."""
    s = sim.state()
    vx, wz = s[6], s[11]
    ground = np.array([vx - wz * TRACK / 2, vx + wz * TRACK / 2])
    slip = np.mean(np.abs(sim.motors.wheel_speed * WHEEL_RADIUS - ground))
    return np.array([vx, wz, slip, np.mean(np.abs(sim.motors.effort))])


def hold(terrain: Terrain, v: float, omega: float, steps: int, yaw: float = 0.0) -> np.ndarray:
    """(steps, len(QUANTITIES)) under one command held from rest at the map's centre."""
    sim = UGVSim(terrain)
    try:
        sim.reset(np.zeros(2), yaw)
        rows = []
        for _ in range(steps):
            sim.step(v, omega)
            rows.append(step_quantities(sim))
    finally:
        sim.close()
    return np.array(rows)


def maneuver_effect(surface: str, slope_deg: float, maneuver: str) -> ManeuverEffect:
    """One cell of the effects table: ``maneuver`` on ``surface``, facing up ``slope_deg``."""
    if maneuver not in MANEUVERS:
        raise ValueError(f"unknown maneuver {maneuver!r}; have {sorted(MANEUVERS)}")
    v, omega = MANEUVERS[maneuver]
    rows = hold(plane(slope_deg, surface), v, omega, WINDOW[1])[WINDOW[0] :]
    return ManeuverEffect(
        surface,
        float(slope_deg),
        maneuver,
        dict(zip(QUANTITIES, map(float, rows.mean(axis=0)), strict=True)),
        dict(zip(QUANTITIES, map(float, rows.std(axis=0)), strict=True)),
    )


def effects_table(slopes: tuple[float, ...] = (0.0, 15.0)) -> list[ManeuverEffect]:
    """Every surface x manoeuvre x slope."""
    return [
        maneuver_effect(surface, slope, m)
        for slope in slopes
        for m in MANEUVERS
        for surface in TERRAIN_CLASSES.names
    ]


def patch_run_lengths(
    terrain: Terrain, lines: int = 400, length: float = 30.0, step: float = 0.1, seed: int = 0
) -> np.ndarray:
    """Lengths (m) of the runs of one surface class along random straight drives.

    ``lines`` straight lines of ``length`` metres at random positions and headings, sampled
    every ``step`` metres (a control step at 1 m/s); runs cut off by a line's ends are left
    out. At 1 m/s a run of 4 m is 40 control steps.
    """
    rng = np.random.default_rng(seed)
    half = terrain.half_extent - 2.0
    s = np.arange(0.0, length, step)
    runs: list[np.ndarray] = []
    for _ in range(lines):
        p, a = rng.uniform(-half, half), rng.uniform(0.0, 2 * np.pi)
        pts = p + s[:, None] * np.array([np.cos(a), np.sin(a)])
        ids = np.asarray(terrain.patch_at(pts[np.all(np.abs(pts) < half, axis=1)]))
        if len(ids) < 2:
            continue
        bounds = np.r_[0, np.flatnonzero(np.diff(ids) != 0) + 1, len(ids)]
        runs.append(np.diff(bounds)[1:-1] * step)
    return np.concatenate(runs) if runs else np.zeros(0)
