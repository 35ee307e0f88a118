import timeit

import gymnasium as gym
import numpy as np

import sa_envs
from sa_agents.situation import TransitionFeaturizer
from sa_agents.situation.tracker import SituationTracker, no_situation

res = []
for env_id in ["sa_envs/UGV-Terrain-D1-v0", "sa_envs/QuadX-GatesWind-E3-v0", "sa_envs/ASV-LakeWaves-v0"]:
    p = sa_envs.platform_for(env_id)
    env = gym.make(env_id); space = env.action_space; env.close()
    f = TransitionFeaturizer(p.state_layout, p.action_dim)
    ans = no_situation(np.zeros(1))
    class Null:
        dim = f.dim; symbol_dim = 1
        def step(self, x): return ans
        def end_run(self): return None
        def symbol_of(self, i): return np.zeros(1)
    tr = SituationTracker(f, Null(), action_space=space)
    rng = np.random.default_rng(0)
    S = rng.normal(size=(1000, p.state_layout.size)); A = [space.sample() for _ in range(1000)]
    tr.reset(S[0])
    def run():
        for i in range(1, 1000): tr.step(A[i], S[i])
    best = min(timeit.repeat(run, number=1, repeat=7)) / 999
    res.append(f"{env_id.split('/')[1]} {1e6*best:.1f} us")
print("; ".join(res))
