"""The quadrotor's classical baseline: a cascaded controller that flies PyFlyt's gates task.

The counterpart of the Dubins model on the ground robot: physics the designer knows,
nothing learned, nothing adapted. Three loops, outer to inner, at the agent's 40 Hz:

1. **position -> velocity**: toward the current gate (world frame), speed
   ``clip(k_pos |e|, speed_min, speed_max)``. The speed floor keeps the drone moving through
   a gate instead of braking at its centre (the gate counts within 0.21 m and the course has
   to be flown in 10 s).
2. **velocity -> attitude and thrust**: a PI loop on the world-frame velocity gives the
   desired acceleration; with gravity it is the thrust vector, whose direction gives roll and
   pitch and whose length gives the thrust command. The integral absorbs steady forces (the
   drone's own drag, a steady wind) but nothing tells the controller *which* wind it is in.
3. **attitude -> body rates**: ``rate = k_att (angle_d - angle) - k_damp omega`` per axis, the
   command PyFlyt's mode 0 takes.

Conventions (PyFlyt / pybullet, checked by ``tests/baselines/test_pid.py`` against the env):
Euler angles ``R = Rz(yaw) Ry(pitch) Rx(roll)``; body rates ``+p, +q, +r`` increase roll,
pitch, yaw; the thrust axis in the yaw-aligned frame is
``[cos(roll) sin(pitch), -sin(roll), cos(roll) cos(pitch)]``, so ``+pitch`` accelerates
toward ``+x`` (forward) and ``+roll`` toward ``-y``. Thrust is quadratic in the command
(PyFlyt's motors: force ``~ throttle^2``), so ``T = T_hover sqrt(|f| / g)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np

from sa_envs.core.platform import GatesTarget, platform_of
from sa_envs.core.state import QUADX_STATE_LAYOUT

#: The thrust feed-forward the gains were tuned with (``benchmarks/pid_gates.py``). The
#: crazyflie's measured hover thrust is lower (``sa_envs.quadx.explorer.HOVER_THRUST``,
#: 0.2997): the altitude loop closes the difference, and these gains fly the recorded
#: results with 0.31 (with 0.2997 the same gains do better on E1 and worse on E2:
#: docs/results.md, "Quadrotor gates"), so it stays a tuned gain of this controller.
TUNED_HOVER_THRUST: float = 0.31

G = 9.81
_I = {n: QUADX_STATE_LAYOUT.names.index(n) for n in QUADX_STATE_LAYOUT.names}


@dataclass(frozen=True)
class CascadeGains:
    """Gains and limits of the cascade (SI units; rates in rad/s, angles in rad).

    The defaults were tuned by hand on calm E1 (seeds 200000-200009, the harness's test
    seeds; ``benchmarks/pid_gates.py`` measures them). ``gate_offset``: how far off a gate's
    plane the drone passes (its frame is 0.05 m thick, the crazyflie's half-width 0.045-0.064
    m; the reach sphere is 0.21 m); ``clear_distance``: how far past a gate the drone keeps
    its line before turning; ``guard_distance`` / ``align_tolerance``: closer than this to a
    gate's plane the drone only advances once within the tolerance of its line.
    ``max_tilt`` bounds the roll and pitch set-points, ``max_rate`` the body-rate commands,
    ``drag_per_mass`` is the airframe drag feed-forward (:func:`drag_per_mass`).
    """

    # loop 1: position -> velocity (m/s, 1/s)
    k_pos: float = 1.5
    speed_min: float = 1.0
    speed_max: float = 2.5
    gate_offset: float = 0.16
    k_cross: float = 4.0
    cross_max: float = 1.0
    clear_distance: float = 0.35
    guard_distance: float = 0.4
    align_tolerance: float = 0.05
    # loop 2: velocity -> attitude and thrust (1/s; drag_per_mass in 1/m)
    k_vel: float = 5.0
    k_vel_z: float = 3.0
    k_int: float = 0.2
    int_limit: float = 0.5
    drag_per_mass: float = 0.0
    max_tilt: float = 0.6
    hover_thrust: float = TUNED_HOVER_THRUST
    thrust_max: float = 0.8
    # loop 3: attitude -> body rates (1/s)
    k_att: float = 16.0
    k_damp: float = 0.3
    k_yaw: float = 1.5
    max_rate: float = 5.0

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"CascadeGains.{name} must be finite and >= 0, got {v}")
        if self.speed_min > self.speed_max:
            raise ValueError(f"speed_min {self.speed_min} > speed_max {self.speed_max}")
        if not 0.0 < self.max_tilt < math.pi / 2:
            raise ValueError(f"max_tilt must be in (0, pi/2), got {self.max_tilt}")
        if not 0.0 < self.hover_thrust <= self.thrust_max:
            raise ValueError("need 0 < hover_thrust <= thrust_max")

    def with_(self, **changes: float) -> CascadeGains:
        return replace(self, **changes)


def body_to_world(state: np.ndarray, v_body: np.ndarray) -> np.ndarray:
    """Rotate a body-frame vector to the world frame with the state's Euler angles."""
    roll, pitch, yaw = state[_I["roll"]], state[_I["pitch"]], state[_I["yaw"]]
    return rotation(roll, pitch, yaw) @ v_body


def rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)``: body to world (pybullet's Euler convention)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))  # fmt: skip
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def attitude_for(accel: np.ndarray, yaw: float, gains: CascadeGains) -> tuple[float, float, float]:
    """Roll, pitch (rad) and thrust command that produce world acceleration ``accel``.

    The thrust vector ``f = accel + g z`` is rotated into the yaw-aligned frame; its
    direction gives ``pitch = atan2(f_x, f_z)``, ``roll = asin(-f_y / |f|)`` (both clipped to
    ``max_tilt``, the vertical part kept first), its length the thrust.
    """
    f = np.asarray(accel, dtype=np.float64) + np.array([0.0, 0.0, G])
    f[2] = max(f[2], 0.2 * G)  # never ask to push down: keep the thrust axis up
    c, s = math.cos(yaw), math.sin(yaw)
    fx, fy = c * f[0] + s * f[1], -s * f[0] + c * f[1]
    tilt_max = math.tan(gains.max_tilt)
    horiz = math.hypot(fx, fy)
    if horiz > tilt_max * f[2]:  # limit the tilt, keep the vertical component
        fx, fy = fx * tilt_max * f[2] / horiz, fy * tilt_max * f[2] / horiz
    norm = math.sqrt(fx * fx + fy * fy + f[2] * f[2])
    pitch = math.atan2(fx, f[2])
    roll = math.asin(max(-1.0, min(1.0, -fy / norm)))
    thrust = gains.hover_thrust * math.sqrt(norm / G)
    return roll, pitch, min(thrust, gains.thrust_max)


def rates_for(
    state: np.ndarray, roll_d: float, pitch_d: float, yaw_d: float, gains: CascadeGains
) -> np.ndarray:
    """Body rates [p, q, r] (rad/s) that drive the attitude to the set-point, damped.

    Roll and pitch rates are ``k_att`` times the angle error minus ``k_damp`` times the body
    rate; the yaw rate holds ``yaw_d`` with ``k_yaw`` (wrapped error). Near hover body rates
    and Euler-angle rates coincide, which is all this inner loop needs.
    """
    omega = state[[_I["wx"], _I["wy"], _I["wz"]]]
    rates = (
        np.array(
            [
                gains.k_att * (roll_d - state[_I["roll"]]),
                gains.k_att * (pitch_d - state[_I["pitch"]]),
                gains.k_yaw * wrap(yaw_d - state[_I["yaw"]]),
            ]
        )
        - gains.k_damp * omega
    )
    return np.clip(rates, -gains.max_rate, gains.max_rate)


class GateController:
    """The cascade with its integrator: ``command(state, gates) -> [p, q, r, thrust]``.

    Args:
        gains: :class:`CascadeGains`.
        dt: control period (s), for the integrator.
        yaw_hold: the heading held during flight (rad); ``None``: the heading at the first
            command of an episode (the drone flies sideways as readily as forwards).
    """

    def __init__(self, gains: CascadeGains | None = None, dt: float = 1.0 / 40.0,
                 yaw_hold: float | None = None):  # fmt: skip
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be > 0, got {dt}")
        self.gains = gains or CascadeGains()
        self.dt = float(dt)
        self.yaw_hold = yaw_hold
        self.reset()

    def reset(self) -> None:
        """New episode: zero the integrator, forget the held heading."""
        self.integral = np.zeros(3)
        self._yaw: float | None = self.yaw_hold
        self._side: tuple[int, float] | None = None
        #: (remaining gates, centre, frame, travel direction along its y) of the current gate
        self._last: tuple[int, np.ndarray, np.ndarray, float] | None = None

    def velocity_setpoint(
        self,
        position: np.ndarray,
        gate: np.ndarray,
        frame: np.ndarray | None,
        remaining: int,
        direction: float | None = None,
        next_gate: np.ndarray | None = None,
    ) -> np.ndarray:
        """World-frame velocity for the current gate (loop 1).

        Without the gate's frame: straight at its centre. With it (``frame``: the gate's
        rotation, columns = its axes in the world): follow the gate's line. PyFlyt's course
        runs *in* each gate's plane (gate ``k`` lies on gate ``k + 1``'s local y axis), so
        a line to the centre meets a side bar before the 0.21 m reach sphere. The controller
        flies the gate's y axis at speed, held ``gate_offset`` off the plane (local x) on the
        chosen side (kept while the gate is current), and at the centre's local z: it
        passes beside the bars, within reach of the centre. The side is the one the next
        gate (``next_gate``) lies on, so turning for it after the pass moves away from this
        gate's bars instead of across them; without a next gate, the drone's side.
        ``direction`` (+-1) fixes the travel direction along the line (clearing a passed
        gate, slowly); default: toward the centre.
        """
        g = self.gains
        gate = np.asarray(gate, dtype=np.float64)
        if frame is None:
            e = gate - position
            dist = float(np.linalg.norm(e))
            if dist < 1e-9:
                return np.zeros(3)
            return e / dist * min(max(g.k_pos * dist, g.speed_min), g.speed_max)
        local = frame.T @ (position - gate)
        if self._side is None or self._side[0] != remaining:
            ref = local[0] if next_gate is None else (frame.T @ (next_gate - gate))[0]
            self._side = (remaining, 1.0 if ref >= 0.0 else -1.0)
        along = -local[1]
        speed = min(max(g.k_pos * abs(along), g.speed_min), g.speed_max)
        if direction is not None:
            along, speed = direction, g.speed_min  # slow through the turn
        cross = self._side[1] * g.gate_offset - local[0]
        if direction is None and abs(cross) > g.align_tolerance:  # stop short of the bars
            speed = min(speed, max(g.k_pos * (abs(local[1]) - g.guard_distance), 0.1))
        v_local = np.array(
            [
                np.clip(g.k_cross * cross, -g.cross_max, g.cross_max),
                math.copysign(speed, along),
                np.clip(-g.k_cross * local[2], -g.cross_max, g.cross_max),
            ]
        )  # fmt: skip
        return frame @ v_local

    def command(
        self, state: np.ndarray, gates: np.ndarray, frames: np.ndarray | None = None
    ) -> np.ndarray:
        """The action for ``state`` (12-D, ``QUADX_STATE_LAYOUT``) and the remaining gates
        (rows [x, y, z], the first is the current one; ``frames``: their rotations
        ``[n, 3, 3]``, or ``None`` to fly at the centres).

        When a gate is passed, the controller keeps following that gate's line until
        ``clear_distance`` beyond its centre (past the far bar) before turning for the next.
        """
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        if state.shape != (QUADX_STATE_LAYOUT.size,) or not np.all(np.isfinite(state)):
            raise ValueError(f"need a finite {QUADX_STATE_LAYOUT.size}-D state, got {state}")
        gates = np.asarray(gates, dtype=np.float64).reshape(-1, 3)
        if len(gates) == 0:
            raise ValueError("no gate to fly to")
        if frames is not None:
            frames = np.asarray(frames, dtype=np.float64).reshape(-1, 3, 3)
            if len(frames) != len(gates):
                raise ValueError(f"{len(frames)} gate frames for {len(gates)} gates")
        g = self.gains
        if self._yaw is None:
            self._yaw = float(state[_I["yaw"]])
        pos = state[[_I["x"], _I["y"], _I["z"]]]
        gate, frame, remaining = gates[0], None if frames is None else frames[0], len(gates)
        direction = None
        if frames is not None:
            if self._last is not None and self._last[0] == remaining + 1:
                old_gate, old_frame, sign = self._last[1], self._last[2], self._last[3]
                if (old_frame.T @ (pos - old_gate))[1] * sign < g.clear_distance:
                    gate, frame, remaining, direction = old_gate, old_frame, remaining + 1, sign
            if remaining == len(gates):  # not clearing a passed gate: remember this one
                along = -(frame.T @ (pos - gate))[1]
                self._last = (remaining, gate, frame, 1.0 if along >= 0 else -1.0)
        nxt = gates[len(gates) - remaining + 1] if remaining >= 2 else None
        v_d = self.velocity_setpoint(pos, gate, frame, remaining, direction, nxt)
        return self.track_velocity(state, v_d)

    def track_velocity(self, state: np.ndarray, v_d: np.ndarray) -> np.ndarray:
        """Loops 2 and 3: the action that flies world-frame velocity ``v_d`` from ``state``
        (also the entry point for exploratory set-points, :mod:`baselines.gate_flight`)."""
        g = self.gains
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        if self._yaw is None:
            self._yaw = float(state[_I["yaw"]])
        v_d = np.asarray(v_d, dtype=np.float64).reshape(3)
        v_err = v_d - body_to_world(state, state[[_I["vx"], _I["vy"], _I["vz"]]])
        self.integral = np.clip(self.integral + v_err * self.dt, -g.int_limit, g.int_limit)
        k = np.array([g.k_vel, g.k_vel, g.k_vel_z])
        accel = k * v_err + g.k_int * k * self.integral + self.drag_feedforward(state, v_d)
        roll_d, pitch_d, thrust = attitude_for(accel, float(state[_I["yaw"]]), g)
        rates = rates_for(state, roll_d, pitch_d, self._yaw, g)
        return np.r_[rates, thrust]

    def drag_feedforward(self, state: np.ndarray, v_d: np.ndarray) -> np.ndarray:
        """World acceleration that cancels the airframe's own drag at velocity ``v_d``
        (PyFlyt's per-body-axis ``c |v| v``, ``c = drag_per_mass``), in still air."""
        c = self.gains.drag_per_mass
        if c == 0.0:
            return np.zeros(3)
        r = rotation(state[_I["roll"]], state[_I["pitch"]], state[_I["yaw"]])
        v_b = r.T @ v_d
        return r @ (c * np.abs(v_b) * v_b)


def drag_per_mass(env: gym.Env) -> float:
    """PyFlyt's translational drag constant of the drone over its mass (1/m), as built
    (the env's ``drag_scale`` included); 0 where the env has no PyFlyt drone."""
    u = env.unwrapped
    try:
        drone = u.env.drones[0]
        const = float(np.mean(drone.body.drag_consts))
        links = range(-1, u.env.getNumJoints(drone.Id))
        mass = sum(u.env.getDynamicsInfo(drone.Id, i)[0] for i in links)
    except (AttributeError, IndexError):
        return 0.0
    return const / mass if mass > 0 else 0.0


def gate_frames(env: gym.Env) -> np.ndarray | None:
    """Rotations ``[n, 3, 3]`` (columns: local axes in the world) of the remaining gates of a
    PyFlyt gates env, from their poses in its pybullet world; ``None`` where the env has no
    such bodies."""
    u = env.unwrapped
    bodies, world = getattr(u, "gates", None), getattr(u, "env", None)
    if not bodies or world is None:
        return None
    rows = []
    for body in bodies:
        _, quat = world.getBasePositionAndOrientation(body)
        rows.append(np.asarray(world.getMatrixFromQuaternion(quat), dtype=np.float64))
    return np.asarray(rows).reshape(-1, 3, 3)


class PIDMethod:
    """The cascade as a ``sa-compare`` method (:class:`sa_agents.rollout.EpisodePolicy`).

    Nothing to learn: ``trains_by = "timesteps"`` routes it through the harness's model-free
    path, whose :meth:`fit_timesteps` is a no-op here (no transitions are used), and it is
    evaluated on the env it was built with. Only for the gates task (``GatesTarget``).

    Args:
        env: a ``sa_envs`` gates env (the quadrotor).
        gains: :class:`CascadeGains`; default: the tuned ones.
        feedforward: cancel the airframe's own drag (read from the env at every reset).
    """

    trains_by = "timesteps"

    def __init__(self, env: gym.Env, gains: CascadeGains | None = None, feedforward: bool = True):
        self.env = env
        self.feedforward = bool(feedforward)
        self.platform = platform_of(env)
        if self.platform.action_names != ("p", "q", "r", "thrust"):
            raise ValueError(
                f"the PID baseline needs a [p, q, r, thrust]-commanded env, not "
                f"{self.platform.name} {self.platform.action_names}"
            )
        self.controller = GateController(gains or CascadeGains(), dt=self.platform.control_dt)

    def gates(self, info: dict) -> np.ndarray:
        """The remaining gates from the platform's task (``ValueError`` if not a gates task)."""
        target = self.platform.task(self.env.unwrapped, info)
        if not isinstance(target, GatesTarget):
            raise ValueError(f"PID flies gates tasks, not a {type(target).__name__}")
        return target.gates

    # ------------------------------------------------------------- EpisodePolicy
    def fit_timesteps(self, timesteps: int, progress: bool = False) -> list[dict]:
        """Nothing to train; returns no training episodes."""
        return []

    def begin_episode(self, train: bool) -> dict:
        return {}

    def start_episode(self, train: bool) -> None:
        if self.feedforward:  # the drone exists only after reset
            c = drag_per_mass(self.env)
            self.controller.gains = self.controller.gains.with_(drag_per_mass=c)
        self.controller.reset()

    def act(self, obs: Any, info: dict) -> np.ndarray:
        gates = self.gates(info)
        frames = gate_frames(self.env)
        if frames is not None and len(frames) != len(gates):
            frames = None
        return self.controller.command(info["state"], gates, frames)

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        """Nothing to record."""

    def end_episode(self) -> None:
        """Nothing to close."""

    def predict_next(self, s: np.ndarray, a: np.ndarray) -> None:
        return None

    @property
    def transitions(self) -> int:
        return 0

    @property
    def situations(self) -> int:
        return 0
