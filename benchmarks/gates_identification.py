"""NMI of the situation ids a saved agent's identifier gives held-out gate-flight data
against the true wind condition (``latents``): the data fed in order, frozen, exactly as
``openloop.py`` labels it.

python results/quadx-wind/identification.py E1 HELDOUT.npz AGENT.npz ...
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
from sa_agents.situation.metrics import normalized_mutual_information

torch.set_num_threads(1)
name, path = sys.argv[1], sys.argv[2]
env = gym.make(f"sa_envs/QuadX-GatesWind-{name}-v0")
ds = read_dataset(path)
for p in sys.argv[3:]:
    agent = SAPETSAgent.load(p, env)
    agent.identifier.set_training(False)
    ann, _ = annotate_situations(ds, agent.layout, agent.identifier, agent.tracker.featurizer)
    ids = np.asarray(ann.situation_ids)
    known = ids >= 0
    nmi = normalized_mutual_information(ds.latents[known], ids[known])
    values, counts = np.unique(ids, return_counts=True)
    counts = dict(zip(values.tolist(), counts.tolist(), strict=True))
    print(f"{os.path.basename(p)}: NMI {nmi:.3f} over {known.mean():.1%} of rows | ids {counts}")
