"""Planner / cost variants on the same trained PETS model (saved by diag_pets.py at
/tmp/pets_gates.npz, or the path in $PETS_MODEL), E1 test seeds 200000.., 400-step cap.

python results/pets-gates-E1/sweep_cost.py N_EPISODES '{"cost": {...}, "horizon": 30}' ...
Each variant: its "cost" dict replaces the task-cost kwargs (default: the cpu preset's
{"tilt_limit": 0.6}); the other keys change the MPPI config. One line per variant.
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
n_ep = int(sys.argv[1])
env = gym.make("sa_envs/QuadX-GatesWind-E1-v0")
agent = SAPETSAgent.load(os.environ.get("PETS_MODEL", "/tmp/pets_gates.npz"), env)
base = agent.config.planner
for kw in [json.loads(a) for a in sys.argv[2:]]:
    kw = dict(kw)
    cost = kw.pop("cost", {"tilt_limit": 0.6})
    agent.config.cost = cost
    cfg = base.with_(**kw)
    agent.config.planner = cfg
    agent.planner = MPPI(agent.action_low, agent.action_high, cfg, seed=0)
    pol = AgentPolicy(agent)
    R, G, T, C = [], [], [], []
    t = time.time()
    for i in range(n_ep):
        ep = run_episode(env, pol, False, 200000 + i, 400, predict=False)
        R.append(ep.ret)
        G.append(ep.final_info["targets_reached"])
        T.append(ep.steps)
        fi = ep.final_info
        why = "col" if fi.get("collision") else "oob" if fi.get("out_of_bounds") else "-"
        if why != "-" and len(env.unwrapped.targets):
            d = np.linalg.norm(ep.states[-1, 9:12] - np.asarray(env.unwrapped.targets[0]))
            why += f"@{d:.2f}m"
        if why.startswith("col"):
            u = env.unwrapped
            row = u.env.contact_array[u.env.drones[0].Id].copy()
            row[u.env.drones[0].Id] = False
            hit = np.flatnonzero(row).tolist()
            st = ep.states[-1]
            why += f" z{st[11]:.2f} tilt{np.abs(st[3:5]).max():.2f} hit{hit}"
        C.append(why)
    print(
        json.dumps({"planner": kw, "cost": cost}),
        f"| reward {np.mean(R):.1f} gates {np.mean(G):.2f} | R {np.round(R, 1).tolist()} "
        f"G {G} steps {T} end {C} | {time.time() - t:.0f} s",
        flush=True,
    )
