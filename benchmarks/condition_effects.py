"""What each hidden condition does to the robot: the effects tables in the README.

- **Ground robot** (:mod:`ugv_effects`): per surface, the achieved forward speed,
  yaw rate, wheel slip and motor effort for straight 0.5 and 1.0 m/s, a turn on the spot
  (1 rad/s) and an arc (0.6 m/s, 0.6 rad/s), held from rest on flat ground and facing up
  a 15 deg slope; mean over steps 10-40 and the step-to-step std.
- **Quadrotor** (each scenario E1-E3) and **boat**: the condition held for whole episodes
  under one fixed action (the quadrotor: zero body rates and hover thrust; the boat: half
  thrust straight ahead), mean and std over steps and seeds of the per-step change of the
  body velocities and of roll and pitch.

Below each table, the least distinct pair of conditions: for every pair, the largest
separation of means over the measured quantities, ``|mean_a - mean_b| / sqrt((std_a^2 +
std_b^2) / 2)`` (how many noise widths apart), and the largest ratio of spreads
``max(std_a, std_b) / min(std_a, std_b)`` (sea states change the spread of the motion, not
its mean); a pair is distinct when its means are more than 2 noise widths apart or its
spreads differ by more than a factor 2.

    python benchmarks/condition_effects.py [--only ugv|quadx|asv] [--json results/effects.json]
"""

from __future__ import annotations

import argparse
import itertools

import gymnasium as gym
import numpy as np
from ugv_effects import MANEUVERS, QUANTITIES, effects_table

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.util import write_json_atomic

#: Long enough that the schedule never switches inside a measurement.
NO_SWITCH = (10**6, 10**6)
MOTION = ("vx", "vy", "vz", "roll", "pitch")
"""Entries whose per-step change the quadrotor and boat tables show."""
HELD = {
    # env id: (reset option naming the condition, fixed action, steps, skip)
    **{
        f"sa_envs/QuadX-GatesWind-{e}-v0": ("condition", (0.0, 0.0, 0.0, 0.31), 40, 5)
        for e in ("E1", "E2", "E3")
    },
    "sa_envs/ASV-LakeWaves-v0": ("sea_state", (0.5, 0.0), 150, 20),
}


NOISE_FLOOR = 1e-6
"""Spreads below this count as this (a deterministic quantity has no noise to compare to)."""


def separation(mean_a, std_a, mean_b, std_b) -> tuple[float, float]:
    """(largest mean separation in noise widths, largest spread ratio) over the quantities."""
    sa = np.maximum(np.asarray(std_a), NOISE_FLOOR)
    sb = np.maximum(np.asarray(std_b), NOISE_FLOOR)
    noise = np.sqrt((sa**2 + sb**2) / 2)
    means = np.abs(np.asarray(mean_a) - np.asarray(mean_b)) / noise
    return float(means.max()), float((np.maximum(sa, sb) / np.minimum(sa, sb)).max())


def least_distinct(stats: dict[str, tuple[np.ndarray, np.ndarray]]) -> str:
    """A sentence naming the least distinct pair of conditions and whether every pair is."""
    pairs = []
    for a, b in itertools.combinations(stats, 2):
        means, spread = separation(*stats[a], *stats[b])
        pairs.append((max(means / 2, spread / 2), a, b, means, spread))
    score, a, b, means, spread = min(pairs)
    verdict = "every pair distinct" if score > 1 else "NOT every pair distinct"
    ratio = f"{spread:.1f}x" if spread < 100 else "> 100x"
    return (
        f"Least distinct pair: {a} / {b}, means {means:.1f} noise widths apart, spreads "
        f"differ {ratio} ({verdict})."
    )


# ---------------------------------------------------------------- ground robot
def ugv_section() -> tuple[str, list[dict]]:
    rows = effects_table()
    lines, records = [], []
    for slope in sorted({r.slope_deg for r in rows}):
        lines.append(f"\n**Ground robot, {slope:.0f} deg** (mean ± step std over steps 10-40)\n")
        lines.append(
            "| manoeuvre | surface | forward m/s | yaw rate rad/s | slip m/s | effort N m |"
        )
        lines.append("|---|---|---|---|---|---|")
        for m in MANEUVERS:
            for r in (r for r in rows if r.slope_deg == slope and r.maneuver == m):
                cells = " | ".join(f"{r.mean[q]:.2f} ± {r.std[q]:.2f}" for q in QUANTITIES)
                lines.append(f"| {m} | {r.surface} | {cells} |")
    stats = {}
    for r in rows:
        mean, std = stats.setdefault(r.surface, ([], []))
        mean += [r.mean[q] for q in QUANTITIES]
        std += [r.std[q] for q in QUANTITIES]
        records.append({"surface": r.surface, "slope_deg": r.slope_deg, "maneuver": r.maneuver,
                        "mean": r.mean, "std": r.std})  # fmt: skip
    arrays = {k: (np.array(m), np.array(s)) for k, (m, s) in stats.items()}
    lines.append(f"\n{least_distinct(arrays)}\n")
    return "\n".join(lines), records


# ---------------------------------------------------------------- quadrotor, boat
def held_changes(env_id: str, condition: str, seeds: range) -> np.ndarray:
    """Per-step changes of :data:`MOTION` with ``condition`` held, pooled over ``seeds``."""
    option, action, steps, skip = HELD[env_id]
    env = gym.make(env_id, switch_interval=NO_SWITCH)
    idx = env.unwrapped.state_layout.indices(*MOTION)
    out = []
    try:
        for seed in seeds:
            _, info = env.reset(seed=seed, options={option: condition})
            states = [info["state"][idx]]
            for _ in range(steps):
                _, _, term, trunc, info = env.step(np.asarray(action, dtype=np.float32))
                if info["latent_name"] != condition:
                    raise RuntimeError(f"{env_id}: the condition switched during a measurement")
                states.append(info["state"][idx])
                if term or trunc:
                    break
            out.append(np.diff(np.array(states), axis=0)[skip:])
    finally:
        env.close()
    return np.concatenate(out)


def held_section(env_id: str, seeds: range) -> tuple[str, list[dict]]:
    names = gym.make(env_id).unwrapped.conditions.names
    stats, records = {}, []
    for name in names:
        d = held_changes(env_id, name, seeds)
        stats[name] = (d.mean(axis=0), d.std(axis=0))
        mean, std = (dict(zip(MOTION, v.tolist(), strict=True)) for v in stats[name])
        records.append(
            {"env": env_id, "condition": name, "steps": len(d), "mean": mean, "std": std}
        )
    option, action, *_ = HELD[env_id]
    lines = [
        f"\n**{env_id.removeprefix('sa_envs/')}**, action {list(action)}, per-step change "
        f"(mean ± std over steps and {len(seeds)} seeds)\n",
        "| condition | " + " | ".join(f"d{n}" for n in MOTION) + " |",
        "|---|" + "---|" * len(MOTION),
    ]
    for name in names:
        m, s = stats[name]
        cells = " | ".join(f"{a:.4f} ± {b:.4f}" for a, b in zip(m, s, strict=True))
        lines.append(f"| {name} | {cells} |")
    lines.append(f"\n{least_distinct(stats)}\n")
    return "\n".join(lines), records


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", choices=["ugv", "quadx", "asv"])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--out", "--json", dest="json", help="also write the numbers here")
    args = p.parse_args(argv)
    sections, records = [], []
    if args.only in (None, "ugv"):
        text, rec = ugv_section()
        sections.append(text)
        records += rec
    for env_id in HELD:
        if args.only in (None, "quadx" if "QuadX" in env_id else "asv"):
            text, rec = held_section(env_id, range(args.seeds))
            sections.append(text)
            records += rec
    print("\n".join(sections))
    if args.json:
        print("wrote", write_json_atomic(args.json, records))


if __name__ == "__main__":
    main()
