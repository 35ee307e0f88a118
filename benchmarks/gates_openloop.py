"""H-step open-loop position error of saved agents on held-out gate-flight data, by wind
condition: the ensemble-mean model rolled on the recorded actions from every start whose
next H steps stay in one episode (and, for "same", in one condition), with the symbol the
agent's identifier had online at the start (held constant, as the planner does).

python results/quadx-wind/openloop.py E2 HELDOUT.npz H AGENT.npz ...
"""

import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
import gymnasium as gym
import numpy as np
import torch

import sa_envs  # noqa: F401
from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.buffer import annotate_situations, read_dataset

torch.set_num_threads(1)
name, path, H = sys.argv[1], sys.argv[2], int(sys.argv[3])
env = gym.make(f"sa_envs/QuadX-GatesWind-{name}-v0")
ds = read_dataset(path)
n = len(ds)
ok = np.array([t + H <= n and (ds.episodes[t:t + H] == ds.episodes[t]).all()
               for t in range(n)])  # fmt: skip
same = np.array([ok[t] and (ds.latents[t:t + H] == ds.latents[t]).all() for t in range(n)])
starts = np.flatnonzero(ok)[::5]
for p in sys.argv[4:]:
    agent = SAPETSAgent.load(p, env)
    model, M = agent.model, agent.config.model.members
    sym = None
    if model.spec.uses_symbol:
        agent.identifier.set_training(False)
        ann, _ = annotate_situations(ds, agent.layout, agent.identifier, agent.tracker.featurizer)
        sym = torch.as_tensor(ann.symbols[starts], dtype=torch.float32)
    s = torch.as_tensor(ds.states[starts], dtype=torch.float32)
    B = len(starts)
    errs = np.zeros((B, H))
    with torch.no_grad():
        cur = s.repeat_interleave(M, 0)
        members = torch.arange(M).repeat(B)
        sy = None if sym is None else sym.repeat_interleave(M, 0)
        for h in range(H):
            a = torch.as_tensor(ds.actions[starts + h], dtype=torch.float32).repeat_interleave(M, 0)
            nxt = model.step(cur, a, sy, members, sample=False)
            # ensemble mean (positions / velocities: plain mean is fine, no angles used here)
            mean = nxt.reshape(B, M, -1).mean(1)
            cur = mean.repeat_interleave(M, 0)
            errs[:, h] = np.linalg.norm(mean[:, 9:12].numpy() - ds.next_states[starts + h, 9:12], axis=1)
    lat = ds.latents[starts]
    sm = same[starts]
    row = [f"{os.path.basename(p)}: H={H} pos err median (m) all {np.median(errs[:, -1]):.3f}"]
    for k in np.unique(lat):
        sel = (lat == k) & sm
        row.append(f"cond{k} {np.median(errs[sel, -1]):.3f} (h10 {np.median(errs[sel, 9]):.3f}, n={sel.sum()})")
    print(" | ".join(row), flush=True)
