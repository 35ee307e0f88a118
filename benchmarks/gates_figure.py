"""One figure of issue 13's part 2 on the quadrotor: reward and gates per episode on E1-E3,
per method, the bar the mean over seeds and each dot one seed (its 10 test episodes' mean).

python results/quadx-wind/figure.py results/quadx-wind/part2-E1 results/quadx-wind/part2-E2 \
    results/quadx-wind/part2-E3 --out results/quadx-wind/part2.png
"""

import argparse
import glob
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

METHODS = ("SA-PETS", "PETS", "PID")
COLORS = {"SA-PETS": "tab:blue", "PETS": "tab:orange", "PID": "tab:gray"}

ap = argparse.ArgumentParser()
ap.add_argument("runs", nargs="+")
ap.add_argument("--out", required=True)
args = ap.parse_args()

values: dict[tuple[str, str, str], list[float]] = {}
envs: list[str] = []
for out in args.runs:
    for f in sorted(glob.glob(f"{out}/jobs/*.json")):
        job = json.load(open(f))
        d = {r["metric"]: r["value"] for r in job["rows"] if "episode" not in r}
        env = job["job"]["env"].split("-")[-2]  # E1 / E2 / E3
        if env not in envs:
            envs.append(env)
        for metric in ("reward", "gates_reached"):
            values.setdefault((env, job["job"]["method"], metric), []).append(d[metric])

fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
width = 0.8 / len(METHODS)
for ax, metric, label in zip(axes, ("reward", "gates_reached"), ("reward", "gates per episode")):
    for i, m in enumerate(METHODS):
        for e, env in enumerate(envs):
            v = values.get((env, m, metric))
            if not v:
                continue
            x = e + (i - (len(METHODS) - 1) / 2) * width
            ax.bar(x, np.mean(v), width * 0.9, color=COLORS[m], label=m if e == 0 else None)
            ax.plot([x] * len(v), v, "k.", ms=4)
    ax.set_xticks(range(len(envs)), envs)
    ax.set_ylabel(label)
    ax.axhline(0, color="k", lw=0.5)
axes[0].legend(frameon=False, fontsize=8)
fig.suptitle("QuadX gates under switching wind: 100k gate-flight transitions, cpu preset "
             "(bars: mean of 3 seeds; dots: seeds)", fontsize=9)  # fmt: skip
fig.tight_layout()
fig.savefig(args.out, dpi=120)
print(f"wrote {args.out}")
