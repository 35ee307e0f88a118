"""The five fixed worlds: four Perlin difficulty worlds (D1-D4) and the Inspection World.

D1-D4 use the paper's noise parameters on a 257 x 257 grid of 0.25 m cells (64 m x 64 m;
2^8 + 1 points like a Gazebo heightmap; 0.25 m resolves bumps on the Jackal's 0.26 m
wheelbase, and 64 m holds many 8-15 m start/goal pairs with a 4 m margin), noise sampled
per grid point as in a heightmap image (``scale`` is in cells, so hills are ~12 m across).
Each world is fixed (like the paper's four): ``terrain_seed`` selects another draw, resets
only draw new start/goal pairs. The paper gives no height scale, so each world's amplitude
is set from a slope target: heights are scaled until the 90th-percentile slope of the noise equals
``P90_SLOPE_DEG`` (8, 10, 12, 14 deg). The noise parameters alone then decide how rugged a
world is: D3/D4's high lacunarity puts most of their relief into cell-scale bumps (local
bump std ~3 cm against D1's ~0.5 cm, comparable to the Jackal's 6 cm clearance and 9.8 cm
wheel radius). Steeper targets (12-21 deg) left a straight-line driver stuck in D3/D4 potholes
on low-friction patches 90 % of the time, which is why the targets are this gentle. Surface
patches are Voronoi cells (about 10 m across) with a class drawn uniformly; bumpy classes
add their bumps.

The Inspection World stands in for Clearpath's Gazebo world: a 60 m x 60 m map (0.25 m
cells) with ~10 m of relief: gentle Perlin hills on land rising to the north-east, a steep
bank along the north edge, and a 3 m mesa. The mesa's bank facing waypoint 2 is steep (max
~32 deg) and, in a 30 deg sector, covered in wet leaves (friction 0.25: slipping beyond
14 deg); its sides are gentler (~16 deg) and a long ramp leads up the far side. A concrete
track climbs the east side diagonally. So waypoint 3 on the rim must be approached along or
from above the bank, never straight up it. Worlds are built once per (world, terrain_seed)
and cached.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from sa_envs.ugv.heightmap import patch_bumps, perlin, voronoi_patches
from sa_envs.ugv.surfaces import TERRAIN_CLASSES
from sa_envs.ugv.terrain import Terrain

CELL = 0.25
"""Grid spacing (m) of every world."""


@dataclass(frozen=True)
class PerlinParams:
    """The paper's heightmap parameters (Table: simulation terrains)."""

    scale: float
    octaves: int
    persistence: float
    lacunarity: float


DIFFICULTY_PARAMS: dict[str, PerlinParams] = {
    "D1": PerlinParams(50, 4, 0.4, 1.5),
    "D2": PerlinParams(45, 4, 0.43, 1.6),
    "D3": PerlinParams(50, 5, 0.6, 7),
    "D4": PerlinParams(45, 7, 0.65, 9),
}
P90_SLOPE_DEG: dict[str, float] = {"D1": 8.0, "D2": 10.0, "D3": 12.0, "D4": 14.0}
DIFFICULTY_GRID = 257
PATCH_SIZE = 10.0
"""Typical patch diameter (m): sets the number of Voronoi sites."""

WORLDS: tuple[str, ...] = ("InspectionWorld", *DIFFICULTY_PARAMS)

_BUMPS = np.array([c.params["bump_height"] for c in TERRAIN_CLASSES])


def _scaled_to_p90_slope(raw: np.ndarray, p90_deg: float) -> np.ndarray:
    gy, gx = np.gradient(raw, CELL)
    p90 = np.percentile(np.hypot(gx, gy), 90)
    return raw * (np.tan(np.radians(p90_deg)) / p90)


def _patch_map(shape: tuple[int, int], rng: np.random.Generator, weights=None) -> np.ndarray:
    area = shape[0] * shape[1] * CELL**2
    n_sites = max(1, int(round(area / PATCH_SIZE**2)))
    return voronoi_patches(shape, n_sites, len(TERRAIN_CLASSES), rng, weights)


def _finish(heights: np.ndarray, patches: np.ndarray, rng: np.random.Generator) -> Terrain:
    heights = heights + patch_bumps(patches, _BUMPS, rng)
    return Terrain(heights - heights.min(), patches, CELL)


def difficulty_world(name: str, terrain_seed: int = 0) -> Terrain:
    """D1-D4: the paper's Perlin parameters, amplitude from the slope target."""
    p = DIFFICULTY_PARAMS[name]
    shape = (DIFFICULTY_GRID, DIFFICULTY_GRID)
    raw = perlin(shape, p.scale, p.octaves, p.persistence, p.lacunarity, base=terrain_seed)
    heights = _scaled_to_p90_slope(raw, P90_SLOPE_DEG[name])
    rng = np.random.default_rng([terrain_seed, int(name[1])])
    return _finish(heights, _patch_map(shape, rng), rng)


# ---------------------------------------------------------------- Inspection World
INSPECTION_GRID = 241
MESA_CENTER = np.array([6.0, 4.0])
MESA_TOP_RADIUS = 6.0
MESA_HEIGHT = 3.0
MESA_STEEP_LENGTH = 8.0
"""Horizontal length (m) of the steep bank: smoothstep peak slope atan(1.5 H / L) ~ 37 deg."""
MESA_SIDE_LENGTH = 16.0
MESA_RAMP_LENGTH = 24.0
"""The ramp on the far side: peak slope ~15 deg, mean ~10 deg."""
INSPECTION_START = np.array([-22.0, -20.0, 0.0])
"""x, y, yaw of the robot's start."""
INSPECTION_WAYPOINTS = np.array(
    [[-12.0, -16.0], [6.0, -14.0], [6.0, -1.0], [16.0, 20.0], [-16.0, 12.0]]
)
"""Waypoint 3 (index 2) sits on the mesa's rim, right above the steep, wet-leaves bank."""
WET_SECTOR_DEG = 30.0
"""Half-angle of the wet-leaves sector of the bank, centred on the direction to waypoint 2."""
TRACK = np.array([[6.0, -14.0], [15.0, -10.0], [17.0, -3.0], [13.0, 2.0], [9.0, 1.0]])
"""A concrete track (polyline, m) that climbs the mesa's east side diagonally: one way up."""
TRACK_WIDTH = 2.5


def _xy_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    c = (np.arange(n) - (n - 1) / 2) * CELL
    return np.meshgrid(c, c)


def _bank_geometry(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance from the mesa centre, bank length there, and cos(angle off the steep side)."""
    dx, dy = x - MESA_CENTER[0], y - MESA_CENTER[1]
    steep = INSPECTION_WAYPOINTS[1] - MESA_CENTER
    cos_off = (dx * steep[0] + dy * steep[1]) / (np.hypot(dx, dy) * np.linalg.norm(steep) + 1e-9)
    to_steep = ((1 + cos_off) / 2) ** BANK_FOCUS
    to_ramp = ((1 - cos_off) / 2) ** BANK_FOCUS
    length = (
        MESA_SIDE_LENGTH
        + (MESA_STEEP_LENGTH - MESA_SIDE_LENGTH) * to_steep
        + (MESA_RAMP_LENGTH - MESA_SIDE_LENGTH) * to_ramp
    )
    return np.hypot(dx, dy), length, cos_off


def _mesa(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A flat-topped plateau, steep towards waypoint 2 and a long gentle ramp opposite."""
    d, length, _ = _bank_geometry(x, y)
    t = np.clip((MESA_TOP_RADIUS + length - d) / length, 0.0, 1.0)
    return MESA_HEIGHT * t * t * (3 - 2 * t)


def _wet_bank(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Mask of the slippery area: the steep bank below waypoint 3 and the rim around it."""
    d, _, cos_off = _bank_geometry(x, y)
    bank = (d > MESA_TOP_RADIUS - 1.5) & (d < MESA_TOP_RADIUS + MESA_STEEP_LENGTH + 1.0)
    wp3 = INSPECTION_WAYPOINTS[2]
    facing = cos_off > np.cos(np.radians(WET_SECTOR_DEG))
    return (bank & facing) | (np.hypot(x - wp3[0], y - wp3[1]) < 2.5)


def _track(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Mask of the concrete track from waypoint 2 round the bank and up the mesa's east side."""
    near = np.zeros(x.shape, dtype=bool)
    for a, b in zip(TRACK[:-1], TRACK[1:], strict=True):
        ab = b - a
        t = np.clip(((x - a[0]) * ab[0] + (y - a[1]) * ab[1]) / (ab @ ab), 0.0, 1.0)
        near |= np.hypot(x - a[0] - t * ab[0], y - a[1] - t * ab[1]) < TRACK_WIDTH / 2
    return near


def inspection_world(terrain_seed: int = 0) -> Terrain:
    """The fixed Inspection World (``terrain_seed`` only re-draws its Voronoi patches)."""
    x, y = _xy_grid(INSPECTION_GRID)
    shape = x.shape
    hills = HILL_AMPLITUDE * perlin(shape, HILL_SCALE, 3, 0.45, 2.0, base=7)
    ridge = RIDGE_HEIGHT / (1 + np.exp((24.0 - y) / RIDGE_WIDTH))  # steep bank, north edge
    tilt = TILT_HEIGHT * (x + y + 60.0) / 120.0  # the land rises towards the north-east
    heights = hills + _mesa(x, y) + ridge + tilt
    rng = np.random.default_rng([terrain_seed, 0])
    w = np.array([0.35, 0.35, 0.2, 0.1, 0.0])  # no wet leaves outside the bank
    patches = _patch_map(shape, rng, w)
    patches[_wet_bank(x, y)] = TERRAIN_CLASSES.id_of("wet_leaves")
    patches[_track(x, y)] = TERRAIN_CLASSES.id_of("concrete")
    return _finish(heights, patches, rng)


HILL_AMPLITUDE = 1.2
HILL_SCALE = 100
RIDGE_HEIGHT = 2.0
RIDGE_WIDTH = 0.8
TILT_HEIGHT = 8.0
BANK_FOCUS = 4


@lru_cache(maxsize=16)
def build_world(world: str, terrain_seed: int = 0) -> Terrain:
    """The (cached, read-only) terrain of ``world``."""
    if world == "InspectionWorld":
        return inspection_world(terrain_seed)
    if world in DIFFICULTY_PARAMS:
        return difficulty_world(world, terrain_seed)
    raise ValueError(f"unknown world {world!r}; have {WORLDS}")
