"""Gate-flight data for passive training: the PID cascade, noisy, plus exploratory set-points.

The quadrotor experiment trains its models passively on "a dataset of state transitions
collected in each environment" (the paper). Exploratory hover data (``QuadExplorer``)
barely covers what a planner does on the course (fast flight, tilts up to the limit, turns
at gates), so a model trained on it is used outside its data. This generator flies the
course with :class:`~baselines.pid.GateController` and mixes in what the controller alone
would not visit:

- **per-episode speed**: the cascade's top speed is drawn from ``speed_range``;
- **action noise**: Gaussian on the body rates and the thrust of every command;
- **exploratory segments**: with probability ``explore_prob`` a segment (``segment`` steps)
  flies a random world velocity set-point (horizontal speed up to ``explore_speed``,
  vertical ``+-explore_climb``, held above ``floor``) instead of the course;
- **the last gate is never passed**: after ``num_targets - 1`` gates the episode goes on
  exploring. The env raises ``IndexError`` when the last gate is passed (it colours a next
  gate that does not exist), so completing the course would end the run.

File format: a :class:`~sa_agents.pets.buffer.TransitionDataset` (``.npz`` with a versioned
JSON header, :func:`~sa_agents.pets.buffer.write_dataset` / ``read_dataset``), ``meta``
holding the env id, seed, generator and its configuration. ``info["latent"]`` (the wind that
acted) is kept for evaluation; no situation symbol is stored (the agent's identifier labels
the data when it trains, :meth:`~sa_agents.pets.agent.SAPETSAgent.train_passive`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.pid import CascadeGains, GateController, gate_frames
from sa_agents.pets.buffer import TransitionDataset
from sa_agents.rollout import run_steps
from sa_envs.core.platform import GatesTarget, platform_of

GENERATOR = "baselines.gate_flight"


@dataclass(frozen=True)
class GateFlightConfig:
    """How the generator perturbs the cascade (units: m/s, rad/s, steps).

    The defaults keep the flight on the course often enough to pass gates (on windy E1 about
    2 gates per episode against the clean PID's 3) while perturbing every command; more
    noise (rates 0.4 rad/s, 30 % exploration) left most episodes without a gate.
    """

    speed_range: tuple[float, float] = (1.0, 2.5)
    rate_noise: float = 0.25
    thrust_noise: float = 0.015
    explore_prob: float = 0.15
    segment: tuple[int, int] = (5, 20)
    explore_speed: float = 2.0
    explore_climb: float = 0.6
    floor: float = 0.5
    max_tilt: float = 0.6

    def __post_init__(self) -> None:
        lo, hi = self.speed_range
        if not 0 < lo <= hi:
            raise ValueError(f"speed_range must be 0 < low <= high, got {self.speed_range}")
        if not 1 <= self.segment[0] <= self.segment[1]:
            raise ValueError(f"segment must be 1 <= low <= high steps, got {self.segment}")
        if not 0.0 <= self.explore_prob <= 1.0:
            raise ValueError(f"explore_prob must be in [0, 1], got {self.explore_prob}")
        for name in ("rate_noise", "thrust_noise", "explore_speed", "explore_climb", "floor"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")

    def to_dict(self) -> dict:
        return asdict(self)


class GateFlightPolicy:
    """The noisy cascade with exploratory segments, as an episode-loop policy that records
    every transition into ``dataset`` (:class:`sa_agents.rollout.EpisodePolicy`)."""

    def __init__(
        self,
        env: gym.Env,
        dataset: TransitionDataset,
        rng: np.random.Generator,
        config: GateFlightConfig | None = None,
    ):
        self.env, self.ds, self.rng = env, dataset, rng
        self.config = config or GateFlightConfig()
        self.platform = platform_of(env)
        # the PID's tuned gains, feed-forward included: the recorded gate datasets' flights
        self.base = CascadeGains(max_tilt=self.config.max_tilt)
        self.controller = GateController(self.base, dt=self.platform.control_dt)
        self.low = np.asarray(env.action_space.low, dtype=np.float64)
        self.high = np.asarray(env.action_space.high, dtype=np.float64)
        self.episode, self.left, self.exploring = 0, 0, False
        self.setpoint = np.zeros(3)

    def begin_episode(self, train: bool) -> dict:
        return {}

    def start_episode(self, train: bool) -> None:
        from baselines.pid import drag_per_mass

        speed = float(self.rng.uniform(*self.config.speed_range))
        gains = self.base.with_(speed_max=speed, speed_min=min(self.base.speed_min, speed),
                                drag_per_mass=drag_per_mass(self.env))  # fmt: skip
        self.controller.gains = gains
        self.controller.reset()
        self.left, self.exploring = 0, False

    def _new_segment(self) -> None:
        c = self.config
        self.left = int(self.rng.integers(c.segment[0], c.segment[1] + 1))
        self.exploring = bool(self.rng.random() < c.explore_prob)
        heading = self.rng.uniform(-np.pi, np.pi)
        speed = self.rng.uniform(0.0, c.explore_speed)
        climb = self.rng.uniform(-c.explore_climb, c.explore_climb)
        self.setpoint = np.array([speed * np.cos(heading), speed * np.sin(heading), climb])

    def act(self, obs: Any, info: dict) -> np.ndarray:
        c = self.config
        if self.left <= 0:
            self._new_segment()
        self.left -= 1
        state = np.asarray(info["state"], dtype=np.float64)
        target = self.platform.task(self.env.unwrapped, info)
        if not isinstance(target, GatesTarget):
            raise ValueError(f"gate flight needs a gates task, not {type(target).__name__}")
        last_gate = len(target.gates) <= 1  # passing it would end the run (module doc)
        if self.exploring or last_gate:
            v = self.setpoint.copy()
            if state[self.platform.state_layout.index("z")] < c.floor:
                v[2] = abs(v[2]) + 0.3  # climb back above the floor
            action = self.controller.track_velocity(state, v)
        else:
            frames = gate_frames(self.env)
            if frames is not None and len(frames) != len(target.gates):
                frames = None
            action = self.controller.command(state, target.gates, frames)
        noise = np.r_[self.rng.normal(0.0, c.rate_noise, 3), self.rng.normal(0.0, c.thrust_noise)]
        return np.clip(action + noise, self.low, self.high)

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        self.ds.add(s, a, s2, None, -1, int(info.get("latent", -1)), self.episode)
        self._last_info = info

    def end_episode(self) -> None:
        """Count the episode; ``meta["gates"]`` / ``meta["crashed"]`` list what each did."""
        info = getattr(self, "_last_info", {})
        self.ds.meta.setdefault("gates", []).append(int(info.get("targets_reached", 0)))
        self.ds.meta.setdefault("crashed", []).append(bool(info.get("crashed", False)))
        self.episode += 1

    def predict_next(self, s: np.ndarray, a: np.ndarray) -> None:
        return None


def collect_gate_flight(
    env_id: str,
    steps: int,
    seed: int = 0,
    config: GateFlightConfig | None = None,
    env_kwargs: dict | None = None,
) -> TransitionDataset:
    """``steps`` transitions of gate flight on ``env_id`` (episode ``e`` reset with
    ``seed + e``; the policy's RNG seeded ``seed``). Same seed, same data."""
    import sa_envs  # noqa: F401  (registers the IDs)

    if int(steps) < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    cfg = config or GateFlightConfig()
    env = gym.make(env_id, **(env_kwargs or {}))
    layout = env.unwrapped.state_layout
    meta = {"env_id": env_id, "seed": int(seed), "generator": GENERATOR,
            "config": cfg.to_dict(), "env_kwargs": dict(env_kwargs or {})}  # fmt: skip
    ds = TransitionDataset(layout.size, int(np.prod(env.action_space.shape)), 0, meta)
    policy = GateFlightPolicy(env, ds, np.random.default_rng(seed), cfg)
    try:
        run_steps(env, policy, int(steps), int(seed), platform_of(env).episode_cap)
    finally:
        env.close()
    return ds
