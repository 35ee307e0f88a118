"""H-step open-loop position error of saved agents on held-out gate-flight data, by wind
condition: the ensemble-mean model rolled on the recorded actions from every 5th start
whose next H steps stay in one episode (and, per condition, in one condition), with the
symbol the agent's identifier had at the start (held constant, as the planner does).

    python benchmarks/gates_openloop.py --env E2 --data HELDOUT.npz --horizon 30 AGENT.npz ... \\
        [--out openloop.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from gates_agent import gates_env
from gates_identification import frozen_annotation

from sa_agents.pets.agent import SAPETSAgent
from sa_agents.pets.buffer import TransitionDataset, read_dataset
from sa_agents.util import write_json_atomic


def starts(ds: TransitionDataset, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """(every 5th start whose next ``horizon`` rows stay in one episode, whether they also
    stay in one condition)."""
    n = len(ds)
    ok = np.array(
        [
            t + horizon <= n and (ds.episodes[t : t + horizon] == ds.episodes[t]).all()
            for t in range(n)
        ]
    )
    same = np.array(
        [ok[t] and (ds.latents[t : t + horizon] == ds.latents[t]).all() for t in range(n)]
    )
    idx = np.flatnonzero(ok)[::5]
    return idx, same[idx]


def position_errors(agent: SAPETSAgent, ds: TransitionDataset, idx: np.ndarray, horizon: int):
    """(len(idx), horizon) distances of the ensemble-mean rollout's position to the data's."""
    model, members = agent.model, agent.config.model.members
    sym = None
    if model.spec.uses_symbol:
        ann = frozen_annotation(agent, ds)
        sym = torch.as_tensor(ann.symbols[idx], dtype=torch.float32).repeat_interleave(members, 0)
    B, errs = len(idx), np.zeros((len(idx), horizon))
    with torch.no_grad():
        cur = torch.as_tensor(ds.states[idx], dtype=torch.float32).repeat_interleave(members, 0)
        which = torch.arange(members).repeat(B)
        for h in range(horizon):
            a = torch.as_tensor(ds.actions[idx + h], dtype=torch.float32)
            nxt = model.step(cur, a.repeat_interleave(members, 0), sym, which, sample=False)
            mean = nxt.reshape(B, members, -1).mean(1)  # positions / velocities: a plain mean
            cur = mean.repeat_interleave(members, 0)
            errs[:, h] = np.linalg.norm(
                mean[:, 9:12].numpy() - ds.next_states[idx + h, 9:12], axis=1
            )
    return errs


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="E1", help="gates scenario: E1, E2 or E3")
    parser.add_argument("--data", required=True, help="held-out gate-flight dataset (.npz)")
    parser.add_argument("--horizon", type=int, default=30, help="H, steps (>= 10)")
    parser.add_argument("agents", nargs="+", help="saved agents (.npz)")
    parser.add_argument("--out", help="also write the numbers here (JSON)")
    args = parser.parse_args(argv)
    if args.horizon < 10:
        raise ValueError(f"--horizon must be >= 10 (the h10 column), got {args.horizon}")
    torch.set_num_threads(1)
    env, ds = gates_env(args.env), read_dataset(args.data)
    idx, same = starts(ds, args.horizon)
    lat, result = ds.latents[idx], {}
    for path in args.agents:
        errs = position_errors(SAPETSAgent.load(path, env), ds, idx, args.horizon)
        r = {"all": float(np.median(errs[:, -1])), "conditions": {}}
        for k in np.unique(lat):
            sel = (lat == k) & same
            r["conditions"][int(k)] = {
                "median": float(np.median(errs[sel, -1])),
                "median_h10": float(np.median(errs[sel, 9])),
                "n": int(sel.sum()),
            }
        result[Path(path).name] = r
        cells = [
            f"cond{k} {c['median']:.3f} (h10 {c['median_h10']:.3f}, n={c['n']})"
            for k, c in r["conditions"].items()
        ]
        print(
            f"{Path(path).name}: H={args.horizon} pos err median (m) all {r['all']:.3f} | "
            + " | ".join(cells),
            flush=True,
        )
    env.close()
    if args.out:
        print("wrote", write_json_atomic(args.out, result))
    return result


if __name__ == "__main__":
    main()
