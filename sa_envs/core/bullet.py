"""One pybullet client per environment (never the global connection), plus a headless camera.

``BulletSim`` owns a :class:`pybullet_utils.bullet_client.BulletClient`; environments build
their world on ``sim.client`` and call :meth:`BulletSim.reset` to wipe it completely, so a
seeded reset always starts from the same simulation state.

:func:`camera_image` renders any client (PyFlyt's ``Aviary`` included) with TinyRenderer,
which needs no display. :func:`quiet_stdout` hides what pybullet prints from C when a client
connects (``argv[0]=``), which otherwise lands in every log at every reset.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers (pybullet prints with ``printf``); no-op where libc is absent."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):
        pass


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send stdout, both Python's ``sys.stdout`` and the C-level file descriptor 1, to
    ``os.devnull`` inside the block, restoring both afterwards (also on error).

    File descriptor 1 is process-wide: another thread's output during the block (a client
    connecting takes milliseconds) is dropped too. stderr is left alone.
    """
    fd = 1
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        try:
            saved = os.dup(fd)
        except OSError:  # no fd 1 at all (e.g. a detached process): only Python's is muted
            yield
            return
        try:
            sys.stdout.flush()
            _flush_c_stdio()
            os.dup2(devnull.fileno(), fd)
            yield
        finally:
            _flush_c_stdio()  # what was printed in the block goes to devnull, not later
            os.dup2(saved, fd)
            os.close(saved)


def camera_image(
    client: Any,
    eye: Sequence[float],
    target: Sequence[float],
    width: int,
    height: int,
    fov: float = 60.0,
) -> np.ndarray:
    """An RGB frame (height, width, 3) uint8 from ``eye`` looking at ``target`` (z up),
    rendered by TinyRenderer through ``client`` (any pybullet client; works headless)."""
    view = client.computeViewMatrix(
        cameraEyePosition=[float(v) for v in eye],
        cameraTargetPosition=[float(v) for v in target],
        cameraUpVector=[0.0, 0.0, 1.0],
    )
    return _image(client, view, width, height, fov)


def _image(client: Any, view: Sequence[float], width: int, height: int, fov: float) -> np.ndarray:
    proj = client.computeProjectionMatrixFOV(
        fov=fov, aspect=width / height, nearVal=0.05, farVal=200.0
    )
    _, _, rgba, _, _ = client.getCameraImage(
        width, height, viewMatrix=view, projectionMatrix=proj, renderer=pybullet.ER_TINY_RENDERER
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


class BulletSim:
    """A pybullet world: client, time step, gravity and an ``rgb_array`` camera."""

    def __init__(self, timestep: float, gui: bool = False, gravity: float = -9.81):
        if timestep <= 0:
            raise ValueError(f"timestep must be positive, got {timestep}")
        self.timestep = float(timestep)
        self.gravity = float(gravity)
        self.gui = gui
        with quiet_stdout():
            self.client = BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        self.reset()

    def reset(self) -> None:
        """Remove every body and restore the physics settings (a full, deterministic reset)."""
        c = self.client
        c.resetSimulation()
        c.setTimeStep(self.timestep)
        c.setGravity(0.0, 0.0, self.gravity)
        c.setPhysicsEngineParameter(deterministicOverlappingPairs=1)

    @property
    def client_id(self) -> int:
        """pybullet's id of this world's connection, for direct ``pybullet.f(...,
        physicsClientId=...)`` calls in hot loops (``BulletClient.__getattr__`` costs ~3 us a
        call). The one place that reads BulletClient's private ``_client``."""
        return int(self.client._client)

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
        return _image(c, view, width, height, 60.0)

    def close(self) -> None:
        try:
            self.client.disconnect()
        except pybullet.error:
            pass
