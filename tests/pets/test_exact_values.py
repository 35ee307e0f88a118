"""Exact values of the planner and the ensemble model where looser tests leave room for a bug.

MPPI's update is recomputed in the test from the very candidates the planner scored (the
cost function sees them), the mixture NLL is checked against scipy, and the sampling noise
against the predicted standard deviation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import stats

from sa_agents.pets.dynamics import EnsembleDynamics
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.mppi import MPPI, MPPIConfig
from sa_agents.pets.spec import ModelSpec
from sa_envs.core.state import GROUND_STATE_LAYOUT

LOW = np.array([-1.0, -0.5 * np.pi])
HIGH = np.array([1.0, 0.5 * np.pi])


# -------------------------------------------------------------------------- MPPI
class _RecordingCost:
    """A known cost (a quadratic in the actions) that keeps what it was asked to score;
    ``nan_every``: every such candidate's cost is NaN (a diverged rollout)."""

    def __init__(self, nan_every: int | None = None):
        self.nan_every = nan_every
        self.actions: list[torch.Tensor] = []
        self.costs: list[torch.Tensor] = []

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        target = torch.tensor([0.6, -0.8], dtype=actions.dtype)
        c = 0.5 * ((actions - target) ** 2).sum(dim=(1, 2))
        if self.nan_every:
            c = c.clone()
            c[:: self.nan_every] = float("nan")
        self.actions.append(actions.clone())
        self.costs.append(c.clone())
        return c


def _still(states: torch.Tensor, actions: torch.Tensor, t: int) -> torch.Tensor:
    return states  # the cost reads only the actions


def _softmax_mean(planner: MPPI, actions: torch.Tensor, cost: torch.Tensor, gamma: float):
    """sum_n w_n u_n with w = softmax(-gamma cost) over the finite costs (NaN: weight 0)."""
    u = planner.to_normalized(actions).numpy()
    c = cost.numpy()
    ok = np.isfinite(c)
    logits = np.where(ok, -gamma * np.where(ok, c, 0.0), -np.inf)
    w = np.exp(logits - logits[ok].max())
    w /= w.sum()
    return np.einsum("n,nha->ha", w, u), w


def _plan_once(nan_every: int | None):
    cfg = MPPIConfig(horizon=4, population=400, iterations=1, gamma=0.9, sigma=0.5, beta=0.6)
    planner = MPPI(LOW, HIGH, cfg, seed=3, dtype=torch.float64)
    planner.mean = planner.mean + 0.1  # a warm start that is not all zeros
    cost = _RecordingCost(nan_every)
    first = planner.plan(np.zeros(12), _still, cost)
    assert len(cost.actions) == 1
    expected, w = _softmax_mean(planner, cost.actions[0], cost.costs[0], cfg.gamma)
    return planner, first, expected, w, cost


def _check_update(planner: MPPI, first: np.ndarray, expected: np.ndarray) -> None:
    # the executed action is the new mean's first step; the mean is then shifted by one
    np.testing.assert_allclose(
        first, planner.to_env(torch.from_numpy(expected[0])).numpy(), atol=1e-12
    )
    np.testing.assert_allclose(planner.mean.numpy()[:-1], expected[1:], atol=1e-12)
    np.testing.assert_allclose(planner.mean.numpy()[-1], expected[-1], atol=1e-12)
    np.testing.assert_allclose(planner.past_action.numpy(), expected[0], atol=1e-12)


def test_mppi_new_mean_is_the_softmax_weighted_mean_of_its_candidates():
    planner, first, expected, w, cost = _plan_once(None)
    assert w.max() < 0.1  # many candidates carry weight: best-only would differ
    best = planner.to_normalized(cost.actions[0][int(torch.argmin(cost.costs[0]))]).numpy()
    assert np.abs(best - expected).max() > 0.05
    _check_update(planner, first, expected)
    assert planner.last_info["best_cost"] == pytest.approx(float(cost.costs[0].min()))


def test_mppi_gives_nan_costs_zero_weight_and_still_updates():
    planner, first, expected, w, cost = _plan_once(2)  # half of the candidates diverged
    assert np.isnan(cost.costs[0].numpy()[::2]).all() and np.isfinite(cost.costs[0][1::2]).all()
    assert w[::2].sum() == 0.0 and w.max() < 0.2
    assert np.abs(expected - 0.1).max() > 0.05  # the update moved the mean
    _check_update(planner, first, expected)
    assert planner.last_info["best_cost"] == pytest.approx(float(np.nanmin(cost.costs[0])))


# ------------------------------------------------------------------ ensemble model
def _model(identical: bool, logvar_shift: float = 0.0, seed: int = 0) -> DynamicsModel:
    spec = ModelSpec.ground_pets(members=3, hidden=16)
    m = DynamicsModel(spec, GROUND_STATE_LAYOUT, 2, seed=seed)
    g = torch.Generator().manual_seed(seed + 1)  # normalizers as after a fit
    m.in_mean = torch.randn(m.features.dim, generator=g) * 0.1
    m.in_std = torch.rand(m.features.dim, generator=g) + 0.5
    m.out_mean = torch.randn(len(spec.targets), generator=g) * 0.01
    m.out_std = torch.rand(len(spec.targets), generator=g) * 0.3 + 0.2
    with torch.no_grad():
        if identical:  # every member a copy of member 0
            for p in m.net.parameters():
                if p.shape[0] == spec.members:
                    p.copy_(p[:1].expand_as(p))
        m.net.head.bias[..., m.net.out_dim :] += logvar_shift
    return m


def _data(n: int = 200, seed: int = 4):
    rng = np.random.default_rng(seed)
    s = rng.normal(size=(n, 12)) * 0.3
    a = rng.uniform(-1, 1, size=(n, 2))
    s2 = s.copy()
    s2[:, :6] += rng.normal(size=(n, 6)) * 0.2  # small deltas: no angle wraps
    return s, a, s2


def test_evaluate_mixture_nll_of_identical_members_equals_scipy_normal():
    m = _model(identical=True)
    s, a, s2 = _data()
    mean, var = m.predict(s, a)
    np.testing.assert_array_equal(mean[0], mean[2])  # the members really are identical
    idx = list(GROUND_STATE_LAYOUT.indices(*m.spec.targets))
    y = s2[:, idx] - s[:, idx]
    logp = stats.norm.logpdf(y, loc=mean[0], scale=np.sqrt(var[0]))  # [N, T]
    T = y.shape[1]
    res = m.evaluate(s, a, s2)
    assert res["nll"] == pytest.approx(-logp.sum(1).mean() / T, rel=1e-5)
    assert res["nll_members"] == pytest.approx(-logp.sum(1).mean() / T, rel=1e-5)
    for j, name in enumerate(m.spec.targets):
        assert res["nll_per_dim"][name] == pytest.approx(-logp[:, j].mean(), rel=1e-5, abs=1e-6)


def test_evaluate_nll_is_the_uniform_mixture_of_the_members():
    m = _model(identical=False)
    s, a, s2 = _data()
    mean, var = m.predict(s, a)  # [M, N, T]
    idx = list(GROUND_STATE_LAYOUT.indices(*m.spec.targets))
    y = s2[:, idx] - s[:, idx]
    logp = stats.norm.logpdf(y[None], loc=mean, scale=np.sqrt(var))  # [M, N, T]
    M, _, T = mean.shape
    mix = np.log(np.exp(logp.sum(-1)).mean(0))  # log (1/M) sum_m p_m(y), joint over dims
    mix_dim = np.log(np.exp(logp).mean(0))
    res = m.evaluate(s, a, s2)
    assert res["nll"] == pytest.approx(-mix.mean() / T, rel=1e-5)
    assert res["nll_members"] == pytest.approx(-logp.sum(-1).mean() / T, rel=1e-5)
    for j, name in enumerate(m.spec.targets):
        assert res["nll_per_dim"][name] == pytest.approx(-mix_dim[:, j].mean(), rel=1e-5)


def _spread_case():
    m = _model(identical=True, logvar_shift=-4.0)  # std ~ exp(-2): far from the variance
    s0 = np.zeros(12)
    a0 = np.array([0.4, -0.3])
    mean, var = m.predict(s0[None], a0[None])
    std = np.sqrt(var[0, 0])
    assert np.all(np.abs(std - var[0, 0]) > 0.5 * std)  # std and variance are far apart
    return m, s0, a0, mean[0, 0], std


def test_step_samples_spread_by_the_predicted_standard_deviation():
    m, s0, a0, mean, std = _spread_case()
    B = 20_000
    states = torch.zeros(B, 12, dtype=torch.float64)
    actions = torch.tensor(a0).expand(B, -1)
    members = torch.zeros(B, dtype=torch.long)
    g = torch.Generator().manual_seed(7)
    out = m.step(states, actions, None, members, sample=True, generator=g).numpy()
    idx = list(GROUND_STATE_LAYOUT.indices(*m.spec.targets))
    delta = out[:, idx] - s0[idx]
    np.testing.assert_allclose(delta.std(0), std, rtol=0.03)
    np.testing.assert_allclose(delta.mean(0), mean, atol=4 * std.max() / math.sqrt(B))


def test_fused_rollout_samples_spread_by_the_predicted_standard_deviation():
    m, s0, a0, mean, std = _spread_case()
    B = 20_000
    g = torch.Generator().manual_seed(8)
    dyn = EnsembleDynamics(m, m.spec.members, sample=True, generator=g)
    actions = torch.tensor(a0, dtype=torch.float32).expand(B, 1, -1)
    with torch.no_grad():  # as inside MPPI.plan
        states = dyn.rollout(torch.zeros(12), actions).numpy()  # [B, 2, 12]
    idx = list(GROUND_STATE_LAYOUT.indices(*m.spec.targets))
    delta = states[:, 1, idx] - s0[idx]
    np.testing.assert_allclose(delta.std(0), std, rtol=0.03)
    np.testing.assert_allclose(delta.mean(0), mean, atol=4 * std.max() / math.sqrt(B))
