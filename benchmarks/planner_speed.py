"""Milliseconds per MPPI plan step, against a plain batched-torch MPPI timed in the same run.

One plan step = ``iterations`` x (sample ``population`` sequences, roll them ``horizon`` steps
through the ensemble with trajectory sampling, score them with the task cost). The models are
untrained (random weights, random normalizers): the cost of a forward pass does not depend on
the weights.

- ``mlp``: the paper's ground-robot model (3 x 200, LeakyReLU), UGV state and goal cost.
- ``resmlp``: the paper's quadrotor model (1024 wide, residual), QuadX state and gates cost.
- ``mlp-quadx``: the 3 x 200 MLP on the quadrotor's full state (the CPU option there).

The reference, :func:`reference_plan`, is MPPI written the straightforward way in batched
torch: per step, the candidates are grouped by ensemble member into a padded batch, run
through ``model.net``, ungrouped, sampled and advanced (what ``DynamicsModel.step`` does),
and the states stacked. It draws the same random numbers in the same order as the library's
planner, so both must return the same plan: ``dev`` is the largest difference of the
library's first action from the reference's over the repeats, in normalized action units
(``0``: equal to the bit; the "resmlp" network's 1024-wide matmuls, run per member on its own
rows, round differently from the padded batch: ~1e-7).
The library's plan step (:class:`~sa_agents.pets.mppi.MPPI` with the fused
:meth:`~sa_agents.pets.dynamics.EnsembleDynamics.rollout`: the population kept in the padded
member layout for the whole horizon, buffers allocated once per rollout
(:class:`~sa_agents.pets.ensemble.GroupedForward`), only the predicted entries' input columns
computed per step) and the reference alternate within every repeat, one torch thread; the
matmuls are the same in both (the floor: ``--profile``). ``ratio`` is
library / reference of the medians, ``paired`` the median of the per-repeat ratios (less
sensitive to the load drifting during the run). ``bf16``: the library with the hidden
layers' matmuls in bf16 (``MPPIConfig(matmul_dtype="bfloat16")``, i.e.
``EnsembleDynamics(matmul_dtype=torch.bfloat16)``), and ``bf16 dev`` the largest difference
of its first action from the float32 plan, in normalized action units (the action box mapped
to [-1, 1]).

Usage: ``python benchmarks/planner_speed.py [--repeats 7] [--device cpu cuda] [--before COMMIT]``
(default: the CPU, and CUDA too when there is a device; ``--before`` also times the library's
``EnsembleDynamics`` as it was at a git commit, in the same run: before/after a change).
On the CPU the default clock is the thread's CPU time (``--clock cpu``: one thread does the
work, and the time other processes hold the core on a shared machine is not counted);
``--clock wall`` for the wall clock (the default on CUDA). Timings are still noisy on a
shared machine (caches, memory bandwidth): compare the ratio, not the absolute numbers,
across runs; the load average is printed before and after. ``--profile``: where a plan
step's CPU time goes instead (torch profiler, library and reference).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from printed import tee_stdout

from sa_agents.pets.costs import GatesCost, GoalCost
from sa_agents.pets.dynamics import EnsembleDynamics
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.mppi import MPPI, preset
from sa_agents.pets.spec import ModelSpec
from sa_agents.util import single_thread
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


def _setup(arch: str, preset_name: str, device: str):
    make_spec, layout, low, high, platform = ARCHS[arch]
    spec = make_spec()
    model = DynamicsModel(spec, layout, len(low), symbol_dim=1, seed=0, device=device)
    g = torch.Generator().manual_seed(1)  # non-trivial normalizers, as after a fit
    n_in, n_out = model.features.dim, len(spec.targets)
    model.in_mean = torch.randn(n_in, generator=g).to(device)
    model.in_std = (torch.rand(n_in, generator=g) + 0.5).to(device)
    model.out_std = (torch.rand(n_out, generator=g) * 0.1 + 0.01).to(device)
    cfg = preset(preset_name, platform)
    state = np.zeros(layout.size)
    if platform is UGV:  # start, goal, one obstacle in between
        cost = GoalCost([5.0, 3.0], obstacles=np.array([[2.0, 1.0, 0.5]]))
    else:
        state[layout.index("z")] = 1.0
        cost = GatesCost(np.array([[1.0, 0.0, 1.5], [2.5, 1.0, 1.5], [4.0, 0.0, 2.0]]))
    return spec, model, cfg, np.array(low), np.array(high), state, cost


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


# ------------------------------------------------------------------ the reference MPPI
def _reference_step(model, s, a, sym, members, generator):
    """One trajectory-sampling step, the straightforward way (DynamicsModel.step's math)."""
    x = (model.features(s, a, sym) - model.in_mean) / model.in_std
    b, m = x.shape[0], model.spec.members
    perm = torch.argsort(members, stable=True)
    sorted_m = members[perm]
    counts = torch.bincount(members, minlength=m)
    pos = torch.arange(b, device=x.device) - (torch.cumsum(counts, 0) - counts)[sorted_m]
    xp = x.new_zeros(m, int(counts.max()), x.shape[1])
    xp[sorted_m, pos] = x[perm]
    mean, logvar = model.net(xp)
    mean, logvar = mean[sorted_m, pos], logvar[sorted_m, pos]
    noise = torch.randn(mean.shape, generator=generator, device=x.device)
    delta_sorted = (mean + torch.exp(0.5 * logvar) * noise) * model.out_std + model.out_mean
    delta = torch.empty_like(delta_sorted)
    delta[perm] = delta_sorted
    out = s.clone()
    out[:, model.deltas.index] = model.deltas.advance(s, delta)
    return out


@torch.no_grad()
def reference_plan(model, cfg, low, high, state, cost, generator, symbol, device) -> np.ndarray:
    """One MPPI plan step from a cold start (zero mean, zero last action), plain torch."""
    dev = torch.device(device)
    centre = torch.as_tensor((high + low) / 2, dtype=torch.float32, device=dev)
    half = torch.as_tensor((high - low) / 2, dtype=torch.float32, device=dev)
    a_dim, n, h = low.size, cfg.population, cfg.horizon
    mean = torch.zeros(h, a_dim, device=dev)
    s0 = torch.as_tensor(state, dtype=torch.float32, device=dev).reshape(1, -1)
    sym = torch.as_tensor(symbol, dtype=torch.float32, device=dev).reshape(1, -1).expand(n, -1)
    with single_thread():
        for _ in range(cfg.iterations):
            eps = torch.randn(n, h, a_dim, generator=generator, device=dev)
            raw = (mean + cfg.sigma * eps).clamp(-1.0, 1.0)
            u = torch.empty_like(raw)
            prev = torch.zeros(n, a_dim, device=dev)
            for t in range(h):
                prev = cfg.beta * raw[:, t] + (1.0 - cfg.beta) * prev
                u[:, t] = prev
            u = u.clamp(-1.0, 1.0)
            actions = centre + half * u
            members = torch.randint(model.spec.members, (n,), generator=generator, device=dev)
            s, states = s0.expand(n, -1), [s0.expand(n, -1)]
            for t in range(h):
                s = _reference_step(model, s, actions[:, t], sym, members, generator)
                states.append(s)
            c = cost(torch.stack(states, dim=1), actions)
            reward = torch.where(torch.isfinite(c), -c, torch.full_like(c, -torch.inf))
            w = torch.exp(cfg.gamma * (reward - reward.max()))
            mean = torch.einsum("n,nha->ha", w / w.sum(), u)
    return (centre + half * mean[0]).cpu().numpy().astype(np.float64)


def _library_plan(model, spec, cfg, low, high, state, cost, seed, device, dtype,
                  dynamics_cls=EnsembleDynamics) -> np.ndarray:  # fmt: skip
    planner = MPPI(low, high, cfg, seed=seed, device=device)  # cold start, like the reference
    gen = planner.generator
    kw = {} if dtype == torch.float32 else {"matmul_dtype": dtype}
    dyn = dynamics_cls(model, spec.members, np.array([0.3]), generator=gen, device=device, **kw)
    return planner.plan(state, dyn, cost)


def dynamics_at(commit: str):
    """``sa_agents/pets/dynamics.py`` as it was at ``commit`` (from git), as a module, with
    the ``sa_agents.pets.ensemble`` of that commit: the library's rollout before a change,
    timed in the same run as after it (``--before``)."""
    root = Path(__file__).resolve().parents[1]
    folder = Path(tempfile.mkdtemp())

    def load(name: str, path: str, replace: tuple[str, str] | None = None):
        src = subprocess.run(["git", "show", f"{commit}:{path}"], cwd=root, check=True,
                             capture_output=True, text=True).stdout  # fmt: skip
        if replace:
            src = src.replace(*replace)
        (folder / f"{name}.py").write_text(src)
        spec = importlib.util.spec_from_file_location(name, folder / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module

    ensemble = f"ensemble_{commit}"
    load(ensemble, "sa_agents/pets/ensemble.py")
    return load(f"dynamics_{commit}", "sa_agents/pets/dynamics.py",
                ("from sa_agents.pets.ensemble import", f"from {ensemble} import"))  # fmt: skip


def bench(
    arch: str, preset_name: str, repeats: int, device: str, before=None, clock: str = "wall"
) -> dict:
    """Seconds per plan step: the library (float32, and its bf16 option), the reference
    and, with ``before`` (a module from :func:`dynamics_at`), the library's plan with that
    module's ``EnsembleDynamics``, alternating within each repeat
    (after one warm-up). ``clock``: ``"wall"`` (``time.perf_counter``) or ``"cpu"`` (this
    thread's CPU time, ``time.thread_time``: on one thread the same work, without the time
    other processes hold the core on a loaded machine)."""
    now = time.thread_time if clock == "cpu" else time.perf_counter
    spec, model, cfg, low, high, state, cost = _setup(arch, preset_name, device)
    half = (high - low) / 2
    kinds = ["lib", "ref"] + (["before"] if before else [])
    kinds += ["bf16"]
    times: dict[str, list[float]] = {k: [] for k in kinds}
    same, dev, bf16_dev = True, 0.0, 0.0
    for i in range(repeats + 1):
        plans = {}
        for kind in kinds:
            _sync(device)
            t0 = now()
            if kind == "ref":
                gen = torch.Generator(device=device).manual_seed(i)
                plans[kind] = reference_plan(model, cfg, low, high, state, cost, gen,
                                             np.array([0.3]), device)  # fmt: skip
            else:
                dtype = torch.bfloat16 if kind == "bf16" else torch.float32
                cls = before.EnsembleDynamics if kind == "before" else EnsembleDynamics
                plans[kind] = _library_plan(model, spec, cfg, low, high, state, cost, i,
                                            device, dtype, cls)  # fmt: skip
            _sync(device)
            if i > 0:  # the first call pays one-off allocation costs
                times[kind].append(now() - t0)
        same &= all(np.array_equal(plans[k], plans["ref"]) for k in ("lib", "before") if k in plans)
        dev = max(dev, float(np.max(np.abs(plans["lib"] - plans["ref"]) / half)))
        if "bf16" in plans:  # normalized action units ([-1, 1] per entry)
            bf16_dev = max(bf16_dev, float(np.max(np.abs(plans["bf16"] - plans["lib"]) / half)))
    return {**times, "same": same, "dev": dev, "bf16_dev": bf16_dev, "cfg": cfg}


def profile(arch: str, preset_name: str, repeats: int, top: int = 8) -> None:
    """Self CPU time per operator of ``repeats`` plan steps, library then reference (after
    one warm-up each), with the matmuls' share: what is left to speed up."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    spec, model, cfg, low, high, state, cost = _setup(arch, preset_name, "cpu")

    def library(i: int) -> np.ndarray:
        return _library_plan(model, spec, cfg, low, high, state, cost, i, "cpu", torch.float32)

    def reference(i: int) -> np.ndarray:
        gen = torch.Generator().manual_seed(i)
        return reference_plan(model, cfg, low, high, state, cost, gen, np.array([0.3]), "cpu")

    runs = {"library": library, "reference": reference}
    print(f"{arch} {preset_name} (H {cfg.horizon}, N {cfg.population}, it {cfg.iterations}), "
          f"{repeats} plans, {_load()}")  # fmt: skip
    for name, run in runs.items():
        run(0)
        with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
            for i in range(repeats):
                run(i)
        events = prof.key_averages()
        total = sum(e.self_cpu_time_total for e in events) / repeats / 1e3
        mm = {"aten::addmm", "aten::addmm_", "aten::baddbmm", "aten::bmm", "aten::mm"}
        mm_ms = sum(e.self_cpu_time_total for e in events if e.key in mm) / repeats / 1e3
        ops = sum(e.count for e in events) / repeats
        print(f"  {name}: {total:.1f} ms a plan under the profiler, matmuls {mm_ms:.1f} ms "
              f"({100 * mm_ms / total:.0f} %), {ops:.0f} operator calls a plan; top:")  # fmt: skip
        for e in sorted(events, key=lambda e: -e.self_cpu_time_total)[:top]:
            print(f"    {e.key:28} {e.self_cpu_time_total / repeats / 1e3:7.2f} ms "
                  f"{e.count / repeats:6.0f} calls")  # fmt: skip


def _load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--device", nargs="+", default=None,
                    help="devices to time on (default: cpu, and cuda when available)")  # fmt: skip
    ap.add_argument("--archs", nargs="+", default=list(ARCHS), choices=list(ARCHS))
    ap.add_argument("--presets", nargs="+", default=["paper", "cpu"])
    ap.add_argument("--clock", choices=["auto", "cpu", "wall"], default="auto",
                    help="cpu: thread CPU time (default on the CPU), wall: wall clock "
                         "(default on CUDA)")  # fmt: skip
    ap.add_argument("--before", metavar="COMMIT", default=None,
                    help="also time the library's rollout as it was at COMMIT (git)")  # fmt: skip
    ap.add_argument("--profile", action="store_true",
                    help="instead of timing: where a plan step's CPU time goes, library and "
                         "reference (torch profiler, self time per operator, --repeats "
                         "plans each)")  # fmt: skip
    ap.add_argument("--out", help="also write the printed tables here (text)")
    args = ap.parse_args()
    with tee_stdout(args.out):
        run(args)


def run(args: argparse.Namespace) -> None:
    """Time (or profile) what ``args`` asks for, printing the tables."""
    if args.repeats < 1:
        raise SystemExit("--repeats must be >= 1")
    if args.profile:
        torch.set_num_threads(1)
        for arch in args.archs:
            for preset_name in args.presets:
                profile(arch, preset_name, args.repeats)
        return
    devices = args.device or (["cpu", "cuda"] if torch.cuda.is_available() else ["cpu"])
    before = dynamics_at(args.before) if args.before else None
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cpus, {_load()}")  # fmt: skip
    for device in devices:
        name = torch.cuda.get_device_name(device) if device.startswith("cuda") else "cpu"
        clock = args.clock if args.clock != "auto" else ("wall" if device != "cpu" else "cpu")
        print(f"device {device} ({name}), 1 torch thread, {args.repeats} repeats, {clock} "
              "clock (medians, ms)")  # fmt: skip
        print(f"{'arch':9} {'preset':6} {'H':>3} {'N':>5} {'it':>3} {'library':>8} "
              f"{'reference':>9} {'ratio':>6} {'paired':>6} {'dev':>5} "
              + (f"{'before':>7} {'ratio':>6} {'paired':>6} " if before else "")
              + f"{'bf16':>7} {'ratio':>6} {'bf16 dev':>8}")  # fmt: skip
        for arch in args.archs:
            for preset_name in args.presets:
                r = bench(arch, preset_name, args.repeats, device, before, clock)
                _print_row(arch, preset_name, r)
    print(_load())


def _print_row(arch: str, preset_name: str, r: dict) -> None:
    cfg, ref = r["cfg"], statistics.median(r["ref"])

    def cols(kind: str) -> str:
        t = statistics.median(r[kind])
        paired = statistics.median(a / b for a, b in zip(r[kind], r["ref"], strict=True))
        return f"{1e3 * t:>7.1f} {t / ref:>6.2f} {paired:>6.2f}"

    lib = statistics.median(r["lib"])
    paired = statistics.median(a / b for a, b in zip(r["lib"], r["ref"], strict=True))
    line = (
        f"{arch:9} {preset_name:6} {cfg.horizon:>3} {cfg.population:>5} {cfg.iterations:>3} "
        f"{1e3 * lib:>8.1f} {1e3 * ref:>9.1f} {lib / ref:>6.2f} {paired:>6.2f} "
        f"{'0' if r['dev'] == 0 else format(r['dev'], '.0e'):>5}"
    )
    if r.get("before"):
        line += " " + cols("before")
    if r.get("bf16"):
        bf = statistics.median(r["bf16"])
        line += f" {1e3 * bf:>7.1f} {bf / ref:>6.2f} {r['bf16_dev']:>8.1e}"
    print(line, flush=True)


if __name__ == "__main__":
    main()
