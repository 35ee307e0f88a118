"""Trace why PETS circles the gate: per step, the plan the model believes (mean-model
rollout of the planner's sequence) vs what happened, and the H-step open-loop model error
on the executed actions. Uses the model saved by diag_pets.py (/tmp/pets_gates.npz).

python results/pets-gates-E1/trace_plan.py [seed] [json cost kwargs] [json planner kwargs]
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
seed = int(sys.argv[1]) if len(sys.argv) > 1 else 200000
cost_kw = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {"tilt_limit": 0.6}
plan_kw = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
env = gym.make("sa_envs/QuadX-GatesWind-E1-v0")
agent = SAPETSAgent.load("/tmp/pets_gates.npz", env)
agent.config.cost = cost_kw
cfg = agent.config.planner.with_(**plan_kw)
agent.config.planner = cfg
agent.planner = MPPI(agent.action_low, agent.action_high, cfg, seed=0)
H = cfg.horizon
M = agent.config.model.members
lay = agent.layout


def roll(s, acts):
    out = [np.asarray(s, dtype=np.float64)]
    for a in acts:
        out.append(mean_next_state(agent.model, out[-1], a, None, M, lay))
    return np.asarray(out)


obs, info = env.reset(seed=seed)
agent.planner.reset(seed)
agent.start_episode(False)
u = env.unwrapped
S, A, PLAN, GATE, K = [info["state"].copy()], [], [], [], []
ret = 0.0
for _ in range(400):
    s = S[-1]
    gate = np.asarray(u.targets[0]).copy()
    a = agent.act(s, info)
    plan = np.vstack([a[None], agent.planner.mean_actions[:-1]])
    PLAN.append(roll(s, plan)[:, 9:12])
    GATE.append(gate)
    obs, r, term, trunc, info = env.step(a.astype(np.float32))
    ret += r
    S.append(info["state"].copy())
    A.append(a)
    K.append(info["targets_reached"])
    if term or trunc:
        break
S, A, GATE = np.asarray(S), np.asarray(A), np.asarray(GATE)
print(f"seed {seed} steps {len(A)} ret {ret:.1f} gates {K[-1]} cost {cost_kw} plan {plan_kw}")
print("gates", np.round(np.asarray(u.targets), 2).tolist() if len(u.targets) else [])
dt = 1 / 40
for t in range(0, len(A), 10):
    p = S[t, 9:12]
    d = np.linalg.norm(p - GATE[t])
    v = (S[t + 1, 9:12] - S[t, 9:12]) / dt
    tog = (GATE[t] - p) / max(d, 1e-9)
    pl = PLAN[t]
    pmin = np.linalg.norm(pl - GATE[t], axis=1).min()
    hend = min(t + H, len(A))
    if hend - t == H:
        ol = roll(S[t], A[t:hend])[-1, 9:12]
        ole = np.linalg.norm(ol - S[hend, 9:12])
    else:
        ole = np.nan
    print(
        f"{t:3d} gate{K[t - 1] if t else 0} d {d:.2f} v {np.linalg.norm(v):.2f} "
        f"v_to {v @ tog:+.2f} tilt {np.abs(S[t, 3:5]).max():.2f} "
        f"plan_dmin {pmin:.2f} plan_end_d {np.linalg.norm(pl[-1] - GATE[t]):.2f} "
        f"H-step err {ole:.3f}"
    )
