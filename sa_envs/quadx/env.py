"""PyFlyt's QuadX gates task under hidden, switching wind (the paper's quadrotor study).

Built on :class:`PyFlyt.gym_envs.quadx_envs.quadx_gates_env.QuadXGatesEnv`; gate generation,
reward and termination are PyFlyt's, unchanged. What this subclass changes, and why:

- **Wind, registered at every reset.** PyFlyt rebuilds its ``Aviary`` (a fresh pybullet world
  with no wind) inside ``begin_reset``, so :meth:`reset` is overridden to register one
  :class:`~sa_envs.quadx.wind.SwitchableWind` on the new Aviary *before* ``end_reset``'s
  settle steps. PyFlyt's ``reset`` calls ``super().begin_reset(...)``, which would bypass an
  overridden ``begin_reset``, so the override is of ``reset`` and ``begin_reset`` is PyFlyt's.
- **Hidden switching.** A :class:`~sa_envs.core.latent.SwitchingSchedule`, seeded by the
  env's ``np_random``, picks which wind condition is active and switches it after a random
  number of agent steps (each switch to a different condition).
- **Drag scale.** PyFlyt's body drag is ``F = -0.5 * rho * Cd * A * |v_rel| * v_rel`` per body
  axis, with ``v_rel`` the air-relative velocity in the body frame and, for the crazyflie,
  ``0.5 * 1.225 * 3.0 * 4e-4 = 7.35e-4 N s^2/m^2``. With that constant the paper's winds
  move the 27 g drone by only ~0.02-0.18 m/s^2, below the ~0.2 m/s^2 step-to-step noise of
  PyFlyt's motor model. ``drag_scale``
  multiplies this translational drag constant (the wind force *and* the drone's own air
  drag, since both come from the same relative-velocity term); rotational damping is not
  changed. ``drag_scale=1`` gives PyFlyt's raw constants. ``benchmarks/quadx_wind_effects.py``
  measures the effect of each condition (``docs/results.md``, "Quadrotor wind effects").
- **Flat observation.** PyFlyt's Dict/Sequence observation cannot be used by SB3; the
  observation here is a float32 ``Box(15)``: the 12-D state (layout
  :data:`~sa_envs.core.state.QUADX_STATE_LAYOUT`, PyFlyt's frames: angular and linear
  velocities in the body frame, Euler angles and position in the world frame) followed by
  the next gate's position relative to the drone, in the body frame (PyFlyt's
  ``target_deltas[0]``).
- **Fixes for PyFlyt 0.29.0.** The gate URDF path (``gym_envs/models/`` does not exist; the
  file is ``PyFlyt/models/race_gate.urdf``); gate colouring through the env's own pybullet
  client instead of the global one (which points at whichever world was opened first); the
  drone camera is off unless asked for (it costs ~10x in speed and is not in the
  observation); pybullet's start-up output (``argv[0]=`` and PyFlyt's escape sequence) is
  silenced at every reset.
- **Rendering.** ``rgb_array`` is a chase camera (TinyRenderer through the env's own
  client, headless) behind the drone, looking past it at the next gate; PyFlyt's frame came
  from the drone's own camera and showed only the floor. ``human`` opens PyFlyt's GUI where
  a display exists and otherwise warns and runs headless (pybullet's GUI without a display
  kills Python), see :mod:`sa_envs.core.display`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import pybullet
import PyFlyt
from gymnasium import spaces
from PyFlyt.gym_envs.quadx_envs.quadx_gates_env import QuadXGatesEnv

from sa_envs.core.bullet import camera_image, quiet_stdout
from sa_envs.core.control import checked_action
from sa_envs.core.display import gui_for
from sa_envs.core.latent import ConditionSet, SwitchingSchedule
from sa_envs.core.options import checked_options
from sa_envs.core.state import QUADX_STATE_LAYOUT
from sa_envs.quadx.platform import QUADX
from sa_envs.quadx.scenarios import SCENARIOS
from sa_envs.quadx.wind import SwitchableWind, make_field

#: Default multiplier on PyFlyt's translational drag constant: the smallest of the scales
#: tried (1, 5, 10, 15, 20) at which every wind condition moves the mean per-step
#: acceleration under a hover-ish action by more than one nominal step-to-step noise width,
#: so that every condition is felt (``benchmarks/quadx_wind_effects.py``).
DEFAULT_DRAG_SCALE: float = 20.0

GATE_URDF: str = os.path.join(os.path.dirname(PyFlyt.__file__), "models", "race_gate.urdf")

#: Observation entries: the 12-D state, then the next gate in the body frame.
OBS_NAMES: tuple[str, ...] = (*QUADX_STATE_LAYOUT.names, "gate_dx", "gate_dy", "gate_dz")

#: The only ``reset(options=...)`` key: the first wind condition of the episode.
RESET_OPTIONS: frozenset[str] = frozenset({"condition"})

#: Chase camera: this far behind the drone (m, horizontally), this high above it, looking at
#: a point this far ahead of it towards the next gate; 60 deg field of view.
CHASE_BACK, CHASE_UP, CHASE_AHEAD = 1.2, 0.45, 1.5


class QuadXGatesWindEnv(QuadXGatesEnv):
    """Fly through five gates while the wind switches, unannounced, between conditions.

    Args:
        scenario: ``"E1"``, ``"E2"`` or ``"E3"`` (see :mod:`sa_envs.quadx.scenarios`).
        drag_scale: multiplier (>= 0) on PyFlyt's translational body-drag constant.
        switch_interval: ``(low, high)`` agent steps between switches; default: the scenario's.
        initial_condition: index or name of the first condition of every episode; default:
            drawn from the seeded generator. ``reset(options={"condition": ...})`` overrides
            it for one episode.
        use_camera: attach PyFlyt's drone camera (not part of the observation; slow).
        Other arguments are PyFlyt's ``QuadXGatesEnv`` arguments. Flight mode is fixed to 0
        (body rates and thrust) and angles are Euler angles.

    Actions: float32 ``[p, q, r, T]`` (body rates in rad/s within ``[-pi, pi]``, thrust in
    ``[0, 0.8]``), as in PyFlyt. Out-of-bounds actions are clipped to the box; an action with
    a NaN or infinite entry raises ``ValueError``.

    ``info`` keeps PyFlyt's entries (``out_of_bounds``, ``collision``, ``env_complete``) and
    adds ``num_targets_reached``, ``state`` (12-D float64), ``latent`` and ``latent_name``
    (the wind condition that acted during the step just taken; after ``reset``, the one
    active for the first step).
    """

    def __init__(
        self,
        scenario: str = "E1",
        *,
        drag_scale: float = DEFAULT_DRAG_SCALE,
        switch_interval: tuple[int, int] | None = None,
        initial_condition: int | str | None = None,
        use_camera: bool = False,
        num_targets: int = 5,
        goal_reach_distance: float = 0.21,
        min_gate_height: float = 1.0,
        max_gate_angles: Sequence[float] = (0.0, 0.3, 1.0),
        min_gate_distance: float = 1.0,
        max_gate_distance: float = 4.0,
        camera_resolution: tuple[int, int] = (128, 128),
        max_duration_seconds: float = 10.0,
        agent_hz: int = 40,
        render_mode: None | Literal["human", "rgb_array"] = None,
        render_resolution: tuple[int, int] = (480, 480),
    ):
        if scenario not in SCENARIOS:
            raise ValueError(f"unknown scenario {scenario!r}; choose one of {sorted(SCENARIOS)}")
        drag_scale = float(drag_scale)
        if not (math.isfinite(drag_scale) and drag_scale >= 0.0):
            raise ValueError(f"drag_scale must be finite and >= 0, got {drag_scale}")
        if render_mode not in (None, "human", "rgb_array"):
            raise ValueError(
                f"render_mode must be None, 'human' or 'rgb_array', got {render_mode!r}"
            )
        self._gui = gui_for(render_mode, f"QuadX-GatesWind-{scenario}")
        super().__init__(
            num_targets=num_targets,
            flight_mode=0,
            goal_reach_distance=goal_reach_distance,
            min_gate_height=min_gate_height,
            max_gate_angles=list(max_gate_angles),
            min_gate_distance=min_gate_distance,
            max_gate_distance=max_gate_distance,
            camera_resolution=camera_resolution,
            max_duration_seconds=max_duration_seconds,
            angle_representation="euler",
            agent_hz=agent_hz,
            render_mode=render_mode,
            render_resolution=render_resolution,
        )
        self.gate_obj_dir = GATE_URDF  # PyFlyt 0.29.0 points at a folder that does not exist

        self.scenario = SCENARIOS[scenario]
        self.conditions: ConditionSet = self.scenario.conditions
        self.switch_interval = tuple(switch_interval or self.scenario.interval)
        self.initial_condition = self._condition_index(initial_condition)
        # validates the interval now rather than at the first reset
        self._schedule = SwitchingSchedule(len(self.conditions), self.switch_interval)
        self.drag_scale = drag_scale
        self.use_camera = bool(use_camera)
        self.platform = QUADX.with_(control_dt=1.0 / float(agent_hz))
        self.state_layout = self.platform.state_layout
        self._wind = SwitchableWind([make_field(dict(c.params)) for c in self.conditions])

        low = self.action_space.low.astype(np.float32)
        high = self.action_space.high.astype(np.float32)
        self.action_space = spaces.Box(low=low, high=high, dtype=np.float32)
        self.observation_space = spaces.Box(
            low=-np.inf, high=np.inf, shape=(len(OBS_NAMES),), dtype=np.float32
        )
        self.obs_names = OBS_NAMES

    # ------------------------------------------------------------------ helpers
    def _condition_index(self, condition: int | str | None) -> int | None:
        return None if condition is None else self.conditions.resolve(condition)

    def _apply_drag_scale(self) -> None:
        body = self.env.drones[0].body
        body.drag_consts = body.drag_consts * self.drag_scale

    def _info(self, latent: int) -> dict[str, Any]:
        info = dict(self.info)
        reached = self.num_targets - len(self.targets) + int(bool(info.get("env_complete")))
        info["num_targets_reached"] = reached
        info["targets_reached"] = int(reached)
        info["success"] = bool(info.get("env_complete", False))
        info["crashed"] = bool(info.get("collision", False))
        info["state"] = np.asarray(self.env.state(0), dtype=np.float64).reshape(12).copy()
        info.update(self.conditions.info(latent))
        return info

    @property
    def active_condition(self) -> int:
        """The wind condition that will act during the next step (ground truth)."""
        return self._schedule.active

    @property
    def switch_steps(self) -> list[int]:
        """Agent steps (1-based) after which the condition switched this episode."""
        return list(self._schedule.switch_steps)

    # --------------------------------------------------------------- gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Rebuild the world (PyFlyt), the gates, then register the wind before settling."""
        options = checked_options(options, RESET_OPTIONS)
        initial = self._condition_index(options.pop("condition", self.initial_condition))
        aviary_options: dict[str, Any] = {"use_camera": self.use_camera, "use_gimbal": False}
        if self.use_camera:
            aviary_options["camera_resolution"] = self.camera_resolution
            aviary_options["camera_angle_degrees"] = 15.0
        self.begin_reset(seed, options, aviary_options)

        self.gates = []
        self.targets = []
        self.generate_gates()

        self._schedule = SwitchingSchedule(len(self.conditions), self.switch_interval, initial)
        self._wind.active = self._schedule.reset(self.np_random)
        self.env.register_wind_field_function(self._wind)
        self._apply_drag_scale()

        self.end_reset(seed, options)  # settle steps run with the wind on
        return self.state.copy(), self._info(self._schedule.active)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = checked_action(action, self.action_space, "[p, q, r, thrust]")

        latent = self._schedule.active
        _, reward, terminated, truncated, _ = super().step(a)
        info = self._info(latent)
        active, switched = self._schedule.step()
        if switched:
            self._wind.active = active
        return self.state.copy(), float(reward), bool(terminated), bool(truncated), info

    def begin_reset(
        self,
        seed: int | None = None,
        options: dict[str, Any] | None = None,
        drone_options: dict[str, Any] | None = None,
    ) -> None:
        """PyFlyt's first half of reset (a new Aviary), with its start-up output silenced.

        PyFlyt derives the GUI and the drone camera from ``render_mode``; here the GUI opens
        only when :func:`~sa_envs.core.display.gui_for` allows it and the drone camera only
        for ``use_camera`` (the chase camera of :meth:`render` does not need it).
        """
        mode = self.render_mode
        self.render_mode = "human" if self._gui else None
        try:
            with quiet_stdout():
                super().begin_reset(seed, options, drone_options)
        finally:
            self.render_mode = mode

    def render(self) -> np.ndarray | None:
        """``rgb_array``: an (H, W, 3) uint8 chase-camera frame (``render_resolution`` is
        (H, W)); ``None`` for ``human`` (the GUI shows the flight), without a render mode,
        or before the first reset."""
        if self.render_mode != "rgb_array" or not hasattr(self, "env"):
            return None
        drone = np.asarray(self.env.state(0)[3], dtype=np.float64)
        ahead = self._chase_direction(drone)
        eye = drone - CHASE_BACK * ahead + np.array([0.0, 0.0, CHASE_UP])
        target = drone + CHASE_AHEAD * ahead
        height, width = (int(v) for v in self.render_resolution)
        return camera_image(self.env, eye, target, width, height)

    def _chase_direction(self, drone: np.ndarray) -> np.ndarray:
        """Horizontal unit vector from the drone to the next gate (its heading if none)."""
        if len(self.targets):
            d = np.asarray(self.targets[0], dtype=np.float64)[:2] - drone[:2]
            norm = float(np.hypot(*d))
            if norm > 1e-6:
                return np.array([d[0] / norm, d[1] / norm, 0.0])
        yaw = float(self.env.state(0)[1][2])
        return np.array([math.cos(yaw), math.sin(yaw), 0.0])

    def close(self) -> None:
        """Disconnect the Aviary; safe to call more than once."""
        if hasattr(self, "env"):
            try:
                self.env.disconnect()
            except pybullet.error:
                pass  # already disconnected
            del self.env

    # ------------------------------------------------------------ PyFlyt hooks
    def compute_base_term_trunc_reward(self) -> None:
        """PyFlyt's step cap, crash and flight-dome rules, with the crash counted only when
        the drone itself touches something.

        PyFlyt 0.29.0 flags a collision on *any* contact with the floor, including a gate's
        base resting on it, which ended ~13% of episodes at step 1 with -100 while the drone
        hovered untouched. Here a crash is a contact between the drone and the floor or a
        gate (``info["collision"]``, ``info["crashed"]``).
        """
        if self.step_count > self.max_steps:
            self.truncation |= True
        if self.drone_contact():
            self.reward = -100.0
            self.info["collision"] = True
            self.termination |= True
        if np.linalg.norm(self.env.state(0)[-1]) > self.flight_dome_size:
            self.reward = -100.0
            self.info["out_of_bounds"] = True
            self.termination |= True

    def compute_term_trunc_reward(self) -> None:
        """PyFlyt's gates rules (out of range, gate reached, done) on top of the base rules.

        A copy of ``QuadXGatesEnv.compute_term_trunc_reward`` (PyFlyt 0.29.0) except for its
        first line: PyFlyt calls ``super().compute_base_term_trunc_reward()``, which would
        skip the drone-only crash rule above.
        """
        self.compute_base_term_trunc_reward()
        if self.dis_error_scalar > 2 * self.max_gate_distance:
            self.reward += -100.0
            self.info["out_of_bounds"] = True
            self.termination = self.termination or True
        if self.target_reached:
            self.reward += 100.0
            if len(self.targets) > 1:
                self.targets = self.targets[1:]
            else:
                self.info["env_complete"] = True
                self.termination = self.termination or True
            self.colour_dead_gate(self.gates[0])
            self.gates = self.gates[1:]
            if self.gates:  # PyFlyt 0.29.0 indexes an empty list after the last gate
                self.colour_first_gate()

    def drone_contact(self) -> bool:
        """Whether the drone touched another body during the last physics steps."""
        drone = self.env.drones[0].Id
        row = self.env.contact_array[drone].copy()
        row[drone] = False
        return bool(np.any(row))

    def compute_state(self) -> None:
        """Flat observation: 12-D state then the next gate in the body frame.

        Also sets ``dis_error_scalar``, which PyFlyt's termination and reward read.
        """
        raw = self.env.state(0)  # rows: ang_vel, ang_pos, lin_vel (body), lin_pos (world)
        # pure math, no physics client needed (the client's attribute lookup is slow)
        quaternion = pybullet.getQuaternionFromEuler(raw[1])
        rotation = np.array(pybullet.getMatrixFromQuaternion(quaternion)).reshape(3, 3).T
        delta = rotation @ (self.targets[0] - raw[3])
        self.dis_error_scalar = float(np.linalg.norm(delta))
        self.state = np.concatenate([raw.reshape(12), delta]).astype(np.float32)

    def colour_dead_gate(self, gate: int) -> None:
        self._colour(gate, (1, 0, 0, 1))

    def colour_first_gate(self) -> None:
        self._colour(self.gates[0], (0, 1, 0, 1))

    def colour_other_gate(self) -> None:
        for gate in self.gates[1:]:
            self._colour(gate, (1, 1, 0, 1))

    def _colour(self, gate: int, rgba: tuple[float, float, float, float]) -> None:
        for i in range(self.env.getNumJoints(gate)):
            self.env.changeVisualShape(gate, linkIndex=i, rgbaColor=rgba)
