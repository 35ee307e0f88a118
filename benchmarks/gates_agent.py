"""A saved agent on a gates course with one planner / cost variant applied, and how a
gate-flight episode ended: the parts :mod:`gates_sweep` and :mod:`gates_trace` share.

A *variant* is a JSON object: ``"cost"`` replaces the saved task-cost kwargs, ``"cost+"`` is
merged into them (after ``"cost"``), ``"box_low"`` / ``"box_high"`` set the planner's action
box (default: the agent's), every other key changes the MPPI config
(:meth:`~sa_agents.pets.mppi.MPPIConfig.with_`). A library module, not a script.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.mppi import MPPI
from sa_agents.rollout import Episode

TEST_SEED = 200_000
"""First test seed (the harness's ``QUAD_EVAL_SEED``: ``sa-compare quadx``'s test episodes)."""
MAX_STEPS = 400


def gates_env(name: str) -> gym.Env:
    """``sa_envs/QuadX-GatesWind-{name}-v0`` (name E1, E2 or E3)."""
    env_id = f"sa_envs/QuadX-GatesWind-{name}-v0"
    if env_id not in sa_envs.ENV_IDS:
        raise ValueError(f"unknown gates env {name!r}; have E1, E2, E3")
    return gym.make(env_id)


def parse_variant(text: str) -> dict:
    """A variant from its JSON text (``ValueError`` unless it is a JSON object)."""
    variant = json.loads(text)
    if not isinstance(variant, dict):
        raise ValueError(f"a variant must be a JSON object, got {text!r}")
    return variant


def apply_variant(agent: SAPETSAgent, base_planner, base_cost: dict, variant: dict) -> dict:
    """Set ``agent``'s cost and planner from the saved ones and ``variant``; the cost used."""
    kw = dict(variant)
    cost = kw.pop("cost", None)
    cost = dict(base_cost if cost is None else cost, **kw.pop("cost+", {}))
    low = np.asarray(kw.pop("box_low", agent.action_low), dtype=np.float64)
    high = np.asarray(kw.pop("box_high", agent.action_high), dtype=np.float64)
    agent.config.cost = cost
    agent.config.planner = base_planner.with_(**kw)
    agent.planner = MPPI(low, high, agent.config.planner, seed=0)
    return cost


def load_agent(env: gym.Env, path: str, variant: dict | None = None) -> SAPETSAgent:
    """The agent saved at ``path`` on ``env``, with ``variant`` applied."""
    agent = SAPETSAgent.load(path, env)
    apply_variant(agent, agent.config.planner, agent.config.cost.to_dict(), variant or {})
    return agent


def episode_end(env: gym.Env, ep: Episode) -> str:
    """How a gate-flight episode ended: ``-`` (gates done or time out), else ``col`` /
    ``oob`` with the distance to the next gate, height, tilt, the wind condition and, for
    a collision, the pybullet body ids the drone touched."""
    info = ep.final_info
    why = "col" if info.get("collision") else "oob" if info.get("out_of_bounds") else "-"
    if why == "-":
        return why
    u, last = env.unwrapped, ep.states[-1]
    if len(u.targets):
        why += f"@{np.linalg.norm(last[9:12] - np.asarray(u.targets[0])):.2f}m"
    why += f" z{last[11]:.2f} tilt{np.abs(last[3:5]).max():.2f} lat{info.get('latent')}"
    if why.startswith("col"):
        drone = u.env.drones[0].Id
        touching = u.env.contact_array[drone].copy()
        touching[drone] = False
        why += f" hit{np.flatnonzero(touching).tolist()}"
    return why
