"""The fused ensemble rollout (the faster plan step) gives the same numbers as the
step-by-step one, plans are unchanged, and the device / bf16 paths have the right shapes and
dtypes (on CPU)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from sa_agents.pets.costs import GatesCost
from sa_agents.pets.dynamics import EnsembleDynamics, rollout_steps
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.mppi import MPPI, MPPIConfig
from sa_agents.pets.spec import ModelSpec
from sa_envs.core.state import QUADX_STATE_LAYOUT

LOW = np.array([-np.pi, -np.pi, -np.pi, 0.0])
HIGH = np.array([np.pi, np.pi, np.pi, 0.8])
GATES = np.array([[1.0, 0.0, 1.5], [2.5, 1.0, 1.5]])


def _model(arch: str, symbol: bool = True) -> DynamicsModel:
    make = ModelSpec.quadx_sa if symbol else ModelSpec.quadx_pets
    spec = make(arch=arch, hidden=32, lr_plateau=False)
    model = DynamicsModel(spec, QUADX_STATE_LAYOUT, 4, symbol_dim=1, seed=0)
    g = torch.Generator().manual_seed(1)  # normalizers as after a fit
    model.in_mean = torch.randn(model.features.dim, generator=g)
    model.in_std = torch.rand(model.features.dim, generator=g) + 0.5
    model.out_std = torch.rand(len(spec.targets), generator=g) * 0.3 + 0.05
    return model


class _Stepwise:
    """The same dynamics without ``rollout``: MPPI then calls it once per step."""

    def __init__(self, dyn: EnsembleDynamics):
        self.dyn = dyn

    def __call__(self, s, a, t):
        return self.dyn(s, a, t)


def _dyn(model, seed: int, **kw) -> EnsembleDynamics:
    sym = np.array([0.3]) if model.spec.uses_symbol else None
    gen = torch.Generator().manual_seed(seed)
    return EnsembleDynamics(model, model.spec.members, symbol=sym, generator=gen, **kw)


@pytest.mark.parametrize("arch", ["mlp", "resmlp"])
@pytest.mark.parametrize("sample", [True, False])
@pytest.mark.parametrize("symbol", [True, False])
def test_fused_rollout_equals_step_by_step(arch, sample, symbol):
    model = _model(arch, symbol)
    s0 = torch.zeros(12)
    s0[11] = 1.0
    actions = torch.rand(37, 6, 4, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        fused = _dyn(model, 5, sample=sample).rollout(s0, actions)
        steps = rollout_steps(_dyn(model, 5, sample=sample), s0, actions)
    assert fused.shape == (37, 7, 12) and fused.dtype == torch.float32
    assert torch.equal(fused, steps)


@pytest.mark.parametrize("arch", ["mlp", "resmlp"])
def test_plans_unchanged_on_a_fixed_seed(arch):
    """Pinned: three warm-started plan steps, fused vs the pre-fusion step-by-step path."""
    model = _model(arch)
    cfg = MPPIConfig(horizon=8, population=96, iterations=2)
    state = np.zeros(12)
    state[11] = 1.0
    plans = {}
    for kind in ("fused", "steps"):
        planner = MPPI(LOW, HIGH, cfg, seed=3)
        out = []
        for _ in range(3):
            dyn = EnsembleDynamics(model, model.spec.members, np.array([0.3]),
                                   generator=planner.generator)  # fmt: skip
            out.append(planner.plan(state, dyn if kind == "fused" else _Stepwise(dyn),
                                    GatesCost(GATES)))  # fmt: skip
        plans[kind] = np.array(out)
    np.testing.assert_array_equal(plans["fused"], plans["steps"])
    assert plans["fused"].shape == (3, 4) and plans["fused"].dtype == np.float64


@pytest.mark.parametrize("arch", ["mlp", "resmlp"])
def test_bf16_option_shapes_and_closeness(arch):
    model = _model(arch)
    n_out = len(model.spec.targets)  # hidden 128: wide enough for the bf16 layers
    model.net = type(model.net)(model.features.dim, n_out, members=5, arch=arch, hidden=128)
    s0 = torch.zeros(12)
    actions = torch.rand(40, 5, 4, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        f32 = _dyn(model, 1, sample=False).rollout(s0, actions)
        b16 = _dyn(model, 1, sample=False, matmul_dtype=torch.bfloat16).rollout(s0, actions)
    assert b16.shape == f32.shape and b16.dtype == torch.float32
    assert not torch.equal(b16, f32)  # the wide layers really ran in bf16
    torch.testing.assert_close(b16, f32, atol=0.05, rtol=0.05)


def test_bf16_needs_a_known_dtype_and_a_fused_model():
    with pytest.raises(ValueError, match="matmul_dtype"):
        _dyn(_model("mlp"), 0, matmul_dtype=torch.float16)
    with pytest.raises(ValueError, match="fused rollout"):  # rolled step by step: float32
        EnsembleDynamics(_Stepwise(_dyn(_model("mlp"), 0)), 5, matmul_dtype=torch.bfloat16)


def test_bench_device_path_on_cpu():
    """``benchmarks/planner_speed.py --device``: the device-generic code (here on CPU) gives
    float64 plans, and its plain reference MPPI returns the library's plan."""
    path = Path(__file__).parents[2] / "benchmarks" / "planner_speed.py"
    spec = importlib.util.spec_from_file_location("bench_planning", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    setup = bench._setup("mlp-quadx", "cpu", "cpu")
    mspec, model, cfg, low, high, state, cost = setup
    cfg = cfg.with_(population=64, horizon=6)
    a_lib = bench._library_plan(model, mspec, cfg, low, high, state, cost, 0, "cpu",
                                torch.float32)  # fmt: skip
    gen = torch.Generator(device="cpu").manual_seed(0)
    a_ref = bench.reference_plan(model, cfg, low, high, state, cost, gen, np.array([0.3]), "cpu")
    assert a_lib.shape == a_ref.shape == (4,) and a_lib.dtype == np.float64
    np.testing.assert_array_equal(a_lib, a_ref)
