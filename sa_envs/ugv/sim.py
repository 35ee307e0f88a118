"""The UGV physics: one terrain, its obstacles and a Jackal in a :class:`BulletSim`.

Rates: control at ``CONTROL_HZ`` = 10 Hz; each control step runs ``PHYSICS_HZ / CONTROL_HZ``
= 10 pybullet substeps of 0.01 s (100 Hz physics) with Bullet's cone friction and 20 solver
iterations. Once per control step the surface class under each wheel is looked up and
written to that wheel's contact friction and rolling resistance; nothing scales the action.
Before every substep the motors get the torque limit of their current speed
(:meth:`~sa_envs.ugv.robot.Jackal.drive`); the wheel speeds and torques seen over the step
are averaged per side into :attr:`UGVSim.motors` (the encoder and motor-current readings).
"""

from __future__ import annotations

import numpy as np
import pybullet

from sa_envs.core.bullet import BulletSim
from sa_envs.ugv.robot import WHEEL_RADIUS, Jackal, MotorReadings
from sa_envs.ugv.surfaces import TERRAIN_CLASSES
from sa_envs.ugv.terrain import Terrain

CONTROL_HZ = 10
PHYSICS_HZ = 100
SOLVER_ITERATIONS = 20
"""Bullet's default is 50; on the sanity manoeuvres 20 matches 240 Hz / 50 iterations within
a few percent, at about twice the speed."""
SETTLE_S = 0.3
"""Simulated seconds the robot settles, brakes on, after being dropped at its start."""
FLIP_TILT_DEG = 60.0
"""Tilt of the body's up axis beyond which the robot has tipped over (past the Jackal's
static tipping angle, ~55 deg, so it cannot recover)."""
OBSTACLE_HEIGHT = 1.0
PATCH_COLORS = np.array(
    [[150, 150, 150], [70, 150, 60], [175, 150, 115], [105, 75, 45], [205, 125, 35]],
    dtype=np.uint8,
)
"""Render colours of concrete, grass, gravel, mud, wet leaves (rendering only)."""

_FRICTION = np.array([c.params["friction"] for c in TERRAIN_CLASSES])
_ROLLING = np.array([c.params["rolling_resistance"] for c in TERRAIN_CLASSES])


def _per_side(per_wheel: np.ndarray) -> np.ndarray:
    """Sum of (FL, FR, RL, RR) values per side: [left, right]."""
    return np.array([per_wheel[0] + per_wheel[2], per_wheel[1] + per_wheel[3]])


class UGVSim:
    """Builds the world on every :meth:`reset` (a full pybullet reset) and steps it."""

    def __init__(self, terrain: Terrain, gui: bool = False, textured: bool = False):
        self.terrain = terrain
        self.textured = textured
        self.bullet = BulletSim(1.0 / PHYSICS_HZ, gui=gui)
        self.substeps = PHYSICS_HZ // CONTROL_HZ
        self.dt = 1.0 / CONTROL_HZ
        self.robot: Jackal | None = None
        self.wheel_latents = np.zeros(4, dtype=np.int64)
        self.motors = MotorReadings()
        #: A surface class that replaces the terrain's under every wheel (``None``: the
        #: terrain's own); set only by the privileged simulator's nominal world
        #: (:mod:`sa_envs.ugv.simulator`).
        self.surface_override: int | None = None

    @property
    def client(self):
        return self.bullet.client

    def reset(self, start_xy: np.ndarray, yaw: float, obstacles: np.ndarray | None = None) -> None:
        """Wipe the simulation, rebuild terrain and obstacles, drop the robot and let it settle."""
        self.bullet.reset()
        c = self.client
        c.setPhysicsEngineParameter(enableConeFriction=1, numSolverIterations=SOLVER_ITERATIONS)
        ground = self.terrain.spawn(c)
        if self.textured:
            tex = c.loadTexture(self.terrain.texture_file(PATCH_COLORS))
            c.changeVisualShape(ground, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1])
        for x, y, r in np.zeros((0, 3)) if obstacles is None else obstacles:
            self._spawn_obstacle(x, y, r)
        self.robot = Jackal(c, self._drop_position(np.asarray(start_xy)[:2]), float(yaw))
        self.robot.command(0.0, 0.0)
        self._apply_surfaces()
        self._run(int(SETTLE_S * PHYSICS_HZ))

    def _drop_position(self, xy: np.ndarray) -> np.ndarray:
        """Base position just above the highest ground under the robot's footprint."""
        offsets = [(dx, dy) for dx in (-0.25, 0.0, 0.25) for dy in (-0.25, 0.0, 0.25)]
        ground = max(self.terrain.height_at(xy + np.array(o)) for o in offsets)
        return np.array([xy[0], xy[1], ground + WHEEL_RADIUS + 0.05])

    def _spawn_obstacle(self, x: float, y: float, r: float) -> None:
        c, h = self.client, OBSTACLE_HEIGHT
        col = c.createCollisionShape(pybullet.GEOM_CYLINDER, radius=r, height=h)
        vis = c.createVisualShape(
            pybullet.GEOM_CYLINDER, radius=r, length=h, rgbaColor=[0.5, 0.5, 0.55, 1]
        )
        z = self.terrain.height_at(np.array([x, y]))
        c.createMultiBody(0, col, vis, basePosition=[x, y, z + h / 2 - 0.2])

    def step(self, v: float, omega: float) -> None:
        """One control step: surfaces under the wheels, wheel targets, physics substeps."""
        if self.robot is None:
            raise RuntimeError("UGVSim.step() called before reset()")
        self._apply_surfaces()
        self.robot.command(v, omega)
        self._run(self.substeps)

    def _run(self, substeps: int) -> None:
        """Physics substeps under the motor model; the readings average the substeps."""
        assert self.robot is not None
        speed_sum, torque_sum = np.zeros(4), np.zeros(4)
        speed, _ = self.robot.wheel_states()
        for _ in range(substeps):
            self.robot.drive(speed)
            self.bullet.step(1)
            speed, torque = self.robot.wheel_states()
            speed_sum += speed
            torque_sum += torque
        self.motors = MotorReadings(
            wheel_speed=_per_side(speed_sum) / (2 * substeps),
            effort=_per_side(torque_sum) / substeps,
        )

    def _apply_surfaces(self) -> None:
        assert self.robot is not None
        if self.surface_override is None:
            ids = np.asarray(self.terrain.patch_at(self.robot.wheel_xy()), dtype=np.int64)
        else:
            ids = np.full(4, self.surface_override, dtype=np.int64)
        self.robot.set_surfaces(_FRICTION[ids], _ROLLING[ids])
        self.wheel_latents = ids

    def state(self) -> np.ndarray:
        """The robot's state in :data:`~sa_envs.core.state.UGV_STATE_LAYOUT` order: body
        pose and velocities, then per-side wheel speeds and torques of the last step."""
        assert self.robot is not None
        return np.concatenate([self.robot.state(), self.motors.wheel_speed, self.motors.effort])

    def flipped(self) -> bool:
        assert self.robot is not None
        return self.robot.tilt_deg() > FLIP_TILT_DEG

    def render(self, state: np.ndarray) -> np.ndarray:
        """A chase-camera RGB image behind the robot."""
        yaw_deg = float(np.degrees(state[5])) - 90.0
        return self.bullet.render(state[:3], distance=3.0, yaw=yaw_deg, pitch=-25.0)

    def follow(self, state: np.ndarray) -> None:
        """Point the GUI camera at the robot (``render_mode="human"``)."""
        self.client.resetDebugVisualizerCamera(
            3.0, float(np.degrees(state[5])) - 90.0, -25.0, state[:3].tolist()
        )

    def close(self) -> None:
        self.bullet.close()
