"""Train PETS, SA-PETS and SA-PETS with the oracle identifier (fitted on the dataset's true
labels) on one gate-flight dataset, and save each agent (cpu preset, seed 0).

python results/quadx-wind/prep.py E2 DATA.npz OUTDIR [methods...]
"""

import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
import gymnasium as gym
import numpy as np
import torch

import sa_envs  # noqa: F401
from baselines.compare.experiments import _filter_probe
from baselines.compare.presets import get_preset
from baselines.methods import _agent_config, build_method
from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.buffer import read_dataset
from sa_agents.pets.spec import ModelSpec
from sa_agents.situation.oracle import oracle_identifier
from sa_agents.wrappers import identifier_defaults
from sa_envs.core.platform import platform_of

torch.set_num_threads(1)
name, data_path, out = sys.argv[1], sys.argv[2], sys.argv[3]
methods = sys.argv[4:] or ["PETS", "SA-PETS", "SA-PETS-oracle"]
env_id = f"sa_envs/QuadX-GatesWind-{name}-v0"
preset = get_preset("cpu")
ds = read_dataset(data_path)
os.makedirs(out, exist_ok=True)
for m in methods:
    env = gym.make(env_id)
    t = time.time()
    if m == "SA-PETS-oracle":
        feat, cfg, meta = _filter_probe(env_id)
        X = np.array([feat(s, a, s2) for s, a, s2 in zip(ds.states, ds.actions, ds.next_states)])
        sel, ni = cfg.pop("select"), cfg.pop("n_inputs")
        ident = oracle_identifier(X, ds.latents, X.shape[1], ni, select=sel,
                                  episodes=ds.episodes, metadata=meta, **cfg)  # fmt: skip
        spec = ModelSpec.preset(platform_of(env).model("sa"))
        acfg = _agent_config(env, spec, preset, 0, identifier_defaults(env, "filter"))
        agent = SAPETSAgent(env, acfg, identifier=ident)
    else:
        agent = build_method(m, env, env_id, 0, preset).agent
    agent.train_passive(ds)
    p = agent.save(f"{out}/{m}_{name}.npz")
    print(m, name, "fit %.0f s" % (time.time() - t), "situations", len(agent.identifier.library),
          agent.history[-1] if getattr(agent, "history", None) else "", p, flush=True)
