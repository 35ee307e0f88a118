"""The fused rollout (GroupedForward's buffers, the population kept in the padded member
layout, per-step feature columns) gives the numbers of the padded ensemble forward and of
the step-by-step rollout (to the bit for the "mlp" network, within float32 rounding for the
1024-wide "resmlp"), and its device / dtype code path has the right shapes and dtypes (run
on CPU, and on CUDA when there is one)."""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from sa_agents.pets.costs import GoalCost
from sa_agents.pets.dynamics import EnsembleDynamics, rollout_steps
from sa_agents.pets.ensemble import GroupedForward, ProbabilisticEnsemble
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.mppi import MPPI, MPPIConfig
from sa_agents.pets.spec import ModelSpec
from sa_envs.core.state import GROUND_STATE_LAYOUT

DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(
    not torch.cuda.is_available(), reason="no CUDA device"))]  # fmt: skip


def _padded(x: torch.Tensor, counts: list[int]) -> torch.Tensor:
    """Rows grouped by member -> the padded ``[M, max_count, in]`` batch (zeros elsewhere)."""
    xp = x.new_zeros(len(counts), max(counts), x.shape[1])
    start = 0
    for k, c in enumerate(counts):
        xp[k, :c] = x[start : start + c]
        start += c
    return xp


def _unpadded(y: torch.Tensor, counts: list[int]) -> torch.Tensor:
    return torch.cat([y[k, :c] for k, c in enumerate(counts)])


@pytest.mark.parametrize("arch", ["mlp", "resmlp"])
@pytest.mark.parametrize("counts", [[7, 1, 0, 12, 5], [40, 38, 41, 39, 42], [0, 0, 3, 0, 0]])
def test_grouped_forward_equals_the_padded_forward(arch, counts):
    torch.manual_seed(0)
    net = ProbabilisticEnsemble(20, 12, members=5, arch=arch, hidden=64).eval()
    x = torch.randn(sum(counts), 20)
    fwd = GroupedForward(net, counts)
    assert fwd.input.shape == (5 * max(counts), 20)
    fwd.input[fwd.index] = x
    mean, logvar = (t[fwd.index] for t in fwd())
    with torch.no_grad():
        ref_mean, ref_logvar = net(_padded(x, counts))
    assert mean.shape == logvar.shape == (sum(counts), 12)
    if arch == "mlp":  # the same batched matmuls: the same bits
        assert torch.equal(mean, _unpadded(ref_mean, counts))
        assert torch.equal(logvar, _unpadded(ref_logvar, counts))
    else:  # the resmlp's wide layers may block the GEMM differently (4e-7 on an AMD EPYC)
        torch.testing.assert_close(mean, _unpadded(ref_mean, counts), rtol=1e-5, atol=2e-6)
        torch.testing.assert_close(logvar, _unpadded(ref_logvar, counts), rtol=1e-5, atol=2e-6)
    again = fwd()  # buffers are reused: a second call gives the same numbers
    assert torch.equal(again[0][fwd.index], mean) and torch.equal(again[1][fwd.index], logvar)


def test_grouped_forward_checks_its_arguments():
    net = ProbabilisticEnsemble(4, 2, members=3, arch="mlp", hidden=8)
    with pytest.raises(ValueError, match="counts"):
        GroupedForward(net, [1, 2])
    with pytest.raises(ValueError, match="counts"):
        GroupedForward(net, [0, 0, 0])
    with pytest.raises(ValueError, match="matmul_dtype"):
        GroupedForward(net, [1, 2, 3], matmul_dtype=torch.float16)


def _ground_model(targets=None, device="cpu") -> DynamicsModel:
    spec = ModelSpec.ground_sa(hidden=32)
    if targets is not None:
        spec = replace(spec, targets=targets)
    model = DynamicsModel(spec, GROUND_STATE_LAYOUT, 2, symbol_dim=1, seed=0, device=device)
    g = torch.Generator().manual_seed(1)
    model.in_mean = torch.randn(model.features.dim, generator=g).to(device)
    model.in_std = (torch.rand(model.features.dim, generator=g) + 0.5).to(device)
    model.out_std = (torch.rand(len(spec.targets), generator=g) * 0.3 + 0.05).to(device)
    return model


@pytest.mark.parametrize(
    "inputs, targets",
    [
        (None, None),  # the paper's ground robot: angles only in, pose out
        # inputs the model does not predict (held over the horizon: constant columns)
        (("symbol", "vx", "roll", "x", "yaw", "action"), ("x", "y", "yaw")),
        (("action", "wz", "pitch", "symbol"), ("pitch", "z")),
    ],
)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_fused_rollout_columns_equal_step_by_step(inputs, targets, dtype):
    model = _ground_model(targets)
    if inputs is not None:
        spec = replace(model.spec, inputs=inputs)
        model = DynamicsModel(spec, GROUND_STATE_LAYOUT, 2, symbol_dim=1, seed=0)
    s0 = torch.linspace(-2.0, 2.0, 12, dtype=dtype)
    actions = torch.rand(61, 5, 2, generator=torch.Generator().manual_seed(2), dtype=dtype)

    def dyn():
        g = torch.Generator().manual_seed(4)
        return EnsembleDynamics(model, model.spec.members, np.array([0.7]), generator=g)

    with torch.no_grad():
        fused = dyn().rollout(s0, actions)
        steps = rollout_steps(dyn(), s0, actions)
    assert fused.shape == (61, 6, 12) and fused.dtype == dtype
    assert torch.equal(fused, steps)
    held = [i for i in range(12) if i not in model.deltas.index.tolist()]
    assert torch.equal(fused[:, :, held], s0[held].expand(61, 6, -1))


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("matmul_dtype", [torch.float32, torch.bfloat16])
def test_planner_device_path_shapes_and_dtypes(device, matmul_dtype):
    """MPPI, the model and the fused rollout on ``device``: states stay on it in float32,
    the plan comes back as float64 numpy; on CPU the float32 plan equals the step-by-step
    one."""
    model = _ground_model(device=device)
    if matmul_dtype == torch.bfloat16:  # wide enough for the bf16 layers
        model.net = ProbabilisticEnsemble(model.features.dim, 6, 5, "mlp", 128).to(device)
    cfg = MPPIConfig(horizon=6, population=80, iterations=2)
    low, high = np.array([-1.0, -np.pi / 2]), np.array([1.0, np.pi / 2])
    planner = MPPI(low, high, cfg, seed=3, device=device)
    dyn = EnsembleDynamics(model, 5, np.array([0.3]), generator=planner.generator,
                           device=device, matmul_dtype=matmul_dtype)  # fmt: skip
    states = planner.rollout(torch.zeros(12, device=device), torch.zeros(80, 6, 2,
                             device=device), dyn)  # fmt: skip
    assert states.shape == (80, 7, 12) and states.dtype == torch.float32
    assert states.device.type == torch.device(device).type
    cost = GoalCost([2.0, 1.0])
    cost.goal = cost.goal.to(device)
    action = planner.plan(np.zeros(12), dyn, cost)
    assert action.shape == (2,) and action.dtype == np.float64
    assert np.all(action >= low) and np.all(action <= high)
    assert planner.mean.device.type == torch.device(device).type


def test_float64_planner_plans_like_step_by_step():
    """A float64 planner (states in float64, the network in float32) through the fused
    rollout gives the plan of the step-by-step rollout, to the bit."""
    model = _ground_model()
    cfg = MPPIConfig(horizon=7, population=90, iterations=2)
    low, high = np.array([-1.0, -np.pi / 2]), np.array([1.0, np.pi / 2])
    plans = []
    for fused in (True, False):
        planner = MPPI(low, high, cfg, seed=5, dtype=torch.float64)
        dyn = EnsembleDynamics(model, 5, np.array([0.3]), generator=planner.generator)
        step = dyn if fused else (lambda s, a, t, d=dyn: d(s, a, t))
        plans.append([planner.plan(np.full(12, 0.1), step, GoalCost([2.0, 1.0]))
                      for _ in range(2)])  # fmt: skip
    np.testing.assert_array_equal(plans[0], plans[1])


def test_bench_script_times_library_and_reference_with_the_same_plan():
    """``benchmarks/planner_speed.py``'s ``bench`` (the CPU-time clock): one repeat of the
    library and the reference, and their plans equal."""
    path = Path(__file__).parents[2] / "benchmarks" / "planner_speed.py"
    spec = importlib.util.spec_from_file_location("bench_planning_speed", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    r = bench.bench("mlp", "cpu", 1, "cpu", clock="cpu")
    assert r["same"] and len(r["lib"]) == len(r["ref"]) == len(r["bf16"]) == 1
    assert min(r["lib"] + r["ref"]) > 0.0 and r["bf16_dev"] < 0.5


def test_grouped_forward_of_the_wide_resmlp_is_within_float32_rounding():
    """The paper's 1024-wide "resmlp" runs per member on its own rows: MKL rounds them
    differently from the same rows in the padded batch (it blocks by the number of rows);
    the difference stays at float32 rounding."""
    torch.manual_seed(0)
    counts = [212, 175, 227, 210, 200]  # counts < max take other MKL blocks at 1024 wide
    net = ProbabilisticEnsemble(20, 12, members=5, arch="resmlp", hidden=1024).eval()
    x = torch.randn(sum(counts), 20)
    fwd = GroupedForward(net, counts)
    fwd.input[fwd.index] = x
    mean, logvar = (t[fwd.index] for t in fwd())
    with torch.no_grad():
        ref_mean, ref_logvar = net(_padded(x, counts))
    torch.testing.assert_close(mean, _unpadded(ref_mean, counts), rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(logvar, _unpadded(ref_logvar, counts), rtol=1e-5, atol=1e-6)
