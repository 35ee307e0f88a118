"""The UGV environment: a Jackal on terrain with hidden surface patches.

Physics and rates live in :mod:`sa_envs.ugv.sim` (10 Hz control, 100 Hz physics); this
module adds the task, the observation and the checks on what the caller passes in.

Action: float32 ``[v_cmd, omega_cmd]`` in ``[-1, 1] m/s x [-pi/2, pi/2] rad/s``. Actions
outside the box are clipped to it; NaN or infinite actions raise ``ValueError``.

Observation: float32, 19-D: the 16-D state ``s = [x, y, z, roll, pitch, yaw, vx, vy, vz, wx,
wy, wz, wheel_speed_left, wheel_speed_right, torque_left, torque_right]`` (velocities in the
body frame, position of the base's centre of mass; then what the motor drivers report per
side, averaged over the step: encoder speed [rad/s] and torque at the wheels [N m];
:data:`~sa_envs.core.state.UGV_STATE_LAYOUT`) followed by the goal (D1-D4) or next waypoint
(Inspection World) relative to the robot, in the yaw-aligned frame: ``[forward, left, up]``
in metres (``up`` = ground height at the target minus the robot's z).
``info["state"]`` holds ``s`` as float64; ``info["latent"]`` is the hidden surface under the
robot's base (ground truth, never observed).

Tasks (:mod:`sa_envs.ugv.tasks`). D1-D4: each reset draws, from the env's seeded generator,
a start on ground gentler than 15 deg and a goal 8-15 m away; reward = progress towards the
goal (m) per step, +10 on reaching it (1 m radius), -10 on flipping or leaving the map;
``truncated`` after ``max_episode_s`` (60 s). Inspection World: fixed start and five
waypoints; reward +1 per waypoint reached in order (1 m radius); ``terminated`` when all are
reached or on a flip / leaving the map, ``truncated`` after ``patience_s`` (90 s) without
reaching the next one.

``reset(options=...)`` takes ``start`` ([x, y] or [x, y, yaw]) and, in D1-D4, ``goal``
([x, y]), so evaluations can replay fixed pairs; any other key raises ``ValueError``.
``info``: state, latent, latent_name, wheel_latents (surface under each wheel: FL, FR, RL,
RR), success, flipped (tilt > 60 deg), out_of_bounds, timeout, distance_to_goal, goal (the
current target), sim_time, and in the Inspection World waypoint_index, waypoints_reached.
``n_obstacles > 0`` adds seeded static cylinders, listed in ``env.unwrapped.obstacles``
([x, y, radius] rows); the terrain itself is ``env.unwrapped.terrain``.
Rendering: ``rgb_array`` is a chase camera (TinyRenderer, headless) over terrain coloured by
surface class; ``human`` opens pybullet's GUI when a display exists.
"""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sa_envs.core.control import checked_action, yaw_frame_offset
from sa_envs.core.display import gui_for
from sa_envs.core.options import checked_options
from sa_envs.ugv.platform import UGV
from sa_envs.ugv.sim import CONTROL_HZ, UGVSim
from sa_envs.ugv.surfaces import TERRAIN_CLASSES
from sa_envs.ugv.tasks import GoalTask, WaypointTask
from sa_envs.ugv.terrain import Terrain
from sa_envs.ugv.worlds import INSPECTION_START, INSPECTION_WAYPOINTS, WORLDS, build_world

MAP_MARGIN = 1.0
"""The episode ends (``out_of_bounds``) when the robot comes this close to the map's edge."""
OPTION_MARGIN = 2.0
"""``start`` / ``goal`` options must be at least this far inside the map's edge."""
V_MAX = 1.0
OMEGA_MAX = np.pi / 2
_OPTION_KEYS = frozenset({"start", "goal"})


class UGVEnv(gym.Env):
    """Skid-steer Jackal on one of the worlds in :data:`~sa_envs.ugv.worlds.WORLDS`."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": CONTROL_HZ}

    def __init__(
        self,
        world: str = "D1",
        *,
        render_mode: str | None = None,
        terrain_seed: int = 0,
        goal_radius: float = 1.0,
        distance_band: tuple[float, float] = (8.0, 15.0),
        max_episode_s: float = 60.0,
        patience_s: float = 90.0,
        n_obstacles: int = 0,
    ):
        if world not in WORLDS:
            raise ValueError(f"unknown world {world!r}; have {WORLDS}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        if n_obstacles < 0:
            raise ValueError(f"n_obstacles must be >= 0, got {n_obstacles}")
        if not (
            isinstance(terrain_seed, numbers.Integral)
            and not isinstance(terrain_seed, bool)
            and terrain_seed >= 0
        ):
            raise ValueError(f"terrain_seed must be an integer >= 0, got {terrain_seed!r}")
        self.world = world
        self.render_mode = render_mode
        self.platform = UGV
        self.state_layout = UGV.state_layout
        self.conditions = TERRAIN_CLASSES
        self.terrain: Terrain = build_world(world, terrain_seed)
        self.n_obstacles = int(n_obstacles)
        self.obstacles = np.zeros((0, 3))
        """Static obstacles as rows [x, y, radius] (m), for planners; empty unless enabled."""
        if world == "InspectionWorld":
            self.task: GoalTask | WaypointTask = WaypointTask(
                INSPECTION_WAYPOINTS, goal_radius, patience_s
            )
        else:
            self.task = GoalTask(distance_band, goal_radius, max_episode_s)
        self.sim = UGVSim(
            self.terrain,
            gui=gui_for(render_mode, f"UGV-{world}"),
            textured=render_mode is not None,
        )
        self._started = False

        self.action_space = spaces.Box(
            np.array([-V_MAX, -OMEGA_MAX], dtype=np.float32),
            np.array([V_MAX, OMEGA_MAX], dtype=np.float32),
            dtype=np.float32,
        )
        half = float(self.terrain.half_extent.max()) + 10.0
        ztop = float(self.terrain.heights.max()) + 20.0
        reach = 2 * half + ztop
        lin, ang, wheel, torque = 20.0, 50.0, 200.0, 50.0
        high = np.concatenate(
            [[half, half, ztop], np.full(3, np.pi), np.full(3, lin), np.full(3, ang),
             [wheel, wheel, torque, torque], np.full(3, reach)]
        ).astype(np.float32)  # fmt: skip
        low = -high
        low[2] = -20.0
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._state = np.zeros(self.state_layout.size)
        self._t = 0.0

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = checked_options(options, _OPTION_KEYS)
        start, goal = self._start_and_goal(options)
        targets = INSPECTION_WAYPOINTS if goal is None else goal[None]
        self.obstacles = self._place_obstacles(start[:2], targets)
        self.sim.reset(start[:2], float(start[2]), self.obstacles)
        self._started = True
        self._t = 0.0
        self._state = self.sim.state()
        self.task.reset(self._state[:2], goal)  # progress counts from where the robot settled
        info = self._info(success=False, flipped=False, out_of_bounds=False, timeout=False)
        return self._observation(), info

    def _start_and_goal(self, options: dict) -> tuple[np.ndarray, np.ndarray | None]:
        if isinstance(self.task, WaypointTask):
            if "goal" in options:
                raise ValueError(
                    "the Inspection World has a fixed waypoint mission; 'goal' is not accepted"
                )
            start = INSPECTION_START.copy()
            goal = None
        else:
            start, goal = self.task.draw(self.terrain, self.np_random)
            if "goal" in options:
                goal = self._point_option(options["goal"], "goal", 2)
        if "start" in options:
            given = np.asarray(options["start"], dtype=np.float64).ravel()
            if given.shape not in ((2,), (3,)):
                raise ValueError(f"'start' must be [x, y] or [x, y, yaw], got shape {given.shape}")
            xy = self._point_option(given[:2], "start", 2)
            start = np.array([*xy, given[2] if given.size == 3 else start[2]])
        return start, goal

    def _point_option(self, value, name: str, size: int) -> np.ndarray:
        p = np.asarray(value, dtype=np.float64).ravel()
        if p.shape != (size,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{name!r} must be {size} finite numbers, got {value!r}")
        if not self.terrain.contains(p, OPTION_MARGIN):
            raise ValueError(
                f"{name!r} {p.tolist()} is outside the map (|x|,|y| <= "
                f"{(self.terrain.half_extent - OPTION_MARGIN).tolist()})"
            )
        return p

    def _place_obstacles(self, start_xy: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Seeded cylinders, kept 2 m clear of the start and of every target."""
        if self.n_obstacles == 0:
            return np.zeros((0, 3))
        keep_clear = [start_xy, *targets]
        half = self.terrain.half_extent - MAP_MARGIN - 1.0
        rows: list[list[float]] = []
        for _ in range(1000 * self.n_obstacles):
            if len(rows) == self.n_obstacles:
                break
            xy = self.np_random.uniform(-half, half)
            r = self.np_random.uniform(0.2, 0.6)
            if all(np.linalg.norm(xy - k) > r + 2.0 for k in keep_clear):
                rows.append([xy[0], xy[1], r])
        else:
            raise RuntimeError(f"could not place {self.n_obstacles} obstacles")
        return np.array(rows)

    # ------------------------------------------------------------------ stepping
    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = checked_action(action, self.action_space, "[v, omega]")
        self.sim.step(float(a[0]), float(a[1]))
        self._t += self.sim.dt
        self._state = self.sim.state()
        xy = self._state[:2]
        flipped = self.sim.flipped()
        out = not self.terrain.contains(xy, MAP_MARGIN)
        outcome = self.task.step(xy, self.sim.dt)
        reward = outcome.reward + (self.task.FAILURE_PENALTY if flipped or out else 0.0)
        terminated = bool(outcome.success or flipped or out)
        truncated = bool(outcome.timeout and not terminated)
        info = self._info(outcome.success, flipped, out, outcome.timeout)
        if self.render_mode == "human":
            self.sim.follow(self._state)
        return self._observation(), float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ outputs
    def _target_relative(self) -> np.ndarray:
        target = self.task.target
        dz = self.terrain.height_at(target) - self._state[2]
        return yaw_frame_offset(self._state, target, dz)

    def _observation(self) -> np.ndarray:
        obs = np.concatenate([self._state, self._target_relative()]).astype(np.float32)
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def _info(self, success: bool, flipped: bool, out_of_bounds: bool, timeout: bool) -> dict:
        latent = self.terrain.patch_at(self._state[:2])
        info = {
            "state": self._state.copy(),
            **self.conditions.info(latent),
            "wheel_latents": self.sim.wheel_latents.copy(),
            "success": bool(success),
            "targets_reached": self._targets_reached(success),
            "crashed": bool(flipped),
            "flipped": bool(flipped),
            "out_of_bounds": bool(out_of_bounds),
            "timeout": bool(timeout),
            "distance_to_goal": self.task.distance(self._state[:2]),
            "goal": self.task.target.copy(),
            "sim_time": self._t,
        }
        if isinstance(self.task, WaypointTask):
            info["waypoint_index"] = min(self.task.index, len(self.task.waypoints) - 1)
            info["waypoints_reached"] = self.task.index
        return info

    def _targets_reached(self, success: bool) -> int:
        """Waypoints passed (Inspection World) or 1 once the single goal is reached."""
        if isinstance(self.task, WaypointTask):
            return int(self.task.index)
        return int(bool(success))

    def render(self):
        if self.render_mode != "rgb_array" or not self._started:
            return None
        return self.sim.render(self._state)

    def close(self) -> None:
        self.sim.close()
