"""Before (B: tracker/features at 1a1182f) vs after (A), interleaved per env and repeat."""
import json
import os
import subprocess
import sys

import numpy as np

ids = sys.argv[1].split(","); steps = int(sys.argv[2]); reps = int(sys.argv[3])
env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
res = {}
for e in ids:
    for r in range(reps):
        for tree in ("/tmp/w/B", "/tmp/w/A"):
            envp = dict(env, PYTHONPATH=tree)
            o = subprocess.run([sys.executable, "/tmp/w/ab_one.py", tree, e, str(steps), str(r)],
                               capture_output=True, text=True, env=envp, cwd=tree)
            if o.returncode:
                print(o.stderr[-2000:]); sys.exit(1)
            res.setdefault(e, {}).setdefault(tree[-1], []).append(json.loads(o.stdout.strip().splitlines()[-1]))
    row = [e]
    for t in "BA":
        runs = res[e][t]
        raw = np.median([x["None"][0] for x in runs])
        row.append(f"{raw:,.0f}")
        for p in ("paper", "filter"):
            ov = np.median([x["None"][0] / x[p][0] - 1 for x in runs])
            own = np.median([(1 / x[p][0] - x[p][2]) * x["None"][0] - 1 for x in runs])
            idn = np.median([x[p][2] * 1e3 for x in runs])
            row.append(f"{ov:+.0%} ({own:+.0%}; id {idn:.2f} ms)")
    print("| `" + row[0] + "` | " + " | ".join(row[1:]) + " |", flush=True)
    json.dump(res, open("/tmp/w/ab_raw.json", "w"))
