"""Tables and figures from result rows (never from inside a run).

- :func:`summarize`: mean, std and count over seeds per (env, method, metric); per-episode
  rows (learning curves) are summarized separately by :func:`curve_summary`, per-pair rows
  (navigate's start/goal pairs) by :func:`paired`.
- :func:`paired`: two methods on the same (seed, start/goal pair) trials: how often only one
  of them reached the goal, and the exact sign test (McNemar's) on those discordant trials.
- :func:`markdown_table`: one table per env, methods as rows, ``mean ± std`` cells.
- :func:`make_figures`: grouped bar charts (one per metric) and learning curves (mean ± std
  over seeds), written as PNG with the non-interactive Agg backend.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

LOWER_IS_BETTER = {
    "position_jerk", "orientation_vibration", "orientation_jerk", "control_inconsistency",
    "time_to_goal_s", "plan_ms", "nll", "mse", "mse_normalized", "median_lag",
    "episode_time_s",
}  # fmt: skip


def _finite(xs) -> list[float]:
    return [float(x) for x in xs if x is not None and np.isfinite(x)]


def summarize(rows: list[dict]) -> list[dict]:
    """``{env, method, metric, mean, std, n, n_total}`` over seeds (rows without an
    ``episode`` or ``pair`` key)."""
    groups: dict[tuple, list] = defaultdict(list)
    for r in rows:
        if "episode" in r or "pair" in r:
            continue
        groups[(r["env"], r["method"], r["metric"])].append(r["value"])
    out = []
    for (env, method, metric), vals in groups.items():
        v = _finite(vals)
        out.append({
            "env": env, "method": method, "metric": metric,
            "mean": float(np.mean(v)) if v else float("nan"),
            "std": float(np.std(v)) if v else float("nan"),
            "n": len(v), "n_total": len(vals),
        })  # fmt: skip
    return out


def curve_summary(rows: list[dict]) -> dict[tuple, dict[int, tuple[float, float, int]]]:
    """``{(env, method, metric): {episode: (mean, std, n)}}`` over seeds."""
    groups: dict[tuple, dict[int, list]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if "episode" in r:
            groups[(r["env"], r["method"], r["metric"])][int(r["episode"])].append(r["value"])
    out: dict[tuple, dict[int, tuple[float, float, int]]] = {}
    for k, eps in groups.items():
        out[k] = {}
        for e, vals in sorted(eps.items()):
            v = _finite(vals)
            if v:
                out[k][e] = (float(np.mean(v)), float(np.std(v)), len(v))
    return out


def paired(rows: list[dict], methods: list[str], metric: str = "pair_success") -> list[dict]:
    """The first of ``methods`` against each other one, trial by trial, per env.

    A trial is a (seed, pair) both methods ran (``metric`` rows with a ``pair`` key, values 1
    for success and 0 for failure). Per (env, method): ``n`` trials, ``both``, ``neither``,
    ``only_first`` (the first method reached the goal and this one did not), ``only_other``,
    and ``p`` the exact two-sided sign test of ``only_first`` against ``only_other`` (McNemar's
    exact test: under "the two methods are equally good" each discordant trial goes either
    way with probability 1/2; 1.0 when there are none). Pairing removes the variation
    between start/goal pairs (some are hard for every method), which the seed-level mean
    and std of :func:`summarize` keep.
    """
    from scipy.stats import binomtest

    if len(methods) < 2:
        return []
    by: dict[tuple, float] = {}
    for r in rows:
        if r["metric"] == metric and "pair" in r and r["value"] is not None:
            v = float(r["value"])
            if v not in (0.0, 1.0):
                raise ValueError(f"{metric} must be 0 or 1, got {r['value']} in {r}")
            by[(r["env"], r["method"], int(r["seed"]), int(r["pair"]))] = v
    first, out = methods[0], []
    for env in sorted({k[0] for k in by}):
        mine = {k[2:]: v for k, v in by.items() if k[0] == env and k[1] == first}
        for other in methods[1:]:
            theirs = {k[2:]: v for k, v in by.items() if k[0] == env and k[1] == other}
            trials = sorted(set(mine) & set(theirs))
            if not trials:
                continue
            a = np.array([mine[t] for t in trials])
            b = np.array([theirs[t] for t in trials])
            only_first, only_other = int(np.sum(a > b)), int(np.sum(b > a))
            k = only_first + only_other
            out.append({
                "env": env, "first": first, "other": other, "n": len(trials),
                "both": int(np.sum((a == 1) & (b == 1))),
                "neither": int(np.sum((a == 0) & (b == 0))),
                "only_first": only_first, "only_other": only_other,
                "p": float(binomtest(only_first, k, 0.5).pvalue) if k else 1.0,
            })  # fmt: skip
    return out


def paired_table(comparisons: list[dict]) -> str:
    """Markdown of :func:`paired`'s rows (empty string when there are none)."""
    if not comparisons:
        return ""
    first = comparisons[0]["first"]
    lines = [
        f"**{first} against each method on the same (seed, start/goal pair) trials**",
        "",
        f"| env | method | trials | both reached | only {first} | only the method | neither "
        "| sign test p |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for c in comparisons:
        lines.append(
            f"| {c['env'].replace('sa_envs/', '')} | {c['other']} | {c['n']} | {c['both']} "
            f"| {c['only_first']} | {c['only_other']} | {c['neither']} | {c['p']:.3g} |"
        )
    return "\n".join(lines) + "\n"


def _fmt(mean: float, std: float, n: int) -> str:
    if n == 0 or not np.isfinite(mean):
        return "–"
    mean, std = (0.0 if abs(x) < 1e-12 else x for x in (mean, std))  # float noise, not data
    m = f"{mean:.3g}" if abs(mean) < 1000 else f"{mean:.0f}"
    return f"{m} ± {std:.2g}" if n > 1 else m


def markdown_table(summary: list[dict], metrics: tuple[str, ...], methods: list[str]) -> str:
    """One markdown table per env (methods in the given order); best mean in bold."""
    by = {(s["env"], s["method"], s["metric"]): s for s in summary}
    envs = sorted({s["env"] for s in summary})
    present = [m for m in metrics if any(s["metric"] == m for s in summary)]
    lines = []
    for env in envs:
        lines += [f"**{env}**", "", "| method | " + " | ".join(present) + " |",
                  "|---" * (len(present) + 1) + "|"]  # fmt: skip
        best = {}
        for m in present:
            vals = [(by[(env, me, m)]["mean"], me) for me in methods
                    if (env, me, m) in by and np.isfinite(by[(env, me, m)]["mean"])]  # fmt: skip
            distinct = len({round(v, 12) for v, _ in vals}) > 1
            if distinct and m not in ("situations", "true_switches", "detections"):
                best[m] = (min if m in LOWER_IS_BETTER else max)(vals)[1]
        for me in methods:
            cells = []
            for m in present:
                s = by.get((env, me, m))
                c = _fmt(s["mean"], s["std"], s["n"]) if s else "–"
                cells.append(f"**{c}**" if best.get(m) == me and c != "–" else c)
            lines.append(f"| {me} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def curve_table(curves: dict, metric: str, methods: list[str], every: int = 1) -> str:
    """Per-episode ``mean ± std`` of ``metric`` (one column per method)."""
    keys = [k for k in curves if k[2] == metric]
    if not keys:
        return ""
    envs = sorted({k[0] for k in keys})
    lines = []
    for env in envs:
        ms = [m for m in methods if (env, m, metric) in curves]
        eps = sorted({e for m in ms for e in curves[(env, m, metric)]})
        lines += [
            f"**{env}: {metric} per episode**",
            "",
            "| episode | " + " | ".join(ms) + " |",
            "|---" * (len(ms) + 1) + "|",
        ]
        for e in eps[::every]:
            cells = [_fmt(*curves[(env, m, metric)][e]) if e in curves[(env, m, metric)]
                     else "–" for m in ms]  # fmt: skip
            lines.append(f"| {e} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def make_figures(
    summary: list[dict], curves: dict, metrics: tuple[str, ...], methods: list[str], out: Path
) -> list[Path]:
    """Bar charts (one per metric; envs grouped, one bar per method, std as error bars) and
    learning curves; returns the written paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    by = {(s["env"], s["method"], s["metric"]): s for s in summary}
    envs = sorted({s["env"] for s in summary})
    written = []
    width = 0.8 / max(len(methods), 1)
    for metric in metrics:
        if not any(s["metric"] == metric for s in summary):
            continue
        fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(envs), 3.2))
        x = np.arange(len(envs))
        for i, me in enumerate(methods):
            mean = [by.get((e, me, metric), {}).get("mean", np.nan) for e in envs]
            std = [by.get((e, me, metric), {}).get("std", np.nan) for e in envs]
            ax.bar(x + (i - (len(methods) - 1) / 2) * width, mean, width, yerr=std,
                   label=me, capsize=2)  # fmt: skip
        ax.set_xticks(x, [e.replace("sa_envs/", "") for e in envs], fontsize=8)
        ax.set_ylabel(metric)
        ax.set_title(f"{metric} (mean ± std over seeds)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(axis="y", alpha=0.3)
        fig.tight_layout()
        p = out / f"{metric}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    for metric in sorted({k[2] for k in curves}):
        fig, ax = plt.subplots(figsize=(5, 3.2))
        for (env, me, m), eps in sorted(curves.items()):
            if m != metric or not eps:
                continue
            e = np.array(list(eps))
            mean = np.array([eps[i][0] for i in e])
            std = np.array([eps[i][1] for i in e])
            label = me if len(envs) == 1 else f"{me} {env.replace('sa_envs/', '')}"
            ax.plot(e, mean, label=label)
            ax.fill_between(e, mean - std, mean + std, alpha=0.2)
        ax.set_xlabel("episode")
        ax.xaxis.get_major_locator().set_params(integer=True)
        ax.set_ylabel(metric)
        ax.set_title(f"{metric} per episode (mean ± std over seeds)", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        p = out / f"curve_{metric}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written
