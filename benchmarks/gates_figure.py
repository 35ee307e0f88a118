"""One figure of ``sa-compare quadx`` runs (issue 13's part 2): reward and gates per episode
on E1-E3 per method, the bar the mean over seeds and each dot one seed (its test episodes'
mean).

    python benchmarks/gates_figure.py results/quadx-wind/part2-E1 results/quadx-wind/part2-E2 \\
        results/quadx-wind/part2-E3 --out results/quadx-wind/part2.png
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from gates_summary import seed_metrics  # noqa: E402

from sa_agents.util import write_atomic  # noqa: E402

METHODS = ("SA-PETS", "PETS", "PID")
COLORS = {"SA-PETS": "tab:blue", "PETS": "tab:orange", "PID": "tab:gray"}
PANELS = (("reward", "reward"), ("gates_reached", "gates per episode"))


def figure(run_dirs: list[str]):
    """The figure (matplotlib ``Figure``)."""
    runs = seed_metrics(run_dirs)
    envs = sorted({env.split("-")[-2] for env, _ in runs})  # E1 / E2 / E3
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    width = 0.8 / len(METHODS)
    for ax, (metric, label) in zip(axes, PANELS, strict=True):
        for i, m in enumerate(METHODS):
            for e, env in enumerate(envs):
                v = [
                    x[metric]
                    for (env_id, method), seeds in runs.items()
                    if method == m and env_id.split("-")[-2] == env
                    for _, x in seeds
                ]
                if not v:
                    continue
                x = e + (i - (len(METHODS) - 1) / 2) * width
                ax.bar(x, np.mean(v), width * 0.9, color=COLORS[m], label=m if e == 0 else None)
                ax.plot([x] * len(v), v, "k.", ms=4)
        ax.set_xticks(range(len(envs)), envs)
        ax.set_ylabel(label)
        ax.axhline(0, color="k", lw=0.5)
    axes[0].legend(frameon=False, fontsize=8)
    fig.suptitle("QuadX gates under switching wind (bars: mean of seeds; dots: seeds)", fontsize=9)
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="sa-compare --out folders")
    parser.add_argument("--out", required=True, help="the figure (.png)")
    args = parser.parse_args(argv)
    fig = figure(args.runs)
    write_atomic(args.out, lambda f: fig.savefig(f, format="png", dpi=120), binary=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
