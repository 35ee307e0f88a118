"""The one episode loop: a policy adapter in, the episode's transitions and metrics out.

SA-PETS's own training and test episodes, every method of the comparison harness, data
collection and detection all run :func:`run_episode` (or :func:`run_steps`, episodes until
a transition budget), so every consumer acts on exactly the same steps: the same reset
seeds and options, the same step cap, actions clipped to the box the same way, the same
recorded states.

A policy (:class:`EpisodePolicy`) is told when an episode begins (before ``env.reset``, where
a model-based agent retrains), when it has started (after ``env.reset``), acts on
``(obs, info)``, observes every transition ``(s, a, s', info)`` (``s`` = ``info["state"]``,
``a`` as clipped to the action box) and, on test episodes, may say what state it expected
(control inconsistency). :class:`ExplorerPolicy` adapts the platforms' exploratory policies.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from sa_envs.core.platform import Explorer, platform_of


class EpisodePolicy(Protocol):
    """What :func:`run_episode` drives (the harness's methods, SA-PETS, explorers)."""

    def begin_episode(self, train: bool) -> dict:
        """Before ``env.reset``; returns what it did (e.g. a model fit's history)."""
        ...

    def start_episode(self, train: bool) -> None:
        """After ``env.reset``."""
        ...

    def act(self, obs: Any, info: dict) -> np.ndarray: ...

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None: ...

    def end_episode(self) -> None: ...

    def predict_next(self, s: np.ndarray, a: np.ndarray) -> np.ndarray | None:
        """The state the policy's model expects after ``a`` from ``s`` (``None``: no model)."""
        ...


@dataclass
class Episode:
    """What happened in one episode (states include the initial one: ``T + 1`` rows)."""

    states: np.ndarray
    actions: np.ndarray
    predicted: np.ndarray | None  # [T, S] model's mean next state per command (test only)
    latents: np.ndarray
    ret: float
    success: bool
    steps: int
    sim_time: float
    waypoint_times: list[float] = field(default_factory=list)
    fit: dict = field(default_factory=dict)
    plan_ms: float = float("nan")
    wall_s: float = 0.0
    final_info: dict = field(default_factory=dict)


def run_episode(
    env: gym.Env,
    policy: EpisodePolicy,
    train: bool,
    seed: int | None = None,
    max_steps: int | None = None,
    dt: float | None = None,
    options: dict | None = None,
    predict: bool | None = None,
) -> Episode:
    """Run ``policy`` for one episode of at most ``max_steps`` (``None``: until the env ends it).

    ``dt``: seconds per step (default: the env's platform ``control_dt``), for the sim time
    and the time to each target. ``predict``: ask the policy for its predicted next state
    (default: on test episodes, where control inconsistency is scored).
    """
    if max_steps is not None and int(max_steps) < 0:
        raise ValueError(f"max_steps must be >= 0 or None, got {max_steps}")
    dt = platform_of(env).control_dt if dt is None else float(dt)
    predict = (not train) if predict is None else bool(predict)
    t0 = time.perf_counter()
    fit = policy.begin_episode(train)
    obs, info = env.reset(seed=seed, options=options)
    policy.start_episode(train)
    states = [np.asarray(info["state"], dtype=np.float64)]
    actions, predicted, latents, wp_times = [], [], [], []
    any_prediction = False
    ret, success, plan_s, last_wp = 0.0, False, 0.0, int(info["targets_reached"])
    space = env.action_space
    step = 0
    while max_steps is None or step < max_steps:
        s = states[-1]
        tp = time.perf_counter()
        a = np.clip(np.asarray(policy.act(obs, info), dtype=np.float64), space.low, space.high)
        plan_s += time.perf_counter() - tp
        pred = policy.predict_next(s, a) if predict else None
        obs, r, terminated, truncated, info = env.step(a.astype(space.dtype))
        s2 = np.asarray(info["state"], dtype=np.float64)
        policy.observe(s, a, s2, info)
        states.append(s2)
        actions.append(a)
        latents.append(int(info.get("latent", -1)))
        any_prediction |= pred is not None
        predicted.append(np.full_like(s2, np.nan) if pred is None else np.asarray(pred))
        ret += float(r)
        step += 1
        wp = int(info["targets_reached"])
        if wp > last_wp:
            wp_times.extend([step * dt] * (wp - last_wp))
            last_wp = wp
        success = bool(info["success"])
        if terminated or truncated:
            break
    policy.end_episode()
    n = len(actions)
    return Episode(
        states=np.asarray(states),
        actions=np.asarray(actions).reshape(n, -1),
        predicted=np.asarray(predicted) if any_prediction else None,
        latents=np.asarray(latents, dtype=np.int64),
        ret=ret,
        success=success,
        steps=n,
        sim_time=n * dt,
        waypoint_times=wp_times,
        fit=fit,
        plan_ms=1e3 * plan_s / max(n, 1),
        wall_s=time.perf_counter() - t0,
        final_info=info,
    )


def run_steps(
    env: gym.Env,
    policy: EpisodePolicy,
    steps: int,
    seed: int,
    episode_cap: int | None = None,
    train: bool = True,
    dt: float | None = None,
) -> list[Episode]:
    """Episodes until ``steps`` transitions in all (a stream for collection or detection).

    Episode ``e`` resets with seed ``seed + e`` and ends on termination, truncation, after
    ``episode_cap`` steps, or when the budget is spent (``train``, ``dt``: as for
    :func:`run_episode`).
    """
    if int(steps) < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    if episode_cap is not None and int(episode_cap) < 1:
        raise ValueError(f"episode_cap must be >= 1 or None, got {episode_cap}")
    episodes: list[Episode] = []
    done = 0
    while done < steps:
        cap = steps - done if episode_cap is None else min(int(episode_cap), steps - done)
        ep = run_episode(env, policy, train, seed + len(episodes), cap, dt)
        episodes.append(ep)
        done += ep.steps
    return episodes


class ExplorerPolicy:
    """An exploratory policy (``explorer(obs, info, rng) -> action``, optional ``reset()``)
    as an :class:`EpisodePolicy`; ``rng`` is shared by all its episodes."""

    def __init__(self, explorer: Explorer, rng: np.random.Generator):
        if not callable(explorer):
            raise TypeError(f"explorer must be callable (obs, info, rng) -> action: {explorer!r}")
        self.explorer = explorer
        self.rng = rng

    def begin_episode(self, train: bool) -> dict:
        return {}

    def start_episode(self, train: bool) -> None:
        reset = getattr(self.explorer, "reset", None)
        if reset is not None:
            reset()

    def act(self, obs: Any, info: dict) -> np.ndarray:
        return self.explorer(obs, info, self.rng)

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        """Nothing to learn."""

    def end_episode(self) -> None:
        """Nothing to close."""

    def predict_next(self, s: np.ndarray, a: np.ndarray) -> None:
        return None
