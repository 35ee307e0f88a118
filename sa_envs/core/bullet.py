"""One pybullet client per environment (never the global connection), plus a headless camera.

``BulletSim`` owns a :class:`pybullet_utils.bullet_client.BulletClient`; environments build
their world on ``sim.client`` and call :meth:`BulletSim.reset` to wipe it completely, so a
seeded reset always starts from the same simulation state.
"""

from __future__ import annotations

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient


class BulletSim:
    """A pybullet world: client, time step, gravity and an ``rgb_array`` camera."""

    def __init__(self, timestep: float, gui: bool = False, gravity: float = -9.81):
        if timestep <= 0:
            raise ValueError(f"timestep must be positive, got {timestep}")
        self.timestep = float(timestep)
        self.gravity = float(gravity)
        self.gui = gui
        self.client = BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        self.reset()

    def reset(self) -> None:
        """Remove every body and restore the physics settings (a full, deterministic reset)."""
        c = self.client
        c.resetSimulation()
        c.setTimeStep(self.timestep)
        c.setGravity(0.0, 0.0, self.gravity)
        c.setPhysicsEngineParameter(deterministicOverlappingPairs=1)

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.client.stepSimulation()

    def render(
        self,
        target: np.ndarray,
        distance: float = 4.0,
        yaw: float = 45.0,
        pitch: float = -30.0,
        width: int = 320,
        height: int = 240,
    ) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from TinyRenderer, which works headless."""
        c = self.client
        view = c.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[float(v) for v in target],
            distance=distance,
            yaw=yaw,
            pitch=pitch,
            roll=0.0,
            upAxisIndex=2,
        )
        proj = c.computeProjectionMatrixFOV(
            fov=60.0, aspect=width / height, nearVal=0.05, farVal=200.0
        )
        _, _, rgba, _, _ = c.getCameraImage(
            width, height, viewMatrix=view, projectionMatrix=proj,
            renderer=pybullet.ER_TINY_RENDERER,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def close(self) -> None:
        try:
            self.client.disconnect()
        except pybullet.error:
            pass
