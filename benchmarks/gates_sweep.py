"""Planner / cost variants on one saved agent (prep.py) on a windy course, with each
episode's end (collision with which body and where, out of bounds, the wind condition).

python results/quadx-wind/sweep.py E2 AGENT.npz N_EPISODES '{"cost+": {...}, "sigma": 0.3}' ...
A variant's "cost+" is merged into the saved cost, "cost" replaces it; the other keys change
the MPPI config; "box_low" / "box_high" set the planner's action box (default: the env's).
Test seeds 200000.. (the harness's), 400-step cap.
"""

import json
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
import gymnasium as gym
import numpy as np
import torch

import sa_envs  # noqa: F401
from sa_agents.pets.agent import AgentPolicy, SAPETSAgent
from sa_agents.pets.mppi import MPPI
from sa_agents.rollout import run_episode

torch.set_num_threads(1)
name, path, n_ep = sys.argv[1], sys.argv[2], int(sys.argv[3])
env = gym.make(f"sa_envs/QuadX-GatesWind-{name}-v0")
agent = SAPETSAgent.load(path, env)
base, base_cost = agent.config.planner, dict(agent.config.cost)
for kw in [json.loads(a) for a in sys.argv[4:]] or [{}]:
    variant, kw = dict(kw), dict(kw)
    cost = kw.pop("cost", None)
    cost = dict(base_cost if cost is None else cost, **kw.pop("cost+", {}))
    agent.config.cost = cost
    low = np.asarray(kw.pop("box_low", agent.action_low), dtype=np.float64)
    high = np.asarray(kw.pop("box_high", agent.action_high), dtype=np.float64)
    cfg = base.with_(**kw)
    agent.config.planner = cfg
    agent.planner = MPPI(low, high, cfg, seed=0)
    pol = AgentPolicy(agent)
    R, G, T, C = [], [], [], []
    t = time.time()
    for i in range(n_ep):
        ep = run_episode(env, pol, False, 200000 + i, 400, predict=False)
        R.append(ep.ret)
        fi = ep.final_info
        G.append(fi["targets_reached"])
        T.append(ep.steps)
        why = "col" if fi.get("collision") else "oob" if fi.get("out_of_bounds") else "-"
        if why != "-":
            u = env.unwrapped
            st = ep.states[-1]
            if len(u.targets):
                why += f"@{np.linalg.norm(st[9:12] - np.asarray(u.targets[0])):.2f}m"
            why += f" z{st[11]:.2f} tilt{np.abs(st[3:5]).max():.2f} lat{fi.get('latent')}"
            if why.startswith("col"):
                row = u.env.contact_array[u.env.drones[0].Id].copy()
                row[u.env.drones[0].Id] = False
                why += f" hit{np.flatnonzero(row).tolist()}"
        C.append(why)
    print(
        json.dumps({"variant": variant, "cost": cost}),
        f"| reward {np.mean(R):.1f} gates {np.mean(G):.2f} | R {np.round(R, 1).tolist()} "
        f"G {G} steps {T} end {C} | {time.time() - t:.0f} s",
        flush=True,
    )
