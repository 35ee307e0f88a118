"""A terrain: heightfield plus the map of hidden surface patches, and its pybullet body.

The grid is indexed ``[iy, ix]`` and centred on the world origin: grid point (ix, iy) sits
at ``x = (ix - (nx - 1) / 2) * cell``, ``y = (iy - (ny - 1) / 2) * cell``, which is how
pybullet lays out a ``GEOM_HEIGHTFIELD`` with ``numHeightfieldRows = nx``.
"""

from __future__ import annotations

import hashlib
import os
import struct
import tempfile
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pybullet

from sa_envs.ugv.heightmap import slope_deg


@dataclass(frozen=True, eq=False)
class Terrain:
    """Heights (m), patch classes (latent ids) and grid spacing ``cell`` (m)."""

    heights: np.ndarray
    patches: np.ndarray
    cell: float

    def __post_init__(self) -> None:
        # private read-only copies: a cached world must not change under its users
        object.__setattr__(self, "heights", np.array(self.heights, dtype=np.float64))
        object.__setattr__(self, "patches", np.array(self.patches, dtype=np.int64))
        if self.cell <= 0:
            raise ValueError(f"cell must be positive, got {self.cell}")
        if self.heights.shape != self.patches.shape or self.heights.ndim != 2:
            raise ValueError(
                f"heights {self.heights.shape} and patches {self.patches.shape} must be the "
                "same 2-D shape"
            )
        self.heights.setflags(write=False)
        self.patches.setflags(write=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    @property
    def half_extent(self) -> np.ndarray:
        """Half the map size (m) in x and y."""
        ny, nx = self.shape
        return np.array([(nx - 1) * self.cell / 2, (ny - 1) * self.cell / 2])

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> bool:
        return bool(np.all(np.abs(np.asarray(xy)[:2]) <= self.half_extent - margin))

    def _index(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest grid indices (iy, ix) of points ``xy`` (..., 2), clamped to the map."""
        xy = np.asarray(xy, dtype=np.float64)
        ny, nx = self.shape
        ix = np.clip(np.rint(xy[..., 0] / self.cell + (nx - 1) / 2), 0, nx - 1).astype(int)
        iy = np.clip(np.rint(xy[..., 1] / self.cell + (ny - 1) / 2), 0, ny - 1).astype(int)
        return iy, ix

    def patch_at(self, xy: np.ndarray) -> np.ndarray | int:
        """Latent id of the surface at ``xy`` (a point or an (..., 2) array of points)."""
        iy, ix = self._index(xy)
        out = self.patches[iy, ix]
        return int(out) if np.ndim(out) == 0 else out

    def height_at(self, xy: np.ndarray) -> float:
        """Ground height at ``xy``, bilinear between grid points."""
        ny, nx = self.shape
        gx = np.clip(xy[0] / self.cell + (nx - 1) / 2, 0, nx - 1.000001)
        gy = np.clip(xy[1] / self.cell + (ny - 1) / 2, 0, ny - 1.000001)
        x0, y0 = int(gx), int(gy)
        fx, fy = gx - x0, gy - y0
        h = self.heights
        top = h[y0, x0] * (1 - fx) + h[y0, x0 + 1] * fx
        bot = h[y0 + 1, x0] * (1 - fx) + h[y0 + 1, x0 + 1] * fx
        return float(top * (1 - fy) + bot * fy)

    @cached_property
    def slopes(self) -> np.ndarray:
        """Slope (degrees) at every grid point."""
        return slope_deg(self.heights, self.cell)

    def slope_at(self, xy: np.ndarray) -> float:
        iy, ix = self._index(xy)
        return float(self.slopes[iy, ix])

    def texture_file(self, colors: np.ndarray) -> str:
        """A TGA image of the patch map (one pixel per grid point), written once to tmp.

        ``colors[k]`` is the RGB (uint8) of class k; the image is laid out so that pybullet
        maps it onto the heightfield the right way round.
        """
        rgb = np.asarray(colors, dtype=np.uint8)[self.patches][:, ::-1]
        img = np.ascontiguousarray(rgb[..., ::-1])  # TGA stores BGR
        key = hashlib.sha1(img.tobytes()).hexdigest()[:16]
        path = os.path.join(tempfile.gettempdir(), f"sa_envs_patches_{key}.tga")
        if not os.path.exists(path):
            ny, nx = self.shape
            header = struct.pack("<BBBHHBHHHHBB", 0, 0, 2, 0, 0, 0, 0, 0, nx, ny, 24, 0x20)
            tmp = f"{path}.{os.getpid()}"
            with open(tmp, "wb") as f:
                f.write(header + img.tobytes())
            os.replace(tmp, path)
        return path

    def spawn(self, client) -> int:
        """Create the terrain as a static pybullet body (friction 1: wheels carry the patch's)."""
        ny, nx = self.shape
        shape = client.createCollisionShape(
            pybullet.GEOM_HEIGHTFIELD,
            meshScale=[self.cell, self.cell, 1.0],
            heightfieldData=self.heights.ravel().tolist(),
            numHeightfieldRows=nx,
            numHeightfieldColumns=ny,
        )
        # pybullet centres the heightfield vertically on (min + max) / 2
        z = (float(self.heights.max()) + float(self.heights.min())) / 2
        body = client.createMultiBody(0, shape, basePosition=[0.0, 0.0, z])
        client.changeDynamics(
            body,
            -1,
            lateralFriction=1.0,
            rollingFriction=0.0,
            spinningFriction=0.0,
            restitution=0.0,
        )
        client.changeVisualShape(body, -1, rgbaColor=[0.45, 0.6, 0.35, 1.0])
        return body
