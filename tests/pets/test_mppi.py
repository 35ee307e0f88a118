"""MPPI: reaches a goal with the unicycle, sigma/beta/warm start/clipping do what they say."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sa_agents.pets.costs import GatesCost, GoalCost
from sa_agents.pets.dynamics import DubinsDynamics, EnsembleDynamics
from sa_agents.pets.mppi import MPPI, MPPIConfig, preset

LOW = np.array([-1.0, -np.pi / 2])
HIGH = np.array([1.0, np.pi / 2])


def _drive(planner: MPPI, goal, steps: int, start=None, obstacles=None):
    dyn = DubinsDynamics(dt=0.1)
    cost = GoalCost(goal, obstacles)
    s = np.zeros(12) if start is None else np.asarray(start, dtype=np.float64)
    path = [s[:2].copy()]
    for _ in range(steps):
        a = planner.plan(s, dyn, cost)
        s = dyn(torch.as_tensor(s[None]), torch.as_tensor(a[None]), 0)[0].numpy()
        path.append(s[:2].copy())
    return s, np.array(path)


def test_unicycle_reaches_goal_behind_it():
    # goal behind and to the left: the planner must turn around
    planner = MPPI(LOW, HIGH, MPPIConfig(horizon=15, population=200, iterations=2), seed=0)
    s, _ = _drive(planner, goal=[-2.0, 1.5], steps=80)
    assert np.linalg.norm(s[:2] - [-2.0, 1.5]) < 0.3


def test_unicycle_goes_around_obstacle():
    # slightly off the straight line: dead ahead is MPPI's classic symmetric local minimum
    planner = MPPI(LOW, HIGH, MPPIConfig(horizon=20, population=300, iterations=2), seed=1)
    obstacle = np.array([[1.5, 0.3, 0.4]])
    s, path = _drive(planner, goal=[3.0, 0.0], steps=90, obstacles=obstacle)
    clearance = np.linalg.norm(path - obstacle[0, :2], axis=1) - obstacle[0, 2]
    assert clearance.min() > 0.0
    assert np.linalg.norm(s[:2] - [3.0, 0.0]) < 0.4


@pytest.mark.parametrize("sigma", [0.05, 0.1, 0.2])
def test_sigma_sets_the_spread(sigma):
    # mbrl-lib 0.2.0 ignores sigma; here std of the samples is sigma (beta = 1: no filter)
    planner = MPPI(LOW, HIGH, MPPIConfig(horizon=5, population=20000, sigma=sigma, beta=1.0))
    u = planner.sample_population()
    assert u.std().item() == pytest.approx(sigma, rel=0.03)
    # in env units the spread is sigma times the half range of each action dimension
    a = planner.to_env(u)
    np.testing.assert_allclose(a.std(dim=(0, 1)).numpy(), sigma * (HIGH - LOW) / 2, rtol=0.03)


def test_beta_filters_noise_over_the_horizon():
    beta = 0.4
    planner = MPPI(LOW, HIGH, MPPIConfig(horizon=30, population=20000, sigma=0.1, beta=beta))
    u = planner.sample_population()[..., 0]  # [N, H]
    # u_h = beta eps_h + (1 - beta) u_{h-1}, u_{-1} = 0: a stationary AR(1) in the limit
    var_inf = beta**2 * 0.1**2 / (1 - (1 - beta) ** 2)
    assert u[:, -1].var().item() == pytest.approx(var_inf, rel=0.05)
    lag1 = torch.corrcoef(torch.stack([u[:, -1], u[:, -2]]))[0, 1].item()
    assert lag1 == pytest.approx(1 - beta, abs=0.03)
    # and the first action is pulled toward the last executed one
    planner.past_action = torch.tensor([0.5, 0.0])
    u0 = planner.sample_population()[:, 0, 0]
    assert u0.mean().item() == pytest.approx((1 - beta) * 0.5, abs=0.01)


def test_warm_start_shifts_the_mean():
    planner = MPPI(LOW, HIGH, MPPIConfig(horizon=6, population=100, iterations=1), seed=3)
    _, path = _drive(planner, goal=[2.0, 1.0], steps=1)
    assert np.linalg.norm(path[-1]) > 0  # it moved: the plan is not trivial
    before = planner.mean.clone()  # the optimized plan, shifted once already
    first = planner.mean[0].clone()
    planner.plan(np.zeros(12), DubinsDynamics(), lambda s, a: torch.full((a.shape[0],), np.nan))
    # every rollout "diverged" (NaN cost): the mean is kept, then shifted by one step
    torch.testing.assert_close(planner.mean[:-1], before[1:])
    torch.testing.assert_close(planner.mean[-1], before[-1])
    torch.testing.assert_close(planner.past_action, first)


def test_actions_stay_inside_bounds():
    low, high = np.array([0.0, -0.2]), np.array([0.8, 0.2])
    planner = MPPI(
        low, high, MPPIConfig(horizon=5, population=500, sigma=3.0, beta=1.0, gamma=50.0)
    )
    a = planner.to_env(planner.sample_population())
    assert (a >= torch.tensor(low, dtype=a.dtype) - 1e-6).all()
    assert (a <= torch.tensor(high, dtype=a.dtype) + 1e-6).all()
    # a goal far beyond what the box allows: the plan saturates at the bound, never past it
    cost = GoalCost([100.0, 0.0])
    for _ in range(3):
        act = planner.plan(np.zeros(12), DubinsDynamics(), cost)
        assert np.all(act >= low - 1e-6) and np.all(act <= high + 1e-6)
    assert act[0] > 0.7


def test_seeded_determinism():
    cfg = MPPIConfig(horizon=8, population=64)
    a1 = _drive(MPPI(LOW, HIGH, cfg, seed=7), goal=[1.0, 1.0], steps=5)[1]
    a2 = _drive(MPPI(LOW, HIGH, cfg, seed=7), goal=[1.0, 1.0], steps=5)[1]
    a3 = _drive(MPPI(LOW, HIGH, cfg, seed=8), goal=[1.0, 1.0], steps=5)[1]
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, a3)
    planner = MPPI(LOW, HIGH, cfg, seed=7)
    first = _drive(planner, goal=[1.0, 1.0], steps=5)[1]
    planner.reset(seed=7)
    np.testing.assert_array_equal(_drive(planner, goal=[1.0, 1.0], steps=5)[1], first)


def test_presets_follow_the_paper():
    from sa_envs.asv.platform import ASV
    from sa_envs.quadx.platform import QUADX
    from sa_envs.ugv.platform import UGV

    g, q = preset("paper", UGV), preset("paper", QUADX)
    assert (g.iterations, g.population, g.gamma, g.sigma, g.beta) == (2, 1500, 0.9, 0.4, 0.4)
    assert (q.iterations, q.population, q.gamma, q.sigma, q.beta) == (2, 1024, 0.9, 0.4, 0.4)
    assert (g.horizon, q.horizon) == (20, 20)
    c = preset("cpu", UGV)
    assert (c.horizon, c.population, c.iterations) == (20, 500, 2)
    assert preset("paper", ASV) == g  # the boat plans like the ground robot
    with pytest.raises(ValueError, match="no planner preset 'gpu'"):
        preset("gpu", UGV)
    with pytest.raises(ValueError):
        MPPIConfig(beta=0.0)


class _ShiftModel:
    """Each member moves x by a different fixed amount; records the symbols it saw."""

    def __init__(self):
        self.seen = []

    def step(self, states, actions, symbols, members, sample=True, generator=None):
        self.seen.append(symbols.clone())
        out = states.clone()
        out[:, 0] += members.to(states.dtype) + 1.0
        return out


def test_trajectory_sampling_holds_member_and_symbol():
    model = _ShiftModel()
    g = torch.Generator().manual_seed(0)
    dyn = EnsembleDynamics(model, members=3, symbol=np.array([0.5, -1.0]), generator=g)
    planner = MPPI(LOW, HIGH, MPPIConfig(horizon=4, population=300, iterations=1))
    states = planner.rollout(torch.zeros(12), planner.to_env(planner.sample_population()), dyn)
    steps = torch.diff(states[:, :, 0], dim=1)  # per candidate: the same member every step
    assert (steps == steps[:, :1]).all()
    assert set(steps[:, 0].tolist()) == {1.0, 2.0, 3.0}  # all members are used
    for sym in model.seen:
        assert (sym == torch.tensor([0.5, -1.0])).all()


def test_gates_cost_is_continuous_through_a_gate():
    gates = np.array([[1.0, 0.0, 1.0], [2.0, 0.0, 1.0]])
    cost = GatesCost(gates, reach_distance=0.2)
    s = torch.zeros(3, 2, 12)
    s[:, :, 11] = 1.0
    s[0, 1, 9] = 0.85  # just before gate 0
    s[1, 1, 9] = 0.95  # just inside its reach: next gate counts now
    s[2, 1, 9] = 0.5
    c = cost(s, torch.zeros(3, 1, 4))
    assert c[1] < c[0] < c[2]
    assert c[1] == pytest.approx(1.05 + 0.0, abs=1e-5)  # distance to gate 1, nothing after
    crashed = s.clone()
    crashed[:, 1, 11] = 0.0
    assert (cost(crashed, torch.zeros(3, 1, 4)) > c + 99).all()


class _Unwrapped:
    """Just the attributes ``task_cost`` reads from an env (no simulation needed)."""

    def __init__(self, **attrs):
        self.__dict__.update(attrs)
        self.unwrapped = self


def test_task_cost_picks_the_platforms_cost():
    from sa_agents.pets.costs import task_cost
    from sa_envs.quadx.platform import QUADX
    from sa_envs.ugv.platform import UGV

    gates = [np.array([1.0, 0.0, 1.0]), np.array([2.0, 1.0, 1.5])]
    quad = _Unwrapped(targets=gates, goal_reach_distance=0.3, platform=QUADX)
    c = task_cost(quad, {})
    assert isinstance(c, GatesCost) and c.reach_distance == 0.3 and len(c.gates) == 2
    ugv = _Unwrapped(obstacles=np.array([[1.0, 1.0, 0.3]]), platform=UGV)
    c = task_cost(ugv, {"goal": np.array([4.0, 0.0])}, rho=2.0)
    assert isinstance(c, GoalCost) and c.rho == 2.0 and len(c.obstacles) == 1
    np.testing.assert_array_equal(c.goal.numpy(), [4.0, 0.0])
    with pytest.raises(ValueError, match="no remaining gates"):
        task_cost(_Unwrapped(targets=[], goal_reach_distance=0.3, platform=QUADX), {})
    with pytest.raises(TypeError, match="no platform descriptor"):
        task_cost(_Unwrapped(), {"goal": np.zeros(2)})
