"""``sa_envs/ASV-LakeWaves-v0``: a catamaran reaching targets on a lake whose sea state switches.

The hidden condition is the sea state (:data:`SEA_STATES`); a
:class:`~sa_envs.core.latent.SwitchingSchedule` changes it after random intervals of
``switch_interval`` control steps (default 50-150 steps = 5-15 s, long enough for several wave
periods and for a detector's minimum support), each switch to a *different* state. The boat is
never told; ``info["latent"]`` / ``info["latent_name"]`` report the truth for evaluation.
``info["latent"]`` returned by a step is the sea state that governed that step's transition.

Sea states (JONSWAP, see :mod:`sa_envs.asv.waves`; direction = where waves travel toward,
counter-clockwise from world +x):

============  ======  ======  =====  =========  ======
name          Hs (m)  Tp (s)  gamma  direction  spread
============  ======  ======  =====  =========  ======
calm          0.00    1.0     3.3    --         --
ripples       0.08    1.4     3.3    30 deg     30 deg
high_waves    0.45    2.8     3.3    0 deg      20 deg
============  ======  ======  =====  =========  ======

Each reset draws fresh components (24 per state, frequencies, directions, phases) from the env's
seeded generator. A switch cross-fades the surfaces over ``ramp_s`` seconds (default 2 s,
:class:`~sa_envs.asv.waves.WaveField`); ``info["latent"]`` names the new state from its first step.

**Rates.** Control at 10 Hz; physics at 100 Hz (``substeps=10``); the water forces are
recomputed and applied at every physics substep (pybullet clears external forces after each
``stepSimulation``). Against a 480 Hz reference (30 s runs, same seeds and actions) the standard
deviations of heave, roll, pitch, sway and body rates agree within 2 %; the trajectories drift
apart slowly (RMS difference 3-24 % of the standard deviation after 30 s). Speed and the
motion statistics of each sea state: ``python benchmarks/asv_physics.py``.

**Task.** The lake is a square of side ``lake_size`` (default 40 m) centred on the origin. A
reset puts the boat at rest, floating at its still-water draft, at a random position in the
inner half of the lake with a random heading, and draws ``n_targets`` (default 5) targets in
turn, each ``target_distance`` (default 5-15 m) from the previous point and at least 3 m from the
shore. A target is reached within ``target_radius`` (default 1 m); the next one is then shown.

**Action** ``[thrust, yaw]`` (float32 Box [-1, 1]^2), mixed differentially onto two stern
thrusters (:func:`sa_envs.asv.hull.mix`). Out-of-box actions are clipped to the box; a
non-finite action raises ``ValueError``.

**Observation** (float32, 15, the same layout as the ground robot's): the 12-D state ``[x, y,
z, roll, pitch, yaw, vx, vy, vz, wx, wy, wz]`` (centre of mass; velocities in the body frame,
:data:`~sa_envs.core.state.GROUND_STATE_LAYOUT`) followed by the current target relative to the
boat in the yaw-aligned frame ``[forward, left, up]`` in metres (``up`` = still-water level
minus the boat's z). ``info["state"]`` holds the state as float64.

**Info**: ``state``, ``latent``, ``latent_name``, ``switched`` (this step is the first under a
new sea state), ``goal`` (current target), ``distance_to_goal``, ``targets_reached``,
``target_reached`` (this step), ``success``, ``out_of_bounds``, ``capsized`` (= ``flipped``),
``timeout``, ``sim_time``.

**Reward.** Progress toward the current target in metres per step, +10 per target reached,
-10 on leaving the lake or capsizing. **Termination**: all targets reached (``success``), the
boat leaves the lake (``out_of_bounds``) or capsizes (roll or pitch beyond 60 deg).
**Truncation** after ``max_episode_steps`` (default 1500 = 150 s).

**Reset options**: ``start`` (x, y) or (x, y, yaw); ``targets`` (sequence of (x, y)) or ``goal``
(one (x, y)); ``sea_state`` (name or index of the first sea state). Unknown keys raise
``ValueError``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pybullet
from gymnasium import spaces

from sa_envs.asv.hull import HullModel, HullSpec, build_body, mix
from sa_envs.asv.platform import ASV
from sa_envs.asv.scene import WaterSurface
from sa_envs.asv.waves import SeaState, WaveField, draw_components
from sa_envs.core.bullet import BulletSim
from sa_envs.core.control import checked_action, yaw_frame_offset
from sa_envs.core.display import gui_for
from sa_envs.core.latent import Condition, ConditionSet, SwitchingSchedule
from sa_envs.core.options import checked_options

SEA_STATES = ConditionSet(
    [
        Condition(
            "calm", {"hs": 0.0, "tp": 1.0, "gamma": 3.3, "direction_deg": 0.0, "spread_deg": 0.0}
        ),
        Condition(
            "ripples",
            {"hs": 0.08, "tp": 1.4, "gamma": 3.3, "direction_deg": 30.0, "spread_deg": 30.0},
        ),
        Condition(
            "high_waves",
            {"hs": 0.45, "tp": 2.8, "gamma": 3.3, "direction_deg": 0.0, "spread_deg": 20.0},
        ),
    ]
)

_RESET_OPTIONS = frozenset({"start", "targets", "goal", "sea_state"})
_CAPSIZE = np.deg2rad(60.0)
_SHORE_MARGIN = 3.0


class LakeWavesEnv(gym.Env):
    """Catamaran on a lake with hidden, switching sea states (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        render_mode: str | None = None,
        switch_interval: tuple[int, int] = (50, 150),
        lake_size: float = 40.0,
        n_targets: int = 5,
        target_distance: tuple[float, float] = (5.0, 15.0),
        target_radius: float = 1.0,
        max_episode_steps: int = 1500,
        control_hz: float = 10.0,
        substeps: int = 10,
        n_components: int = 24,
        ramp_s: float = 2.0,
        hull: HullSpec | None = None,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None")
        if n_targets < 1:
            raise ValueError(f"n_targets must be >= 1, got {n_targets}")
        if not 0 < target_distance[0] <= target_distance[1]:
            raise ValueError(f"target_distance must satisfy 0 < low <= high, got {target_distance}")
        if lake_size <= 2 * (_SHORE_MARGIN + target_distance[0]):
            raise ValueError(f"lake_size {lake_size} too small for target_distance")
        if control_hz <= 0 or substeps < 1 or max_episode_steps < 1 or target_radius <= 0:
            raise ValueError("control_hz, substeps, max_episode_steps, target_radius must be > 0")
        self.render_mode = render_mode
        self.conditions = SEA_STATES
        self.sea_states = tuple(SeaState(**c.params) for c in SEA_STATES)
        self.schedule = SwitchingSchedule(len(SEA_STATES), switch_interval)
        self.platform = ASV.with_(control_dt=1.0 / float(control_hz))
        self.state_layout = self.platform.state_layout
        self.lake_size = float(lake_size)
        self.n_targets = int(n_targets)
        self.target_distance = (float(target_distance[0]), float(target_distance[1]))
        self.target_radius = float(target_radius)
        self.max_episode_steps = int(max_episode_steps)
        self.control_dt = 1.0 / float(control_hz)
        self.substeps = int(substeps)
        self.physics_dt = self.control_dt / self.substeps
        self.n_components = int(n_components)
        self.ramp_s = float(ramp_s)
        self.hull = HullModel(hull)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(15,), dtype=np.float32)

        self.sim = BulletSim(self.physics_dt, gui=gui_for(render_mode, "ASV-LakeWaves"))
        self._body = -1
        self._marker = -1
        self.waves: WaveField | None = None
        self.time = 0.0
        self._tick = 0
        self._state = np.zeros(12)
        self._targets = np.zeros((self.n_targets, 2))
        self._target_idx = 0
        self._steps = 0
        self._prev_dist = 0.0
        self._last_wrench = None
        self._just_switched = False
        self._water: WaterSurface | None = None

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = checked_options(options, _RESET_OPTIONS)
        rng = self.np_random

        # Fixed draw order (waves, schedule, start, targets) keeps a seed's episode reproducible.
        comps = [draw_components(s, rng, self.n_components) for s in self.sea_states]
        initial = options.get("sea_state")
        if initial is not None:
            initial = self.conditions.resolve(initial, "sea_state")
        self.schedule.initial = initial
        active = self.schedule.reset(rng)
        self.waves = WaveField(comps, active, self.ramp_s)

        inner = self.lake_size / 4
        start = np.array([*rng.uniform(-inner, inner, 2), rng.uniform(-np.pi, np.pi)])
        if "start" in options:
            s = np.asarray(options["start"], dtype=np.float64).ravel()
            if s.shape not in ((2,), (3,)) or not np.all(np.isfinite(s)):
                raise ValueError(
                    f"start must be finite (x, y) or (x, y, yaw), got {options['start']}"
                )
            start[: s.size] = s
        half = self.lake_size / 2
        if np.any(np.abs(start[:2]) >= half):
            raise ValueError(f"start {start[:2]} is outside the lake (|x|, |y| < {half})")
        targets = self._draw_targets(rng, start[:2], self.n_targets)
        if "targets" in options or "goal" in options:
            raw = options["targets"] if "targets" in options else [options["goal"]]
            t = np.asarray(raw, dtype=np.float64).reshape(-1, 2)
            if t.shape[0] < 1 or not np.all(np.isfinite(t)):
                raise ValueError(f"targets must be finite (x, y) pairs, got {raw}")
            if np.any(np.abs(t) >= half):
                raise ValueError(f"targets must lie inside the lake (|x|, |y| < {half}), got {raw}")
            targets = t
        self._targets = targets
        self._target_idx = 0
        self._steps = 0
        self._tick = 0
        self.time = 0.0

        self.sim.reset()
        c = self.sim.client
        z0 = self.hull.keel_offset - self.hull.spec.static_draft
        h0 = self.waves.sample(start[None, :2], 0.0)[0]
        orn = c.getQuaternionFromEuler([0.0, 0.0, float(start[2])])
        self._body = build_body(c, self.hull.spec, [start[0], start[1], z0 + h0[0]], orn)
        self._build_scenery()
        self._water = None
        self._read_state()
        self._prev_dist = self._distance()
        self._just_switched = False
        return self._obs(), self._info(active, switched=False, reached=False)

    def _draw_targets(self, rng: np.random.Generator, start: np.ndarray, n: int) -> np.ndarray:
        """Targets each ``target_distance`` from the previous point, inside the shore margin."""
        lim = self.lake_size / 2 - _SHORE_MARGIN
        out = np.empty((n, 2))
        prev = start.copy()
        for i in range(n):
            for _ in range(100):
                ang = rng.uniform(-np.pi, np.pi)
                dist = rng.uniform(*self.target_distance)
                cand = prev + dist * np.array([np.cos(ang), np.sin(ang)])
                if np.all(np.abs(cand) <= lim):
                    break
            else:  # pragma: no cover - only for extreme settings; head back toward the centre
                cand = prev * 0.5
            out[i] = cand
            prev = cand
        return out

    def _build_scenery(self) -> None:
        """Visual-only water plane and target marker (no collision shapes: they never touch)."""
        c = self.sim.client
        half = self.lake_size / 2
        water = c.createVisualShape(
            c.GEOM_BOX, halfExtents=[half, half, 0.002], rgbaColor=[0.1, 0.3, 0.6, 1]
        )
        # Far-field water, below the deepest troughs; the rendered wave patch sits above it.
        c.createMultiBody(baseMass=0, baseVisualShapeIndex=water, basePosition=[0, 0, -0.6])
        mark = c.createVisualShape(c.GEOM_SPHERE, radius=0.3, rgbaColor=[0.95, 0.2, 0.2, 1])
        self._marker = c.createMultiBody(
            baseMass=0, baseVisualShapeIndex=mark, basePosition=self._marker_pos()
        )

    def _marker_pos(self) -> list[float]:
        t = self._targets[min(self._target_idx, len(self._targets) - 1)]
        return [float(t[0]), float(t[1]), 0.3]

    # ------------------------------------------------------------------- step
    def step(self, action):
        if self.waves is None:
            raise RuntimeError("call reset() before step()")
        a = checked_action(action, self.action_space, "[thrust, yaw]")
        thrust = self.hull.thrust_command(mix(a[0], a[1]))

        latent = self.schedule.active
        self.waves.set_active(latent)
        self._simulate(thrust)
        self._steps += 1
        self._read_state()

        dist = self._distance()
        reward = self._prev_dist - dist
        reached = dist <= self.target_radius
        if reached:
            reward += 10.0
            self._target_idx += 1
            if self._target_idx < len(self._targets):
                self.sim.client.resetBasePositionAndOrientation(
                    self._marker, self._marker_pos(), [0, 0, 0, 1]
                )
                dist = self._distance()
        self._prev_dist = dist
        success = self._target_idx >= len(self._targets)
        out = bool(np.any(np.abs(self._state[:2]) > self.lake_size / 2))
        capsized = bool(np.any(np.abs(self._state[3:5]) > _CAPSIZE))
        if out or capsized:
            reward -= 10.0
        terminated = success or out or capsized
        truncated = (not terminated) and self._steps >= self.max_episode_steps

        _, switched = self.schedule.step()  # the condition for the *next* step
        info = self._info(latent, switched=self._just_switched, reached=reached)
        info.update(
            out_of_bounds=out,
            capsized=capsized,
            crashed=capsized,
            flipped=capsized,
            timeout=truncated,
        )
        self._just_switched = switched
        return self._obs(), float(reward), terminated, truncated, info

    def _simulate(self, thrust: np.ndarray) -> None:
        """One control step: ``substeps`` physics steps, water forces recomputed before each.

        Calls pybullet's functions directly with ``physicsClientId`` (still this env's own
        client): going through ``BulletClient.__getattr__`` costs ~3 us per call, a sizeable
        share of each physics substep.
        """
        cid = self.sim.client_id
        body, waves, wrench, dt = self._body, self.waves, self.hull.wrench, self.physics_dt
        get_pose, get_vel = pybullet.getBasePositionAndOrientation, pybullet.getBaseVelocity
        to_matrix = pybullet.getMatrixFromQuaternion
        force, torque, step = (
            pybullet.applyExternalForce,
            pybullet.applyExternalTorque,
            pybullet.stepSimulation,
        )
        world = pybullet.WORLD_FRAME
        w = None
        for _ in range(self.substeps):
            pos, orn = get_pose(body, physicsClientId=cid)
            lin, ang = get_vel(body, physicsClientId=cid)
            rot = np.reshape(to_matrix(orn), (3, 3))
            w = wrench(np.array(pos), rot, np.array(lin), np.array(ang), waves, self.time, thrust)
            force(body, -1, w.force.tolist(), pos, world, physicsClientId=cid)
            torque(body, -1, w.torque.tolist(), world, physicsClientId=cid)
            step(physicsClientId=cid)
            self._tick += 1
            self.time = self._tick * dt
            waves.advance(dt)
        self._last_wrench = w

    # ---------------------------------------------------------------- helpers
    def _read_state(self) -> None:
        c = self.sim.client
        pos, orn = c.getBasePositionAndOrientation(self._body)
        lin, ang = c.getBaseVelocity(self._body)
        rot = np.reshape(c.getMatrixFromQuaternion(orn), (3, 3))
        s = np.empty(12)
        s[0:3] = pos
        s[3:6] = c.getEulerFromQuaternion(orn)
        s[6:9] = rot.T @ np.asarray(lin)
        s[9:12] = rot.T @ np.asarray(ang)
        self._state = self.state_layout.check(s)

    def _current_target(self) -> np.ndarray:
        return self._targets[min(self._target_idx, len(self._targets) - 1)]

    def _distance(self) -> float:
        return float(np.linalg.norm(self._current_target() - self._state[:2]))

    def _obs(self) -> np.ndarray:
        rel = yaw_frame_offset(self._state, self._current_target(), -self._state[2])
        return np.concatenate([self._state, rel]).astype(np.float32)

    def _info(self, latent: int, switched: bool, reached: bool) -> dict[str, Any]:
        info = self.conditions.info(latent)
        info.update(
            state=self._state.copy(),
            switched=bool(switched),
            goal=self._current_target().copy(),
            targets_reached=int(self._target_idx),
            target_reached=bool(reached),
            distance_to_goal=self._distance(),
            success=bool(self._target_idx >= len(self._targets)),
            out_of_bounds=False,
            capsized=False,
            crashed=False,
            flipped=False,
            timeout=False,
            sim_time=self.time,
        )
        return info

    def render(self):
        """``rgb_array``: a 320x240 TinyRenderer frame (headless) behind the boat, with a 12.5 m
        patch of water tiles on the current wave surface (:mod:`sa_envs.asv.scene`)."""
        if self.render_mode is None or self.waves is None:
            return None
        if self._water is None:  # visual only, built lazily: see sa_envs.asv.scene
            self._water = WaterSurface(self.sim.client, n=25, spacing=0.5)
        self._water.update(self.waves, self.time, self._state[:2])
        if self.render_mode != "rgb_array":
            return None
        return self.sim.render(
            self._state[:3], distance=6.0, yaw=np.rad2deg(self._state[5]) - 90.0, pitch=-25.0
        )

    def close(self) -> None:
        self.sim.close()
