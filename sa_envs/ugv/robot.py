"""The skid-steer Jackal in pybullet: loading, wheel commands, per-wheel surface, state.

Commands become wheel speed targets by the skid-steer kinematics
``w_left/right = (v -/+ omega * chi * track / 2) / r``; ``chi`` plays the role of
``wheel_separation_multiplier`` in Clearpath's jackal_control (1.5 on the real robot) and is
calibrated for this model (``chi = 3``) so that an in-place turn on flat concrete follows
the commanded yaw rate on average; the turn sticks and slips (each surface's turn:
``benchmarks/condition_effects.py``, ``docs/results.md``). Front and rear wheels of a
side are geared together (the Jackal drives each side as one motor), and pybullet's velocity
motors track the targets under the torque that a DC motor can give at the wheel's speed
(:func:`motor_torque_limit`, recomputed every physics substep). So the robot reaches the
command only while the motors and the ground can take it: slopes, low friction, high rolling
resistance and the skid of a turn show up as slip, stall or tipping, never as scaled actions.

Proprioception, as the Jackal's motor driver reports it (``jackal_msgs/Feedback``: measured
velocity and current per side): each control step :class:`MotorReadings` holds the mean wheel
speed (rad/s, the encoder travel over the step / dt) and the mean motor effort (wheel torque,
N m, summed over the side's two wheels) of the left and right side.

Known limit: Bullet's friction is not exactly isotropic; the in-place yaw rate for a 1 rad/s
command varies with the world heading between ~0.82 (22-45 deg) and ~1.0 (axis-aligned).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources

import numpy as np
import pybullet

WHEEL_RADIUS = 0.098
TRACK = 0.376
WHEELBASE = 0.262
SKID_SLIP_MULTIPLIER = 3.0
MAX_SPEED = 2.0
"""m/s: the Jackal's top speed (Clearpath datasheet), taken as the motors' no-load speed."""
NO_LOAD_WHEEL_SPEED = MAX_SPEED / WHEEL_RADIUS
"""rad/s (20.4): wheel speed at which a motor's driving torque reaches zero."""
STALL_TORQUE = 4.0
"""N m per wheel at standstill. A DC motor's driving torque falls linearly from here to zero
at the no-load speed (:func:`motor_torque_limit`): 2 N m left at 1 m/s, 2.2 N m at the wheel
speed of a full-rate turn on the spot, which is what a turn on the spot on dry concrete takes
(Coulomb skid: mu N a r / sqrt(a^2 + b^2) per wheel, a = wheelbase / 2, b = track / 2).
Clearpath publishes no wheel torque; 4 N m at stall holds the Jackal on any slope its tyres
can hold and a full-torque start does not pull a wheelie (at 6 N m it flips backwards on a
25 deg concrete climb)."""
CHASSIS_FRICTION = 0.5
GEAR_RATIO = -1.0
TYRE_STIFFNESS = 1.0e4
"""N/m: ~4 mm tyre deflection under the Jackal's weight. The chassis is rigid (no suspension,
like the real robot); without this compliance it rests on two diagonal wheels on any twisted
patch of ground and cannot skid-turn there."""
TYRE_DAMPING = 300.0

WHEEL_JOINTS = (
    "front_left_wheel_joint",
    "front_right_wheel_joint",
    "rear_left_wheel_joint",
    "rear_right_wheel_joint",
)
_LEFT = np.array([1.0, 0.0, 1.0, 0.0])


def urdf_path() -> str:
    return str(resources.files("sa_envs") / "assets" / "jackal.urdf")


def wheel_targets(v: float, omega: float) -> np.ndarray:
    """Wheel angular speed targets (rad/s) in ``WHEEL_JOINTS`` order, within the motors'
    no-load speed."""
    half = omega * SKID_SLIP_MULTIPLIER * TRACK / 2
    left, right = (v - half) / WHEEL_RADIUS, (v + half) / WHEEL_RADIUS
    targets = _LEFT * left + (1 - _LEFT) * right
    return np.clip(targets, -NO_LOAD_WHEEL_SPEED, NO_LOAD_WHEEL_SPEED)


def motor_torque_limit(speed: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Largest torque (N m) each wheel's motor can apply now, at wheel speed ``speed``.

    Driving (the controller pushes the wheel faster in its direction of motion): the DC
    motor line ``STALL_TORQUE * (1 - |speed| / NO_LOAD_WHEEL_SPEED)``, zero beyond the
    no-load speed. Braking or reversing (the target is slower or the other way): the full
    stall torque, as a driver shorting or reversing the motor can.
    """
    speed, target = np.asarray(speed, dtype=np.float64), np.asarray(target, dtype=np.float64)
    driving = (speed * target > 0) & (np.abs(target) > np.abs(speed))
    line = STALL_TORQUE * np.clip(1.0 - np.abs(speed) / NO_LOAD_WHEEL_SPEED, 0.0, 1.0)
    return np.where(driving, line, STALL_TORQUE)


@dataclass
class MotorReadings:
    """Per-side encoder speed (rad/s) and motor effort (N m at the wheels), averaged over the
    physics substeps of one control step; left = front-left + rear-left wheels."""

    wheel_speed: np.ndarray = field(default_factory=lambda: np.zeros(2))
    effort: np.ndarray = field(default_factory=lambda: np.zeros(2))


class Jackal:
    """One Jackal body in a pybullet client."""

    def __init__(self, client, position: np.ndarray, yaw: float):
        self.client = client
        orn = client.getQuaternionFromEuler([0.0, 0.0, float(yaw)])
        self.body = client.loadURDF(
            urdf_path(),
            [float(p) for p in position],
            orn,
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
        )
        names = {
            client.getJointInfo(self.body, j)[1].decode(): j
            for j in range(client.getNumJoints(self.body))
        }
        self.wheels = [names[n] for n in WHEEL_JOINTS]
        # free-spinning joints: no default motor, no joint damping
        client.setJointMotorControlArray(
            self.body, self.wheels, pybullet.VELOCITY_CONTROL, forces=[0.0] * 4
        )
        for j in self.wheels:
            client.changeDynamics(
                self.body,
                j,
                linearDamping=0.0,
                angularDamping=0.0,
                contactStiffness=TYRE_STIFFNESS,
                contactDamping=TYRE_DAMPING,
            )
        # front and rear wheels of a side turn together, as on the Jackal's per-side drive
        for front, rear in ((self.wheels[0], self.wheels[2]), (self.wheels[1], self.wheels[3])):
            gear = client.createConstraint(
                self.body,
                front,
                self.body,
                rear,
                pybullet.JOINT_GEAR,
                [0, 1, 0],
                [0, 0, 0],
                [0, 0, 0],
            )
            client.changeConstraint(gear, gearRatio=GEAR_RATIO, maxForce=1000.0)
        client.changeDynamics(
            self.body,
            -1,
            lateralFriction=CHASSIS_FRICTION,
            linearDamping=0.0,
            angularDamping=0.0,
        )
        self._surface: list[tuple[float, float] | None] = [None] * 4
        self._targets = np.zeros(4)

    def command(self, v: float, omega: float) -> None:
        """Set the wheel velocity targets for (v m/s, omega rad/s); applied by :meth:`drive`."""
        self._targets = wheel_targets(v, omega)

    def wheel_states(self) -> tuple[np.ndarray, np.ndarray]:
        """Wheel speeds (rad/s) and the torques (N m) their motors applied in the last
        physics substep, in ``WHEEL_JOINTS`` order."""
        states = self.client.getJointStates(self.body, self.wheels)
        return np.array([s[1] for s in states]), np.array([s[3] for s in states])

    def drive(self, speed: np.ndarray) -> None:
        """Hold the wheel targets with the torque the motors have at wheel speeds ``speed``
        (call before every physics substep)."""
        self.client.setJointMotorControlArray(
            self.body,
            self.wheels,
            pybullet.VELOCITY_CONTROL,
            targetVelocities=self._targets.tolist(),
            forces=motor_torque_limit(speed, self._targets).tolist(),
        )

    def wheel_xy(self) -> np.ndarray:
        """World (x, y) of each wheel centre, (4, 2)."""
        states = self.client.getLinkStates(self.body, self.wheels)
        return np.array([s[0][:2] for s in states])

    def set_surfaces(self, friction: np.ndarray, rolling_resistance: np.ndarray) -> None:
        """Give each wheel the contact friction and rolling resistance of the ground under it."""
        for k, j in enumerate(self.wheels):
            surf = (float(friction[k]), float(rolling_resistance[k]))
            if surf != self._surface[k]:
                self.client.changeDynamics(
                    self.body,
                    j,
                    lateralFriction=surf[0],
                    rollingFriction=surf[1] * WHEEL_RADIUS,
                )
                self._surface[k] = surf

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Base position and rotation matrix (body -> world)."""
        pos, orn = self.client.getBasePositionAndOrientation(self.body)
        rot = np.array(self.client.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.array(pos), rot

    def state(self) -> np.ndarray:
        """[x, y, z, roll, pitch, yaw, vx, vy, vz, wx, wy, wz], velocities in the body frame."""
        c = self.client
        pos, orn = c.getBasePositionAndOrientation(self.body)
        lin, ang = c.getBaseVelocity(self.body)
        rot = np.array(c.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.concatenate(
            [pos, c.getEulerFromQuaternion(orn), rot.T @ np.array(lin), rot.T @ np.array(ang)]
        ).astype(np.float64)

    def tilt_deg(self) -> float:
        """Angle (degrees) between the body's up axis and the world's."""
        _, rot = self.pose()
        return float(np.degrees(np.arccos(np.clip(rot[2, 2], -1.0, 1.0))))
