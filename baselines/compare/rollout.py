"""One episode loop for every method, recording what the metrics need.

Keeping a single loop (instead of each method's own) means every method is scored on
exactly the same steps: same reset seeds and options, same step cap, same recorded states.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np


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
    method,
    train: bool,
    seed: int | None,
    max_steps: int,
    dt: float,
    options: dict | None = None,
) -> Episode:
    """Run ``method`` for one episode of at most ``max_steps`` (see :mod:`baselines.methods`)."""
    t0 = time.perf_counter()
    fit = method.begin_episode(train)
    obs, info = env.reset(seed=seed, options=options)
    method.start_episode(train)
    states = [np.asarray(info["state"], dtype=np.float64)]
    actions, predicted, latents, wp_times = [], [], [], []
    any_prediction = False
    ret, success, plan_s, last_wp = 0.0, False, 0.0, int(info["targets_reached"])
    low, high = env.action_space.low, env.action_space.high
    for step in range(max_steps):
        s = states[-1]
        tp = time.perf_counter()
        a = np.clip(np.asarray(method.act(obs, info), dtype=np.float64), low, high)
        plan_s += time.perf_counter() - tp
        pred = None if train else method.predict_next(s, a)  # scored on test episodes only
        obs, r, terminated, truncated, info = env.step(a.astype(env.action_space.dtype))
        s2 = np.asarray(info["state"], dtype=np.float64)
        method.observe(s, a, s2, info)
        states.append(s2)
        actions.append(a)
        latents.append(int(info.get("latent", -1)))
        any_prediction |= pred is not None
        predicted.append(np.full_like(s2, np.nan) if pred is None else np.asarray(pred))
        ret += float(r)
        wp = int(info["targets_reached"])
        if wp > last_wp:
            wp_times.extend([(step + 1) * dt] * (wp - last_wp))
            last_wp = wp
        success = bool(info["success"])
        if terminated or truncated:
            break
    method.end_episode()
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
