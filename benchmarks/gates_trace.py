"""One test episode of a saved agent on a gates course, traced: why does it circle or hit
a gate? Every ``--every`` steps: the wind condition and the situation the agent holds, the
distance to the gate and the speed towards it, tilt, the action, the plan's best cost, the
plan the model believes (mean-model rollout of the planner's sequence: its closest approach
to the gate, and its end point against where the drone really was H steps later), and the
H-step open-loop model error on the executed actions. ``--near-gates R`` also prints, at
every step within R metres of a gate, the drone's position in that gate's frame (x: the
gate plane's normal, y: along the course): how the drone meets a bar.

    python benchmarks/gates_trace.py --env E2 --agent AGENT.npz --seed 200000 \\
        [--variant '{"cost+": {...}, "horizon": 30}'] [--every 5] [--near-gates 0.6] [--out F]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np
import torch
from gates_agent import MAX_STEPS, TEST_SEED, gates_env, load_agent, parse_variant

from baselines.pid import gate_frames
from sa_agents.pets.agent import SAPETSAgent, mean_next_state
from sa_agents.util import write_json_atomic

CONTROL_DT = 1 / 40
"""Seconds per agent step on the gates envs."""


@dataclass
class Trace:
    """Per step of one episode (``states`` has one row more than the others)."""

    states: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    plans: list = field(default_factory=list)  # (H + 1, 3) believed positions
    gates: list = field(default_factory=list)  # the next gate's centre
    latents: list = field(default_factory=list)
    situations: list = field(default_factory=list)
    symbols: list = field(default_factory=list)  # the symbol the plan used (None: no symbol)
    best_costs: list = field(default_factory=list)
    reached: list = field(default_factory=list)
    near: list = field(default_factory=list)  # (step, gate, local xyz) within --near-gates
    ret: float = 0.0
    final_info: dict = field(default_factory=dict)


def rollout(agent: SAPETSAgent, s: np.ndarray, actions: np.ndarray, symbol) -> np.ndarray:
    """Mean-model states from ``s`` under ``actions`` (``len(actions) + 1`` rows)."""
    out = [np.asarray(s, dtype=np.float64)]
    for a in actions:
        out.append(
            mean_next_state(
                agent.model, out[-1], a, symbol, agent.config.model.members, agent.layout
            )
        )
    return np.asarray(out)


def fly(env, agent: SAPETSAgent, seed: int, near_gates: float) -> Trace:
    """Run the episode from ``seed``, recording what :func:`report` prints."""
    _, info = env.reset(seed=seed)
    agent.planner.reset(seed)
    agent.start_episode(False)
    u, tr = env.unwrapped, Trace()
    centres = [np.asarray(t).copy() for t in u.targets]
    frames = gate_frames(env) if near_gates > 0 else None
    tr.states.append(info["state"].copy())
    for t in range(MAX_STEPS):
        s = tr.states[-1]
        tr.gates.append(np.asarray(u.targets[0]).copy() if len(u.targets) else np.full(3, np.nan))
        a = agent.act(s, info)
        sym = agent.symbol if agent.config.model.uses_symbol else None
        plan = np.vstack([a[None], agent.planner.mean_actions[:-1]])
        tr.plans.append(rollout(agent, s, plan, sym)[:, 9:12])
        tr.symbols.append(None if sym is None else np.array(sym, copy=True))
        tr.best_costs.append(float(agent.planner.last_info["best_cost"]))
        tr.latents.append(info.get("latent"))
        tr.situations.append(int(agent.tracker.current.id))
        _, r, term, trunc, info = env.step(a.astype(np.float32))
        tr.ret += float(r)
        agent.observe(s, a, info["state"], info)
        tr.states.append(info["state"].copy())
        tr.actions.append(a)
        tr.reached.append(int(info["targets_reached"]))
        if frames is not None:
            p = info["state"][9:12]
            for j, (c, f) in enumerate(zip(centres, frames, strict=True)):
                loc = f.T @ (p - c)
                if np.linalg.norm(loc) < near_gates:
                    tr.near.append((t, j, loc.round(3).tolist()))
        if term or trunc:
            break
    tr.final_info = {k: info.get(k) for k in ("targets_reached", "collision", "out_of_bounds")}
    return tr


def rows(agent: SAPETSAgent, tr: Trace, every: int) -> list[dict]:
    """The trace's summary rows, one every ``every`` steps."""
    S, A = np.asarray(tr.states), np.asarray(tr.actions)
    H, out = agent.config.planner.horizon, []
    for t in range(0, len(A), every):
        p, gate = S[t, 9:12], tr.gates[t]
        d = float(np.linalg.norm(p - gate))
        v = (S[t + 1, 9:12] - p) / CONTROL_DT
        end = min(t + H, len(A))
        # the executed actions from S[t], the symbol held constant (as the planner does)
        open_loop = (
            rollout(agent, S[t], A[t:end], tr.symbols[t])[-1, 9:12] if end - t == H else None
        )
        out.append(
            {
                "t": t,
                "latent": tr.latents[t],
                "situation": tr.situations[t],
                "gate_d": d,
                "speed": float(np.linalg.norm(v)),
                "v_to_gate": float(v @ (gate - p) / max(d, 1e-9)),
                "tilt": float(np.abs(S[t, 3:5]).max()),
                "action": A[t].round(2).tolist(),
                "best_cost": tr.best_costs[t],
                "plan_dmin": float(np.linalg.norm(tr.plans[t] - gate, axis=1).min()),
                "plan_vs_real": float(np.linalg.norm(tr.plans[t][end - t] - S[end, 9:12])),
                "open_loop_err": None
                if open_loop is None
                else float(np.linalg.norm(open_loop - S[end, 9:12])),
            }
        )
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="E1", help="gates scenario: E1, E2 or E3")
    parser.add_argument("--agent", required=True, help="a saved agent (.npz)")
    parser.add_argument("--seed", type=int, default=TEST_SEED)
    parser.add_argument("--variant", type=parse_variant, default={}, help="JSON object")
    parser.add_argument("--every", type=int, default=5, help="steps between printed rows")
    parser.add_argument("--near-gates", type=float, default=0.0, help="metres (0: off)")
    parser.add_argument("--out", help="also write the rows here (JSON)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    env = gates_env(args.env)
    agent = load_agent(env, args.agent, args.variant)
    tr = fly(env, agent, args.seed, args.near_gates)
    env.close()
    print(
        f"seed {args.seed} steps {len(tr.actions)} ret {tr.ret:.1f} {tr.final_info} "
        f"cost {agent.config.cost.changed()}"
    )
    table = rows(agent, tr, args.every)
    for r in table:
        ol = "-" if r["open_loop_err"] is None else f"{r['open_loop_err']:.3f}"
        print(
            f"{r['t']:3d} lat {r['latent']} sid {r['situation']} d {r['gate_d']:.2f} "
            f"|v| {r['speed']:.2f} v_to {r['v_to_gate']:+.2f} tilt {r['tilt']:.2f} "
            f"a {r['action']} best {r['best_cost']:.0f} plan_dmin {r['plan_dmin']:.2f} "
            f"plan-vs-real {r['plan_vs_real']:.2f} H-step err {ol}"
        )
    for t, j, loc in tr.near:
        print(f"{t:3d} near gate {j}: local [{loc[0]:+.2f} {loc[1]:+.2f} {loc[2]:+.2f}]")
    result = {"seed": args.seed, "ret": tr.ret, "final": tr.final_info, "rows": table}
    result["near"] = tr.near
    if args.out:
        print("wrote", write_json_atomic(args.out, result))
    return result


if __name__ == "__main__":
    main()
