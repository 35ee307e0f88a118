import sys, json
sys.path.insert(0, sys.argv[1] + "/examples")
import bench_envs, sa_agents
assert sa_agents.__file__.startswith(sys.argv[1]), sa_agents.__file__
env_id, steps, seed = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
out = {str(p): bench_envs.bench(env_id, steps, seed, p) for p in bench_envs.PRESETS}
print(json.dumps(out))
