"""One episode of a saved agent on a windy course, every 5 steps: wind condition, the
situation the agent holds, distance to the gate, speed, tilt, thrust, the plan's best cost,
the mean-model end point of the plan vs where the drone really was H steps later.

python results/quadx-wind/trace.py E2 AGENT.npz SEED ['{"cost+": {...}, planner kwargs}']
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
from sa_agents.pets.agent import SAPETSAgent, mean_next_state
from sa_agents.pets.mppi import MPPI

torch.set_num_threads(1)
name, path, seed = sys.argv[1], sys.argv[2], int(sys.argv[3])
kw = json.loads(sys.argv[4]) if len(sys.argv) > 4 else {}
env = gym.make(f"sa_envs/QuadX-GatesWind-{name}-v0")
agent = SAPETSAgent.load(path, env)
agent.config.cost = dict(agent.config.cost, **kw.pop("cost+", {}))
cfg = agent.config.planner.with_(**kw)
agent.config.planner = cfg
agent.planner = MPPI(agent.action_low, agent.action_high, cfg, seed=0)
H, M, lay = cfg.horizon, agent.config.model.members, agent.layout


def roll(s, acts, sym):
    out = [np.asarray(s, dtype=np.float64)]
    for a in acts:
        out.append(mean_next_state(agent.model, out[-1], a, sym, M, lay))
    return np.asarray(out)


obs, info = env.reset(seed=seed)
agent.planner.reset(seed)
agent.start_episode(False)
u = env.unwrapped
S, A, PLAN, GATE, LAT, SID, BEST = [info["state"].copy()], [], [], [], [], [], []
ret = 0.0
for _ in range(400):
    s = S[-1]
    GATE.append(np.asarray(u.targets[0]).copy() if len(u.targets) else np.full(3, np.nan))
    a = agent.act(s, info)
    sym = agent.symbol if agent.config.model.uses_symbol else None
    plan = np.vstack([a[None], agent.planner.mean_actions[:-1]])
    PLAN.append(roll(s, plan, sym)[:, 9:12])
    BEST.append(agent.planner.last_info["best_cost"])
    LAT.append(info.get("latent"))
    SID.append(agent.tracker.current.id)
    obs, r, term, trunc, info = env.step(a.astype(np.float32))
    ret += r
    agent.observe(s, a, info["state"], info)
    S.append(info["state"].copy())
    A.append(a)
    if term or trunc:
        break
S, A = np.asarray(S), np.asarray(A)
fi = info
print(f"seed {seed} steps {len(A)} ret {ret:.1f} gates {fi['targets_reached']} "
      f"collision {fi.get('collision')} oob {fi.get('out_of_bounds')} cost {agent.config.cost}")  # fmt: skip
for t in range(0, len(A), 5):
    p = S[t, 9:12]
    d = np.linalg.norm(p - GATE[t])
    v = S[t, 6:9]
    hend = min(t + H, len(A))
    pe = np.linalg.norm(PLAN[t][hend - t] - S[hend, 9:12])
    print(f"{t:3d} lat {LAT[t]} sid {SID[t]} d {d:.2f} pos {np.round(p, 2)} |v| {np.linalg.norm(v):.2f} "
          f"tilt {np.abs(S[t, 3:5]).max():.2f} a {np.round(A[t], 2)} best {BEST[t]:.0f} "
          f"plan-vs-real@{hend - t} {pe:.2f}")  # fmt: skip
