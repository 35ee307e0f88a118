"""Where a closed-loop gap is: the decomposition of a world's result into named gaps.

With the privileged references beside the learned methods (:mod:`baselines.sim_mpc`,
:mod:`baselines.true_condition`), each gap has one name:

- **task**: what even the ceiling misses (``1 - Sim-MPC`` in success): the planner and
  the cost, or an unsolvable start/goal pair;
- **condition**: ``Sim-MPC - Sim-MPC-blind``, what knowing the hidden condition is worth to
  this planner with a perfect model (its value of information);
- **model**: ``Sim-MPC - SA-PETS-true``, what the learned model costs when it is given the
  true condition;
- **identification**: ``SA-PETS-true - SA-PETS``, what the identifier's symbol costs.

Success is compared pair by pair (navigate's ``pair_success`` rows: the same start/goal
pair for every method; a method run with several seeds counts each pair's mean over its
seeds) with the exact sign test on the pairs where the two differ. Every method is scored
on the pairs all of them ran (a run merged with ``sa-compare report --merge`` may have
more). Where there are no pair
rows (the quadrotor), the gaps are in the job-level ``reward`` (mean over seeds), without a
test.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

#: The gaps: name, the method above, the method below.
GAPS = (
    ("condition", "Sim-MPC", "Sim-MPC-blind"),
    ("model", "Sim-MPC", "SA-PETS-true"),
    ("identification", "SA-PETS-true", "SA-PETS"),
)
#: The rows of a decomposition table, in order (those present).
ORDER = ("Sim-MPC", "Sim-MPC-blind", "SA-PETS-true", "SA-PETS", "PETS", "Dubins", "PID")


def _per_pair(rows: list[dict], metric: str) -> dict[tuple[str, str], dict[int, float]]:
    trials: dict[tuple, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        if r["metric"] == metric and "pair" in r and np.isfinite(r["value"]):
            trials[(r["env"], r["method"])][int(r["pair"])].append(float(r["value"]))
    return {k: {p: float(np.mean(v)) for p, v in d.items()} for k, d in trials.items()}


def _job_level(rows: list[dict], metric: str) -> dict[tuple[str, str], list[float]]:
    out: dict[tuple, list[float]] = defaultdict(list)
    for r in rows:
        if r["metric"] == metric and "pair" not in r and "episode" not in r:
            if np.isfinite(r["value"]):
                out[(r["env"], r["method"])].append(float(r["value"]))
    return out


def sign_test(a: np.ndarray, b: np.ndarray) -> float:
    """Exact two-sided sign test of ``a > b`` against ``a < b`` over paired values (ties
    dropped); 1.0 when every pair ties."""
    from scipy.stats import binomtest

    up, down = int(np.sum(a > b)), int(np.sum(a < b))
    return float(binomtest(up, up + down, 0.5).pvalue) if up + down else 1.0


def decomposition(rows: list[dict]) -> list[dict]:
    """Per env: each present method's score and each gap of :data:`GAPS` whose two methods
    are present (``{env, kind, metric, scores, gaps}``; a gap: ``{name, above, below,
    value, n, p}``, ``p`` None without pair rows)."""
    pairs = _per_pair(rows, "pair_success")
    jobs = _job_level(rows, "reward")
    envs = sorted({e for e, _ in pairs} | {e for e, _ in jobs})
    out = []
    for env in envs:
        by_pair = {m: pairs[(env, m)] for e, m in pairs if e == env}
        common = set.intersection(*(set(d) for d in by_pair.values())) if by_pair else set()
        if common:  # every method scored on the same pairs (a merged run may have more)
            by_pair = {m: {p: v for p, v in d.items() if p in common} for m, d in by_pair.items()}
        kind, metric = ("pairs", "success") if by_pair else ("jobs", "reward")
        scores: dict[str, float] = {}
        n: dict[str, int] = {}
        if by_pair:
            for m, d in by_pair.items():
                scores[m], n[m] = float(np.mean(list(d.values()))), len(d)
        else:
            for (e, m), v in jobs.items():
                if e == env:
                    scores[m], n[m] = float(np.mean(v)), len(v)
        gaps = []
        if by_pair and "Sim-MPC" in by_pair:
            gaps.append(
                {
                    "name": "task",
                    "above": "(all pairs)",
                    "below": "Sim-MPC",
                    "value": 1.0 - scores["Sim-MPC"],
                    "n": n["Sim-MPC"],
                    "p": None,
                }
            )
        for name, above, below in GAPS:
            if above not in scores or below not in scores:
                continue
            if by_pair:
                common = sorted(set(by_pair[above]) & set(by_pair[below]))
                a = np.array([by_pair[above][p] for p in common])
                b = np.array([by_pair[below][p] for p in common])
                gaps.append(
                    {
                        "name": name,
                        "above": above,
                        "below": below,
                        "value": float(np.mean(a - b)) if common else float("nan"),
                        "n": len(common),
                        "p": sign_test(a, b) if common else None,
                    }
                )
            else:
                gaps.append({"name": name, "above": above, "below": below,
                             "value": scores[above] - scores[below], "n": min(n[above], n[below]),
                             "p": None})  # fmt: skip
        out.append({"env": env, "kind": kind, "metric": metric, "scores": scores, "n": n,
                    "gaps": gaps})  # fmt: skip
    return out


def decomposition_table(dec: list[dict]) -> str:
    """Markdown of :func:`decomposition` (empty string when no env has a privileged row)."""
    parts = []
    for d in dec:
        if not any(m in d["scores"] for m in ("Sim-MPC", "Sim-MPC-blind", "SA-PETS-true")):
            continue
        unit = "pairs" if d["kind"] == "pairs" else "seeds"
        lines = [f"**{d['env']}: where the gap is ({d['metric']})**", "",
                 f"| method | {d['metric']} | {unit} |", "|---|---|---|"]  # fmt: skip
        for m in [*ORDER, *sorted(set(d["scores"]) - set(ORDER))]:
            if m in d["scores"]:
                lines.append(f"| {m} | {d['scores'][m]:.3g} | {d['n'][m]} |")
        lines += ["", "| gap | = | value | paired sign test p |", "|---|---|---|---|"]
        for g in d["gaps"]:
            p = "–" if g["p"] is None else f"{g['p']:.3g}"
            lines.append(f"| {g['name']} | {g['above']} − {g['below']} | {g['value']:+.3g} | {p} |")
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)
