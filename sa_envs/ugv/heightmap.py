"""Array generators for terrain: Perlin heightmaps, patch maps and patch bumps.

Everything here is pure numpy on a grid indexed ``[iy, ix]``; nothing touches pybullet.
Perlin noise is sampled at *pixel* coordinates (``noise.pnoise2(ix / scale, iy / scale)``),
the way the paper's heightmap images were made, so ``scale`` is in grid cells.
"""

from __future__ import annotations

import noise
import numpy as np


def perlin(
    shape: tuple[int, int],
    scale: float,
    octaves: int,
    persistence: float,
    lacunarity: float,
    base: int = 0,
) -> np.ndarray:
    """Fractal Perlin noise (``noise.pnoise2``, roughly in [-1, 1]) on a ``shape`` grid."""
    if scale <= 0:
        raise ValueError(f"scale must be positive, got {scale}")
    ny, nx = shape
    # repeat periods larger than the map so the noise never tiles inside it
    rep = int(max(nx, ny) / scale * lacunarity ** max(octaves - 1, 0)) + 1024
    out = np.empty((ny, nx), dtype=np.float64)
    for iy in range(ny):
        y = iy / scale
        out[iy] = [
            noise.pnoise2(
                ix / scale,
                y,
                octaves=octaves,
                persistence=persistence,
                lacunarity=lacunarity,
                repeatx=rep,
                repeaty=rep,
                base=base,
            )
            for ix in range(nx)
        ]
    return out


def slope_deg(heights: np.ndarray, cell: float) -> np.ndarray:
    """Terrain slope (degrees) at each grid point, from central differences."""
    gy, gx = np.gradient(heights, cell)
    return np.degrees(np.arctan(np.hypot(gx, gy)))


def voronoi_patches(
    shape: tuple[int, int],
    n_sites: int,
    n_classes: int,
    rng: np.random.Generator,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """An int map of patches: Voronoi cells around random sites, each given a random class."""
    ny, nx = shape
    sites = rng.uniform([0, 0], [nx, ny], size=(n_sites, 2))
    classes = rng.choice(n_classes, size=n_sites, p=weights)
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    d2 = (ix[..., None] - sites[:, 0]) ** 2 + (iy[..., None] - sites[:, 1]) ** 2
    return classes[np.argmin(d2, axis=-1)].astype(np.int64)


def patch_bumps(
    patches: np.ndarray, bump_height: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """Random bumps in [0, h] at every grid point, h the bump height of its patch's class."""
    return rng.uniform(0.0, 1.0, size=patches.shape) * bump_height[patches]
