"""The Inspection World's wet bank: a direct approach to waypoint 3 against Sim-MPC's.

From waypoint 2 ([6, -14]) facing waypoint 3 on the mesa's rim ([6, -1]), two drivers go
for waypoint 3 for at most ``--seconds``:

- **direct**: full speed at the waypoint, steering onto the bearing (a pure-pursuit
  driver), straight up the steep, wet-leaves bank;
- **Sim-MPC**: the privileged planner on the env's own physics (:mod:`baselines.sim_mpc`),
  with the platform's goal cost.

Writes ``bank.json`` (per step: x, y, z, distance to waypoint 3, surface) and ``bank.png``
(height and distance over time) under ``--out``. The full five-waypoint mission is
``sa-compare curves --methods Sim-MPC --set curve_episodes=1``.

    python benchmarks/inspection_bank.py --out results/ceilings-inspection
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import sa_envs  # noqa: F401
from baselines.sim_mpc import SimMPCAgent, settings_for
from sa_agents.util import write_atomic, write_json_atomic
from sa_envs.ugv.worlds import INSPECTION_WAYPOINTS

START, TARGET = INSPECTION_WAYPOINTS[1], INSPECTION_WAYPOINTS[2]


def _direct(obs: np.ndarray, info: dict) -> np.ndarray:
    s = info["state"]
    bearing = np.arctan2(TARGET[1] - s[1], TARGET[0] - s[0])
    err = np.arctan2(np.sin(bearing - s[5]), np.cos(bearing - s[5]))
    return np.array([1.0, np.clip(2.0 * err, -np.pi / 2, np.pi / 2)])


def drive(driver: str, seconds: float, seed: int = 0) -> dict:
    env = gym.make("sa_envs/UGV-InspectionWorld-v0")
    yaw = float(np.arctan2(*(TARGET - START)[::-1]))
    obs, info = env.reset(seed=seed, options={"start": [*START, yaw]})
    u = env.unwrapped
    u.task.index = 2  # waypoint 3 is the target from here
    info = {**info, "goal": TARGET.copy()}
    agent = None
    if driver == "Sim-MPC":
        agent = SimMPCAgent(env, settings_for("ugv"), seed=seed)
        agent.start_episode(False)
    rows = []
    for _ in range(int(seconds * 10)):
        a = _direct(obs, info) if agent is None else agent.act(info["state"], info)
        obs, _, term, trunc, info = env.step(np.asarray(a, dtype=np.float32))
        s = info["state"]
        dist = float(np.hypot(*(TARGET - s[:2])))
        rows.append({"x": s[0], "y": s[1], "z": s[2], "distance": dist,
                     "surface": info["latent_name"]})  # fmt: skip
        if info["waypoints_reached"] > 2 or term:
            break
    env.close()
    reached = bool(rows and rows[-1]["distance"] <= 1.0)
    return {"driver": driver, "reached": reached, "seconds": len(rows) / 10, "steps": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/ceilings-inspection")
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = [drive(d, args.seconds) for d in ("direct", "Sim-MPC")]
    write_json_atomic(out / "bank.json", {"start": START.tolist(), "target": TARGET.tolist(),
                                          "runs": runs})  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    for r in runs:
        t = np.arange(1, len(r["steps"]) + 1) / 10
        how = "reached" if r["reached"] else "not reached"
        lab = f"{r['driver']} ({how} in {r['seconds']:.0f} s)"
        ax[0].plot(t, [p["z"] for p in r["steps"]], label=lab)
        ax[1].plot(t, [p["distance"] for p in r["steps"]], label=lab)
        ax[2].plot([p["x"] for p in r["steps"]], [p["y"] for p in r["steps"]], label=lab)
    ax[2].plot(*TARGET, "k*", ms=12)
    ax[0].set(xlabel="s", ylabel="z [m]", title="height")
    ax[1].set(xlabel="s", ylabel="m", title="distance to waypoint 3")
    ax[2].set(xlabel="x [m]", ylabel="y [m]", title="path", aspect="equal")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    write_atomic(out / "bank.png", lambda f: fig.savefig(f, format="png", dpi=110), binary=True)
    for r in runs:
        zs = [p["z"] for p in r["steps"]]
        print(
            f"{r['driver']:8s} reached={r['reached']} in {r['seconds']:.1f} s; "
            f"z max {max(zs):.2f} m, final distance {r['steps'][-1]['distance']:.2f} m"
        )
    print(json.dumps({"wrote": [str(out / "bank.json"), str(out / "bank.png")]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
