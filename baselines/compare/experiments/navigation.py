"""``sa-compare navigate`` and ``sa-compare curves``: goal reaching over seeded start/goal
pairs, and learning curves in the Inspection World."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from baselines.compare.experiments.common import (
    DEFAULT_CONTEXT,
    PAIR_SEED,
    Job,
    JobContext,
    mean,
    row,
    train,
)
from baselines.compare.presets import Preset
from baselines.dubins import control_dt
from baselines.methods import build_method
from sa_agents.rollout import run_episode

POSE = slice(0, 6)  # x, y, z, roll, pitch, yaw in the ground layout


def navigate(job: Job, preset: Preset, ctx: JobContext = DEFAULT_CONTEXT) -> list[dict]:
    """Train on the world, then drive ``preset.pairs`` seeded start/goal pairs (test phase).

    Per job: success rate, and over the pairs the mean position jerk, orientation vibration,
    orientation jerk (:mod:`baselines.metrics`), control inconsistency (model-based methods),
    time to goal over the successful pairs, plan time per step. Per pair (rows with a
    ``pair`` key, the pair's index: the same start and goal for every method and seed):
    ``pair_success`` (1 or 0), ``pair_steps`` and ``pair_goal_distance`` (m, at the end), so
    that methods can be compared pair by pair (:func:`~baselines.compare.report.paired`).
    """
    from baselines.metrics import control_inconsistency, success_rate, trajectory_metrics

    env = gym.make(job.env)
    dt = control_dt(env)
    method = build_method(job.method, env, job.env, job.seed, preset)
    env, rows = train(job, preset, env, method, dt, ctx=ctx)
    successes, per_pair, ci, goal_t, plan = [], [], [], [], []
    for p in range(preset.pairs):
        ep = run_episode(env, method, False, PAIR_SEED + p, preset.eval_max_steps, dt)
        ctx.log(job, f"pair {p + 1}/{preset.pairs}: {'reached' if ep.success else 'failed'} "
                     f"in {ep.steps} steps, {ep.wall_s:.0f} s")  # fmt: skip
        successes.append(ep.success)
        rows.append(row(job, "pair_success", float(ep.success), pair=p))
        rows.append(row(job, "pair_steps", ep.steps, pair=p))
        rows.append(row(job, "pair_goal_distance", ep.final_info["distance_to_goal"], pair=p))
        per_pair.append(
            trajectory_metrics(ep.states, dt, ep.success, layout=env.unwrapped.state_layout)
        )
        if ep.predicted is not None and np.isfinite(ep.predicted).all():
            ci.append(control_inconsistency(ep.predicted[:, POSE], ep.states[1:, POSE],
                                            angle_columns=(3, 4, 5)))  # fmt: skip
        if ep.success:
            goal_t.append(ep.sim_time)
        plan.append(ep.plan_ms)
    env.close()
    rows.append(row(job, "success_rate", success_rate(successes)))
    for k in ("position_jerk", "orientation_vibration", "orientation_jerk"):
        rows.append(row(job, k, mean(m[k] for m in per_pair)))
    rows.append(row(job, "control_inconsistency", mean(ci)))
    rows.append(row(job, "time_to_goal_s", mean(goal_t)))
    rows.append(row(job, "plan_ms", mean(plan)))
    rows.append(row(job, "situations", method.situations))
    return rows


def curves(job: Job, preset: Preset, ctx: JobContext = DEFAULT_CONTEXT) -> list[dict]:
    """Inspection World learning curves: waypoints reached and time to each, per episode."""
    env = gym.make(job.env)
    dt = control_dt(env)
    method = build_method(job.method, env, job.env, job.seed, preset)
    rows = []
    if method.trains_by == "timesteps":  # SB3: Monitor returns (= waypoints reached here)
        for i, r in enumerate(method.fit_timesteps(preset.sb3_timesteps)):
            rows.append(row(job, "waypoints", r["return"], episode=i))
        return rows
    for i in range(preset.curve_episodes):
        ep = run_episode(env, method, True, 1000 * job.seed + i, preset.curve_max_steps, dt)
        ctx.log(job, f"episode {i + 1}/{preset.curve_episodes}: {ep.ret:.0f} waypoints, "
                     f"{ep.steps} steps")  # fmt: skip
        rows.append(row(job, "waypoints", ep.final_info["targets_reached"], episode=i))
        rows.append(row(job, "return", ep.ret, episode=i))
        rows.append(row(job, "episode_time_s", ep.sim_time, episode=i))
        for k, t in enumerate(ep.waypoint_times):
            rows.append(row(job, f"time_to_waypoint_{k + 1}_s", t, episode=i))
    env.close()
    rows.append(row(job, "situations", method.situations))
    return rows
