"""The bf16 planning option (``MPPIConfig.matmul_dtype``): the resmlp's hidden layers really
run in bf16 and equal an independent bf16 forward, the config validates and round-trips, the
agent plans with it and keeps it through save / load, and a context model refuses it."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import torch.nn.functional as F

import sa_envs  # noqa: F401  (registers the IDs)
from baselines.cadm import CaDMModel
from baselines.context_agent import make_context_agent
from baselines.methods import PlanningMethod
from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.pets.ensemble import GroupedForward, ProbabilisticEnsemble
from sa_agents.pets.model import ModelSpec
from sa_agents.pets.mppi import MPPIConfig, bf16_matmul_native
from sa_agents.wrappers import identifier_defaults

UGV = "sa_envs/UGV-Terrain-D1-v0"


def _bf16_linear(layer, k: int, h: torch.Tensor, wide: bool) -> torch.Tensor:
    w, b = layer.weight[k], layer.bias[k, 0]
    if not wide:
        return h @ w + b

    # bf16 operands, float32 accumulation, the sum rounded to bf16 once
    def r(t):
        return t.bfloat16().float()

    return r(r(h) @ r(w) + r(b))


def _reference_resmlp_bf16(net: ProbabilisticEnsemble, k: int, x: torch.Tensor):
    """Member ``k`` of the resmlp with its hidden layers' matmuls in bf16, written out."""

    def norm(layer, h):
        return F.layer_norm(h, (layer.dim,), eps=layer.eps) * layer.weight[k] + layer.bias[k]

    h = F.mish(norm(net.inp_norm, _bf16_linear(net.inp, k, x, wide=False)))
    for blk in net.blocks:
        z = _bf16_linear(blk.fc1, k, F.mish(norm(blk.norm1, h)), wide=True)
        h = h + _bf16_linear(blk.fc2, k, F.mish(norm(blk.norm2, z)), wide=True)
    return net.split_head(_bf16_linear(net.head, k, h, wide=False))


def test_resmlp_bf16_forward_equals_an_independent_bf16_forward():
    torch.manual_seed(0)
    net = ProbabilisticEnsemble(10, 3, members=3, arch="resmlp", hidden=96)
    counts = [4, 0, 7]
    fwd = GroupedForward(net, counts, matmul_dtype=torch.bfloat16)
    x = torch.randn(sum(counts), 10)
    fwd.input[fwd.index] = x
    with torch.no_grad():
        mean, logvar = (t[fwd.index] for t in fwd())
        f32 = GroupedForward(net, counts)
        f32.input[f32.index] = x
        mean32 = f32()[0][f32.index]
        ref = [_reference_resmlp_bf16(net, 0, x[:4]), _reference_resmlp_bf16(net, 2, x[4:])]
    # bf16 units give the same sums to 1e-5; where oneDNN emulates bf16 (an AVX2 EPYC
    # without AVX512-BF16) the grouped and the per-member kernels round differently: 5.6e-5
    atol = 1e-5 if bf16_matmul_native() else 1e-4
    torch.testing.assert_close(mean, torch.cat([r[0] for r in ref]), rtol=0, atol=atol)
    torch.testing.assert_close(
        logvar, torch.cat([r[1].reshape(-1, 3) for r in ref]), rtol=0, atol=atol
    )
    assert mean.dtype == logvar.dtype == torch.float32
    err = (mean - mean32).abs().max().item()
    assert 1e-4 < err < 0.1  # bf16 rounding: there, and small


def test_config_validates_and_round_trips_the_dtype():
    cfg = MPPIConfig(horizon=4, population=16, matmul_dtype="bfloat16")
    assert cfg.torch_matmul_dtype is torch.bfloat16
    assert MPPIConfig().torch_matmul_dtype is torch.float32
    assert MPPIConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="matmul_dtype must be one of"):
        MPPIConfig(matmul_dtype="float16")
    # a config saved before the option existed loads as float32
    old = {k: v for k, v in cfg.to_dict().items() if k != "matmul_dtype"}
    assert MPPIConfig.from_dict(old).matmul_dtype == "float32"


def _config(dtype: str) -> AgentConfig:
    spec = ModelSpec.ground_sa(hidden=64, members=3, max_epochs=3, patience=2)
    planner = MPPIConfig(horizon=4, population=48, iterations=2, matmul_dtype=dtype)
    return AgentConfig(model=spec, planner=planner, identifier=identifier_defaults(UGV, "paper"))


def test_agent_plans_in_bf16_and_keeps_it_through_save_and_load(tmp_path):
    env = gym.make(UGV)
    try:
        agents = {d: SAPETSAgent(env, _config(d)) for d in ("float32", "bfloat16")}
        for agent in agents.values():
            agent.train(2, seed=0, max_steps=25)
        a16 = agents["bfloat16"]
        assert a16.dynamics().matmul_dtype is torch.bfloat16
        assert agents["float32"].dynamics().matmul_dtype is torch.float32
        _, info = env.reset(seed=5)
        a16.start_episode(train=False)
        action = a16.act(info["state"], info)
        assert action.shape == (2,) and np.all(np.isfinite(action))
        a16.save(tmp_path / "agent.npz")
        loaded = SAPETSAgent.load(tmp_path / "agent.npz", env)
        assert loaded.config.planner.matmul_dtype == "bfloat16"
        assert loaded.dynamics().matmul_dtype is torch.bfloat16
    finally:
        env.close()


def _side_plan_module():
    path = Path(__file__).parents[2] / "benchmarks" / "bf16_closed_loop.py"
    spec = importlib.util.spec_from_file_location("bf16_closed_loop", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_side_plan_leaves_the_float32_plan_and_the_planner_state_unchanged():
    """``benchmarks/bf16_closed_loop.py`` plans in bf16 beside every float32 plan: the action
    driven and the planner's state after it must be those of a plain float32 plan."""
    env = gym.make(UGV)
    try:
        agent = SAPETSAgent(env, _config("float32"))
        agent.train(2, seed=0, max_steps=25)
        method = PlanningMethod(agent)
        _, info = env.reset(seed=7)
        agent.start_episode(train=False)
        p = agent.planner
        snap = (p.mean.clone(), p.past_action.clone(), p.generator.get_state())
        plain = [method.act(None, info) for _ in range(3)]
        after = (p.mean.clone(), p.past_action.clone(), p.generator.get_state())
        p.mean, p.past_action = snap[0], snap[1]
        p.generator.set_state(snap[2])
        side = _side_plan_module()._SidePlan(method)
        beside = [side.act(None, info) for _ in range(3)]
    finally:
        env.close()
    np.testing.assert_array_equal(np.array(beside), np.array(plain))
    assert torch.equal(p.mean, after[0]) and torch.equal(p.past_action, after[1])
    assert torch.equal(p.generator.get_state(), after[2])
    assert len(side.devs) == 3 and 0 < max(side.devs) < 0.05  # bf16 moved it, a little
    assert len(side.ms["float32"]) == len(side.ms["bfloat16"]) == 3


def test_context_agent_refuses_bf16():
    env = gym.make(UGV)
    try:
        planner = MPPIConfig(horizon=4, population=16, matmul_dtype="bfloat16")
        with pytest.raises(ValueError, match="step by step, in float32"):
            make_context_agent(CaDMModel, env, planner=planner, hidden=16, members=2,
                               encoder_hidden=(16,), backward_hidden=(16,))  # fmt: skip
    finally:
        env.close()


@pytest.mark.parametrize("avx512_bf16, amx, native", [(True, False, True), (False, True, True),
                                                      (False, False, False)])  # fmt: skip
def test_bf16_on_a_cpu_without_bf16_units_warns(monkeypatch, avx512_bf16, amx, native):
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx)
    assert bf16_matmul_native("cpu") is native
    env = gym.make(UGV)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            SAPETSAgent(env, _config("bfloat16"))
            SAPETSAgent(env, _config("float32"))  # float32 never warns
    finally:
        env.close()
    slow = [w for w in caught if "without bf16 units" in str(w.message)]
    assert len(slow) == (0 if native else 1) and all(w.category is RuntimeWarning for w in slow)


def test_bf16_native_answers_none_when_torch_cannot_tell(monkeypatch):
    monkeypatch.delattr(torch.cpu, "_is_amx_tile_supported", raising=False)
    assert bf16_matmul_native("cpu") is None
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert bf16_matmul_native("cuda") is None  # no GPU to ask
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    for supported in (True, False):  # Ampere and later / older GPUs
        monkeypatch.setattr(torch.cuda, "is_bf16_supported", lambda s=supported: s)
        assert bf16_matmul_native("cuda") is supported
