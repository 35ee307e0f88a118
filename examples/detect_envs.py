"""How well the situation identifier finds each env's hidden condition, against info["latent"].

Drives each env with an exploratory policy (piecewise-constant random commands; hover thrust
plus noise for the quadrotor), feeds the situation vectors through the identifier with the
paper's settings (training mode, library growing) and scores, over the whole stream:
changepoint F1 within +-10 steps of the true switches, median detection lag, and the
normalized mutual information between situation ids and the true condition.

    python examples/detect_envs.py [--steps 3000] [--ids sa_envs/QuadX-GatesWind-E3-v0,...]
        [--detectors joint,conditional,dynamics]

``joint`` and ``conditional`` are the two detectors with the paper's settings; ``dynamics`` is
the preset of ``identifier_defaults(env_id, "dynamics")`` (conditional detector on the state
entries the hidden condition acts on, residual library).
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import sa_envs
from sa_agents import SituationObservationWrapper
from sa_agents.situation.evaluation import DetectionLog
from sa_agents.wrappers import identifier_defaults


def exploratory_policy(env: gym.Env, rng: np.random.Generator, hold: int = 10):
    """Piecewise-constant random actions; hover thrust plus small rate noise for the drone."""
    space = env.action_space
    is_quad = "QuadX" in env.spec.id
    current = {"a": None, "left": 0}

    def act() -> np.ndarray:
        if is_quad:
            a = np.array([0.0, 0.0, 0.0, 0.31]) + rng.normal(scale=[0.3, 0.3, 0.3, 0.02])
            return np.clip(a, space.low, space.high).astype(np.float32)
        if current["left"] <= 0:
            current["a"] = rng.uniform(space.low, space.high).astype(np.float32)
            if "UGV" in env.spec.id:  # mostly forward driving
                current["a"][0] = abs(current["a"][0])
            current["left"] = hold
        current["left"] -= 1
        return current["a"]

    return act


def measure(env_id: str, steps: int, seed: int, detector: str = "joint") -> dict:
    if detector == "dynamics":
        cfg = identifier_defaults(env_id, "dynamics")
    else:
        cfg = {**identifier_defaults(env_id), "detector": detector}
    env = SituationObservationWrapper(gym.make(env_id), **cfg)
    rng = np.random.default_rng(seed)
    act = exploratory_policy(env, rng)
    env.reset(seed=seed)
    log = DetectionLog()
    for _ in tqdm(range(steps), desc=env_id, leave=False):
        _, _, term, trunc, info = env.step(act())
        log.step(info["latent"], info["situation"])
        if term or trunc:
            env.reset()
            log.reset()  # a reset is not a hidden switch
    env.close()
    sc = log.scores(margin=10)
    return {
        "env": env_id,
        "detector": detector,
        "steps": steps,
        **{k: v for k, v in sc.items() if k != "detections"},
        "detected": sc["detections"],
        "situations": len(env.identifier.library),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ids", default=",".join(sa_envs.ENV_IDS))
    ap.add_argument("--detectors", default="joint,conditional,dynamics")
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args()
    rows = [
        measure(env_id, args.steps, args.seed, det)
        for env_id in args.ids.split(",")
        for det in args.detectors.split(",")
    ]
    print(
        "| env | detector | true switches | detected | precision | recall | F1 (+-10) | "
        "median lag | situations | NMI |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        lag = "-" if r["median_lag"] is None else f"{r['median_lag']:.0f}"
        print(
            f"| `{r['env']}` | {r['detector']} | {r['true_switches']} | {r['detected']} | "
            f"{r['precision']:.2f} | {r['recall']:.2f} | {r['f1']:.2f} | {lag} | "
            f"{r['situations']} | {r['nmi']:.2f} |"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
