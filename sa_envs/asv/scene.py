"""What the camera sees of the lake: a patch of water tiles that follow the wave field.

Only for ``render_mode="rgb_array"`` / ``"human"``: the tiles are visual-only bodies (no collision
shape, mass 0), created on the first render after a reset, so they never touch the physics and a
rendered episode is step-for-step identical to an unrendered one. Each render moves them to the
surface height at their centres and tilts them to the local slope (finite differences over the
grid), on a world-fixed grid around the boat so the water does not slide along with it.
"""

from __future__ import annotations

import numpy as np

from sa_envs.asv.waves import WaveField


class WaterSurface:
    """``n x n`` tiles of side ``spacing`` (m) drawn around a centre point."""

    def __init__(self, client, n: int = 15, spacing: float = 0.5):
        self.client = client
        self.n = int(n)
        self.spacing = float(spacing)
        half = [spacing / 2 * 1.02, spacing / 2 * 1.02, 0.01]  # slight overlap: no gaps
        shape = client.createVisualShape(
            client.GEOM_BOX, halfExtents=half, rgbaColor=[0.2, 0.45, 0.8, 1.0]
        )
        # One call for all tiles (pybullet's batchPositions): ~20x faster than one per tile.
        ids = client.createMultiBody(
            baseMass=0,
            baseVisualShapeIndex=shape,
            batchPositions=[[0.0, 0.0, -1.0]] * (self.n * self.n),
        )
        self.tiles = list(ids) if isinstance(ids, (list, tuple)) else [ids]
        offsets = (np.arange(self.n) - (self.n - 1) / 2) * self.spacing
        gx, gy = np.meshgrid(offsets, offsets, indexing="ij")
        self._offsets = np.stack([gx.ravel(), gy.ravel()], axis=1)

    def update(self, waves: WaveField, t: float, centre: np.ndarray) -> None:
        """Place the tiles on the surface ``waves`` at time ``t`` around ``centre`` (x, y)."""
        origin = np.round(np.asarray(centre[:2]) / self.spacing) * self.spacing
        xy = self._offsets + origin
        h = waves.sample(xy, t)[0].reshape(self.n, self.n)
        dhdx, dhdy = np.gradient(h, self.spacing)
        # Tile normal (-dh/dx, -dh/dy, 1): pitch about y by atan(dh/dx), roll about x by
        # -atan(dh/dy).
        pitch = -np.arctan(dhdx).ravel()
        roll = np.arctan(dhdy).ravel()
        c = self.client
        for i, body in enumerate(self.tiles):
            orn = c.getQuaternionFromEuler([float(roll[i]), float(pitch[i]), 0.0])
            c.resetBasePositionAndOrientation(
                body, [float(xy[i, 0]), float(xy[i, 1]), float(h.flat[i]) - 0.01], orn
            )
