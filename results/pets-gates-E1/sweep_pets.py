import json
import sys
import time

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the env IDs)
from sa_agents.pets.agent import AgentPolicy, SAPETSAgent
from sa_agents.pets.mppi import MPPI
from sa_agents.rollout import run_episode

env = gym.make("sa_envs/QuadX-GatesWind-E1-v0")
agent = SAPETSAgent.load("/tmp/pets_gates.npz", env)
base = agent.config.planner
print("base", base, agent.config.cost, flush=True)
for kw in [json.loads(a) for a in sys.argv[1:]]:
    kw = dict(kw)
    cost = kw.pop("cost", {"tilt_limit": 0.6})
    agent.config.cost = cost
    cfg = base.with_(**kw)
    agent.config.planner = cfg
    agent.planner = MPPI(agent.action_low, agent.action_high, cfg, seed=0)
    pol = AgentPolicy(agent)
    R = []
    G = []
    t = time.time()
    for i in range(3):
        ep = run_episode(env, pol, False, 200000 + i, 400, predict=False)
        R.append(ep.ret)
        G.append(ep.final_info["targets_reached"])
    print(kw, cost, "reward", np.round(R, 1), "gates", G, "%.0f s" % (time.time() - t), flush=True)
