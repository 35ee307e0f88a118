"""Milliseconds per MPPI plan step, per planner preset and model architecture.

One plan step = ``iterations`` x (sample ``population`` sequences, roll them ``horizon`` steps
through the ensemble with trajectory sampling, score them with the task cost). The models are
untrained (random weights): the cost of a forward pass does not depend on the weights.

- ``mlp``: the paper's ground-robot model (3 x 200, LeakyReLU), UGV state and goal cost.
- ``resmlp``: the paper's quadrotor model (1024 wide, residual), QuadX state and gates cost.
- ``mlp-quadx``: the 3 x 200 MLP on the quadrotor's full state (the CPU option there).

Usage: ``python examples/bench_planning.py [--repeats 7] [--device cpu]``. Prints a table of
median (and min) ms per plan step; run on an idle machine, timings are noisy when shared.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from sa_agents.pets.costs import GatesCost, GoalCost
from sa_agents.pets.dynamics import EnsembleDynamics
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.mppi import MPPI, preset
from sa_agents.pets.spec import ModelSpec
from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT
from sa_envs.quadx.platform import QUADX
from sa_envs.ugv.platform import UGV

ARCHS = {
    # arch: (spec, layout, action low, action high, platform)
    "mlp": (ModelSpec.ground_sa, GROUND_STATE_LAYOUT, [-1, -np.pi / 2], [1, np.pi / 2], UGV),
    "resmlp": (
        ModelSpec.quadx_sa,
        QUADX_STATE_LAYOUT,
        [-np.pi, -np.pi, -np.pi, 0.0],
        [np.pi, np.pi, np.pi, 0.8],
        QUADX,
    ),
    # the CPU route for the quadrotor: the ground robot's 3 x 200 MLP on the full state
    "mlp-quadx": (
        lambda: ModelSpec.quadx_sa(arch="mlp", hidden=200, lr_plateau=False),
        QUADX_STATE_LAYOUT,
        [-np.pi, -np.pi, -np.pi, 0.0],
        [np.pi, np.pi, np.pi, 0.8],
        QUADX,
    ),
}


def bench(arch: str, preset_name: str, repeats: int, device: str) -> list[float]:
    """Wall-clock seconds of ``repeats`` plan steps (after one warm-up step)."""
    make_spec, layout, low, high, platform = ARCHS[arch]
    spec = make_spec()
    model = DynamicsModel(spec, layout, len(low), symbol_dim=1, seed=0, device=device)
    cfg = preset(preset_name, platform)
    planner = MPPI(np.array(low), np.array(high), cfg, seed=0, device=device)
    if platform is UGV:  # start, goal, one obstacle in between
        state = np.zeros(12)
        cost = GoalCost([5.0, 3.0], obstacles=np.array([[2.0, 1.0, 0.5]]))
    else:
        state = np.zeros(12)
        state[11] = 1.0
        cost = GatesCost(np.array([[1.0, 0.0, 1.5], [2.5, 1.0, 1.5], [4.0, 0.0, 2.0]]))
    times = []
    for i in range(repeats + 1):
        dyn = EnsembleDynamics(
            model, spec.members, symbol=np.array([0.3]), generator=planner.generator, device=device
        )
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        planner.plan(state, dyn, cost)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        if i > 0:  # the first call pays one-off allocation costs
            times.append(time.perf_counter() - t0)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--archs", nargs="+", default=list(ARCHS), choices=list(ARCHS))
    ap.add_argument("--presets", nargs="+", default=["paper", "cpu"])
    args = ap.parse_args()
    print(f"device {args.device}, torch threads in the hot loop: 1, {args.repeats} repeats")
    print(f"{'arch':8} {'preset':7} {'H':>3} {'N':>5} {'it':>3} {'median ms':>10} {'min ms':>8}")
    for arch in args.archs:
        for name in args.presets:
            cfg = preset(name, ARCHS[arch][4])
            t = bench(arch, name, args.repeats, args.device)
            print(
                f"{arch:8} {name:7} {cfg.horizon:>3} {cfg.population:>5} {cfg.iterations:>3} "
                f"{1e3 * statistics.median(t):>10.1f} {1e3 * min(t):>8.1f}"
            )


if __name__ == "__main__":
    main()
