"""Flight near the gates in each gate's local frame (x: the plane's normal, y: along the
course), to see how the drone meets a bar. Same model as sweep_cost.py.

python results/pets-gates-E1/trace_local.py SEED '{"cost": {...}}'
"""

import json
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
import gymnasium as gym
import numpy as np
import torch

import sa_envs  # noqa: F401
from baselines.pid import gate_frames
from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.mppi import MPPI

torch.set_num_threads(1)
seed = int(sys.argv[1])
kw = json.loads(sys.argv[2])
env = gym.make("sa_envs/QuadX-GatesWind-E1-v0")
agent = SAPETSAgent.load(os.environ.get("PETS_MODEL", "/tmp/pets_gates.npz"), env)
agent.config.cost = kw.pop("cost")
cfg = agent.config.planner.with_(**kw)
agent.config.planner = cfg
agent.planner = MPPI(agent.action_low, agent.action_high, cfg, seed=0)
obs, info = env.reset(seed=seed)
agent.start_episode(False)
u = env.unwrapped
allg = [np.asarray(t).copy() for t in u.targets]
allf = gate_frames(env)
for t in range(400):
    a = agent.act(info["state"], info)
    obs, r, term, trunc, info = env.step(a.astype(np.float32))
    p = info["state"][9:12]
    k = info["targets_reached"]
    near = []
    for j in range(len(allg)):
        loc = allf[j].T @ (p - allg[j])
        if np.linalg.norm(loc) < 0.6:
            near.append(f"g{j} [{loc[0]:+.2f} {loc[1]:+.2f} {loc[2]:+.2f}]")
    if near or term:
        print(
            t,
            "reached",
            k,
            " ".join(near),
            f"r {r:.0f}" if abs(r) > 1 else "",
            "END" if term else "",
        )
    if term or trunc:
        break
