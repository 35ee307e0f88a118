"""What every experiment shares: the job, the settings a job runs with, rows, training.

A job is ``(experiment, method, env, seed)``; it builds everything it needs, runs, and
returns plain rows ``{experiment, method, env, seed, metric, value[, episode]}``. Its run
settings (progress lines, the dataset cache) come in a :class:`JobContext` argument, never
from module state, so a job's rows depend on its arguments alone.

Seeds: training episodes of seed ``k`` reset with ``1000 k + i``; evaluation start/goal
pairs use ``PAIR_SEED + i`` for every method and seed, so all methods face the same pairs.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from baselines.compare.presets import Preset
from baselines.methods import PlanningMethod
from sa_agents.rollout import Episode, run_episode

PAIR_SEED = 100_000
QUAD_EVAL_SEED = 200_000


@dataclass(frozen=True)
class Job:
    """One unit of work; ``key`` names its result file (resume skips finished keys)."""

    experiment: str
    method: str
    env: str
    seed: int

    @property
    def key(self) -> str:
        env = self.env.replace("sa_envs/", "").replace("/", "_")
        method = self.method.replace("+", "plus").replace("/", "_")
        return f"{self.experiment}__{method}__{env}__s{self.seed}"

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class JobContext:
    """How a job runs, apart from what it computes: ``verbose`` prints one progress line per
    episode on stderr; ``data_cache`` is the folder where the jobs of a seed share their
    passive training data (:mod:`baselines.compare.data_cache`; ``None``: simulate it)."""

    verbose: bool = True
    data_cache: str | None = None

    def __post_init__(self) -> None:
        if self.data_cache is not None and not isinstance(self.data_cache, str | Path):
            raise ValueError(f"data_cache must be a folder or None, got {self.data_cache!r}")
        if self.data_cache is not None:
            object.__setattr__(self, "data_cache", str(self.data_cache))

    def log(self, job: Job, msg: str) -> None:
        """One progress line on stderr (workers share the terminal), when ``verbose``."""
        if self.verbose:
            print(f"[{job.key}] {msg}", file=sys.stderr, flush=True)


#: The settings of a job run outside the runner (progress lines on, no dataset cache).
DEFAULT_CONTEXT = JobContext()


def row(job: Job, metric: str, value: float | None, **extra) -> dict:
    """One result row (``None`` becomes NaN)."""
    v = float(value) if value is not None else float("nan")
    return {**job.to_dict(), "metric": metric, "value": v, **extra}


def mean(xs) -> float:
    """The mean of the finite values (NaN when there are none)."""
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.mean(xs)) if xs else float("nan")


def _train_planning(
    env: gym.Env, method: PlanningMethod, job: Job, preset: Preset, dt: float,
    budget: int | None, ctx: JobContext,
) -> list[Episode]:  # fmt: skip
    """Active training episodes (Algorithm 1); with ``budget``, until that many transitions."""
    eps = []
    i = 0
    while (budget is None and i < preset.train_episodes) or (
        budget is not None and method.transitions < budget
    ):
        cap = preset.train_max_steps
        cap = cap if budget is None else min(cap, budget - method.transitions)
        eps.append(run_episode(env, method, True, 1000 * job.seed + i, cap, dt))
        e = eps[-1]
        ctx.log(job, f"train episode {i}: return {e.ret:.2f}, {e.steps} steps, "
                     f"{method.transitions} transitions, {e.wall_s:.0f} s")  # fmt: skip
        i += 1
    return eps


def train(
    job: Job, preset: Preset, env: gym.Env, method, dt: float, budget: int | None = None,
    ctx: JobContext = DEFAULT_CONTEXT,
) -> tuple[gym.Env, list[dict]]:  # fmt: skip
    """Train ``method``; returns (env to evaluate on, training rows)."""
    if method.trains_by == "nothing":  # Sim-MPC: its model is the simulator
        return env, []
    if method.trains_by == "timesteps":
        curve = method.fit_timesteps(budget or preset.sb3_timesteps)
        return method.env, [row(job, "train_return", r["return"], episode=i)
                            for i, r in enumerate(curve)]  # fmt: skip
    eps = _train_planning(env, method, job, preset, dt, budget, ctx)
    return env, [row(job, "train_return", e.ret, episode=i) for i, e in enumerate(eps)]
