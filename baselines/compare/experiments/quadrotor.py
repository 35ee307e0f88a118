"""``sa-compare quadx``: the quadrotor gates task's reward after a fixed transition budget."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from baselines.compare.experiments.common import (
    DEFAULT_CONTEXT,
    QUAD_EVAL_SEED,
    Job,
    JobContext,
    mean,
    row,
    train,
)
from baselines.compare.presets import Preset
from baselines.compare.streams import quad_data
from baselines.dubins import control_dt
from baselines.methods import build_method
from sa_agents.rollout import run_episode


def quadx(job: Job, preset: Preset, ctx: JobContext = DEFAULT_CONTEXT) -> list[dict]:
    """Train on ``preset.quad_budget`` transitions, then the task reward over test episodes.

    Model-based methods learn passively, as in the paper: one dataset (the same for every
    method of a seed, :func:`~baselines.compare.streams.quad_data`, shared through
    ``ctx.data_cache``) is fed in order through the identifier, then the model is trained.
    SB3 methods get the same number of environment steps in their own loop; PID trains on
    nothing.
    """
    env = gym.make(job.env)
    dt = control_dt(env)
    method = build_method(job.method, env, job.env, job.seed, preset)
    cap = min(int(env.unwrapped.max_steps), preset.eval_max_steps)
    if method.trains_by in ("timesteps", "nothing"):
        env, rows = train(job, preset, env, method, dt, budget=preset.quad_budget, ctx=ctx)
    else:  # the paper's quadrotor protocol: passive, from a dataset of transitions
        seed = 1000 * job.seed + 1
        data = quad_data(job.env, preset.quad_budget, seed, preset, ctx.data_cache)
        method.agent.train_passive(data)
        ctx.log(job, f"trained passively on {len(data)} {preset.quad_data} transitions")
        rows = []
    rewards, gates, done, steps = [], [], [], []
    for i in range(preset.quad_eval_episodes):
        ep = run_episode(env, method, False, QUAD_EVAL_SEED + i, cap, dt)
        ctx.log(job, f"test episode {i + 1}/{preset.quad_eval_episodes}: reward {ep.ret:.1f}")
        rewards.append(ep.ret)
        gates.append(ep.final_info["targets_reached"])
        done.append(ep.success)
        steps.append(ep.steps)
    env.close()
    return rows + [
        row(job, "reward", mean(rewards)),
        row(job, "reward_std", float(np.std(rewards))),
        row(job, "gates_reached", mean(gates)),
        row(job, "success_rate", mean(done)),
        row(job, "episode_steps", mean(steps)),
        row(job, "train_transitions", method.transitions),
        row(job, "situations", method.situations),
    ]
