"""Markdown table of the part-2 runs' per-job JSON (mean ± std over seeds, and per seed).

python results/quadx-wind/summarize.py results/quadx-wind/part2-E2 results/quadx-wind/part2-E3
"""

import glob
import json
import sys

import numpy as np

print("| env | method | seeds | reward | gates / episode | success | steps | per-seed reward | per-seed gates |")
print("|---|---|---|---|---|---|---|---|---|")
for out in sys.argv[1:]:
    rows = {}
    for f in sorted(glob.glob(f"{out}/jobs/*.json")):
        j = json.load(open(f))
        d = {r["metric"]: r["value"] for r in j["rows"]}
        _, method, env, seed = f.rsplit("/", 1)[-1][:-5].split("__")
        rows.setdefault((env, method), []).append((seed, d))
    order = {"SA-PETS": 0, "PETS": 1, "PID": 2}
    for (env, method), runs in sorted(rows.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 9))):
        def col(k):
            v = np.array([d[k] for _, d in runs])
            return v, f"{v.mean():.1f} ± {v.std():.1f}" if k != "success_rate" else f"{v.mean():.2f}"
        r, rs = col("reward")
        g, gs = col("gates_reached")
        _, ss = col("success_rate")
        _, st = col("episode_steps")
        print(f"| {env.split('-')[-2]} | {method} | {len(runs)} | {rs} | {gs} | {ss} | {st} | "
              f"{' / '.join(f'{x:.0f}' for x in r)} | {' / '.join(f'{x:.1f}' for x in g)} |")
