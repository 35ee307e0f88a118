import time

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401  (registers the env IDs)
from baselines.compare.presets import get_preset
from baselines.methods import build_method
from sa_agents.pets.buffer import read_dataset
from sa_agents.rollout import run_episode

env = gym.make("sa_envs/QuadX-GatesWind-E1-v0")
m = build_method("PETS", env, "sa_envs/QuadX-GatesWind-E1-v0", 0, get_preset("cpu"))
t = time.time()
ds = read_dataset("results/gate-data/gate_flight_E1_100000.npz")
m.agent.train_passive(ds)
print("fit s", time.time() - t, m.agent.history[-1], flush=True)
m.agent.save("/tmp/pets_gates.npz")
for seed in (200000, 200001):
    ep = run_episode(env, m, False, seed, 400)
    s = ep.states
    g = np.asarray(env.unwrapped.targets)
    print(
        "seed",
        seed,
        "steps",
        ep.steps,
        f"ret {ep.ret:.1f}",
        "gates",
        ep.final_info["targets_reached"],
    )
    for t in range(0, ep.steps + 1, 25):
        print(
            t,
            "pos",
            np.round(s[t, 9:12], 2),
            "rpy",
            np.round(s[t, 3:6], 2),
            "a",
            np.round(ep.actions[min(t, ep.steps - 1)], 2),
            "pred err",
            None
            if ep.predicted is None or t >= ep.steps
            else np.round(np.abs(ep.predicted[t, 9:12] - s[t + 1, 9:12]).max(), 3),
        )
