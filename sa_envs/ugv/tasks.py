"""What the robot is asked to do: reach one goal (D1-D4) or a waypoint mission (Inspection).

A task owns the target, the reward and the task's own end conditions (success, timeout);
robot failures (flip, leaving the map) are the env's. Both tasks expose ``target`` (the goal
or next waypoint, x-y) so the env can put it in the observation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sa_envs.ugv.terrain import Terrain


@dataclass
class StepOutcome:
    reward: float
    success: bool
    timeout: bool
    info: dict = field(default_factory=dict)


class GoalTask:
    """Reach a goal drawn at ``distance_band`` metres from a drawn start (dense progress reward).

    Reward per step is the decrease in x-y distance to the goal (m), ``+SUCCESS_BONUS`` when
    within ``goal_radius``, ``FAILURE_PENALTY`` (negative) if the robot flips or leaves the map.
    Starts are drawn where the ground is gentler than ``max_start_slope_deg``.
    """

    SUCCESS_BONUS = 10.0
    FAILURE_PENALTY = -10.0

    def __init__(
        self,
        distance_band: tuple[float, float] = (8.0, 15.0),
        goal_radius: float = 1.0,
        max_episode_s: float = 60.0,
        margin: float = 4.0,
        max_start_slope_deg: float = 15.0,
    ):
        lo, hi = (float(d) for d in distance_band)
        if not 0 < lo <= hi:
            raise ValueError(f"distance_band must satisfy 0 < low <= high, got {distance_band}")
        if goal_radius <= 0 or max_episode_s <= 0:
            raise ValueError("goal_radius and max_episode_s must be positive")
        self.distance_band = (lo, hi)
        self.goal_radius = float(goal_radius)
        self.max_episode_s = float(max_episode_s)
        self.margin = float(margin)
        self.max_start_slope_deg = float(max_start_slope_deg)
        self.goal = np.zeros(2)
        self._dist = 0.0
        self._elapsed = 0.0

    @property
    def target(self) -> np.ndarray:
        return self.goal

    def draw(self, terrain: Terrain, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """A seeded (start [x, y, yaw], goal [x, y]) pair on gentle ground inside the map."""
        half = terrain.half_extent - self.margin
        for _ in range(10_000):
            start = rng.uniform(-half, half)
            if terrain.slope_at(start) > self.max_start_slope_deg:
                continue
            d = rng.uniform(*self.distance_band)
            ang = rng.uniform(-np.pi, np.pi)
            goal = start + d * np.array([np.cos(ang), np.sin(ang)])
            if terrain.contains(goal, self.margin):
                return np.array([*start, rng.uniform(-np.pi, np.pi)]), goal
        raise RuntimeError("could not draw a start/goal pair; is the distance band too large?")

    def reset(self, start_xy: np.ndarray, goal: np.ndarray) -> None:
        self.goal = np.asarray(goal, dtype=np.float64)[:2].copy()
        self._dist = float(np.linalg.norm(self.goal - start_xy[:2]))
        self._elapsed = 0.0

    def distance(self, xy: np.ndarray) -> float:
        return float(np.linalg.norm(self.goal - xy[:2]))

    def step(self, xy: np.ndarray, dt: float) -> StepOutcome:
        self._elapsed += dt
        dist = self.distance(xy)
        reward, self._dist = self._dist - dist, dist
        success = dist <= self.goal_radius
        if success:
            reward += self.SUCCESS_BONUS
        timeout = not success and self._elapsed >= self.max_episode_s - 1e-9
        return StepOutcome(reward, success, timeout)


class WaypointTask:
    """Visit ``waypoints`` in order: +1 per waypoint (sparse); timeout if ``patience_s``
    simulated seconds pass without reaching the next one."""

    FAILURE_PENALTY = 0.0

    def __init__(self, waypoints: np.ndarray, radius: float = 1.0, patience_s: float = 90.0):
        self.waypoints = np.asarray(waypoints, dtype=np.float64)
        if self.waypoints.ndim != 2 or self.waypoints.shape[1] != 2 or len(self.waypoints) < 1:
            raise ValueError(f"waypoints must be (n, 2), got {self.waypoints.shape}")
        self.goal_radius = float(radius)
        self.patience_s = float(patience_s)
        self.index = 0
        self._since = 0.0

    @property
    def target(self) -> np.ndarray:
        return self.waypoints[min(self.index, len(self.waypoints) - 1)]

    def reset(self, start_xy: np.ndarray, goal: np.ndarray | None = None) -> None:
        self.index = 0
        self._since = 0.0

    def distance(self, xy: np.ndarray) -> float:
        return float(np.linalg.norm(self.target - xy[:2]))

    def step(self, xy: np.ndarray, dt: float) -> StepOutcome:
        self._since += dt
        reward = 0.0
        if self.distance(xy) <= self.goal_radius:
            reward, self.index, self._since = 1.0, self.index + 1, 0.0
        success = self.index >= len(self.waypoints)
        timeout = not success and self._since >= self.patience_s - 1e-9
        return StepOutcome(reward, success, timeout, {"waypoints_reached": self.index})
