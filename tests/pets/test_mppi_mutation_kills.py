"""Exact behaviour of ``sa_agents.pets.mppi`` that the mutation run found unpinned (issue 14).

The config's accepted and rejected values at each boundary, the bound checks and their
error texts, the planner's dtype and device reaching the dynamics, the population drawn
from the planner's own generator (``u = clip(mean + sigma eps)`` exactly when beta = 1), the
documented clip after the noise filter, a dynamics object's own ``rollout`` being used,
and the normalized <-> env unit maps.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from sa_agents.pets.mppi import MPPI, MPPIConfig

LOW = np.array([-1.0, -2.0])
HIGH = np.array([3.0, 2.0])  # centre (1, 0), half-width (2, 2)


def _raises(message: str):
    return pytest.raises(ValueError, match=f"^{re.escape(message)}$")


@pytest.mark.parametrize(
    "field", [{"horizon": 0}, {"population": 0}, {"iterations": 0}], ids=lambda d: next(iter(d))
)
def test_zero_counts_raise_with_the_config_in_the_message(field):
    with _raises(f"horizon, population and iterations must be >= 1: {_repr(field)}"):
        MPPIConfig(**field)


def _repr(changes: dict) -> str:
    d = {**{f: getattr(MPPIConfig, f) for f in MPPIConfig.__dataclass_fields__}, **changes}
    return "MPPIConfig(" + ", ".join(f"{k}={v!r}" for k, v in d.items()) + ")"


def test_the_smallest_accepted_config_and_the_boundaries_of_gamma_sigma_beta():
    one = MPPIConfig(horizon=1, population=1, iterations=1, sigma=0.0, beta=1.0, gamma=1e-9)
    assert (one.horizon, one.population, one.iterations, one.sigma, one.beta) == (1, 1, 1, 0, 1)
    for bad in ({"gamma": 0.0}, {"sigma": -1e-9}, {"beta": 0.0}, {"beta": 1.5}):
        with _raises(f"need gamma > 0, sigma >= 0, 0 < beta <= 1: {_repr(bad)}"):
            MPPIConfig(**bad)


def test_config_to_dict_from_dict_and_with():
    cfg = MPPIConfig(horizon=4, population=8)
    assert cfg.to_dict() == {
        "horizon": 4, "population": 8, "iterations": 2, "gamma": 0.9, "sigma": 0.4, "beta": 0.4,
        "action_low": None, "action_high": None, "matmul_dtype": "float32",
    }  # fmt: skip
    assert MPPIConfig.from_dict(cfg.to_dict()) == cfg
    changed = cfg.with_(sigma=0.1, beta=1.0)
    assert changed == MPPIConfig(horizon=4, population=8, sigma=0.1, beta=1.0) and cfg.sigma == 0.4


def test_bad_action_bounds_are_rejected_with_their_own_message():
    same_shape = "action bounds must be finite and of the same shape"
    with _raises(same_shape):
        MPPI([-1.0, -1.0], [1.0, 1.0, 1.0])  # finite, shapes differ
    with _raises(same_shape):
        MPPI([-np.inf, -1.0], [1.0, 1.0])  # same shape, one low bound infinite
    with _raises(same_shape):
        MPPI([-1.0, -1.0], [1.0, np.nan])
    with _raises("need action_high > action_low, got [-1.  0.] / [1. 0.]"):
        MPPI([-1.0, 0.0], [1.0, 0.0])  # an empty interval (high == low)


def test_defaults_before_the_first_plan():
    p = MPPI(LOW, HIGH, MPPIConfig(horizon=3, population=4))
    assert p.seed == 0 and p.last_info == {}
    assert p.device == torch.device("cpu") and p.action_dim == 2
    # the warm start is the box centre for every step of the horizon
    np.testing.assert_array_equal(p.mean_actions, [[1.0, 0.0]] * 3)
    assert p.mean.shape == (3, 2) and p.past_action.shape == (2,)
    same = MPPI(LOW, HIGH, MPPIConfig(horizon=3, population=4), seed=0)
    assert torch.equal(p.sample_population(), same.sample_population())


def test_two_dimensional_bounds_are_flattened():
    p = MPPI(LOW[None], HIGH[None], MPPIConfig(horizon=2, population=3))
    assert p.action_dim == 2
    a = p.plan(np.zeros(3), lambda s, a, t: s, lambda s, a: torch.zeros(a.shape[0]))
    assert a.shape == (2,)
    np.testing.assert_array_equal(p.mean_actions.shape, (2, 2))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_dynamics_and_the_cost_see_the_planners_dtype(dtype):
    seen = []

    def dynamics(s, a, t):
        seen.append((s.dtype, a.dtype))
        return s + a.sum(dim=1, keepdim=True)

    def cost(states, actions):
        seen.append((states.dtype, actions.dtype))
        return (states[:, -1, 0] - 1.0) ** 2

    p = MPPI(LOW, HIGH, MPPIConfig(horizon=3, population=16, iterations=1), dtype=dtype)
    assert p.mean.dtype == dtype and p.past_action.dtype == dtype
    assert p.to_env(torch.zeros(2, dtype=dtype)).dtype == dtype
    assert p.to_normalized(torch.zeros(2, dtype=dtype)).dtype == dtype
    assert p.sample_population().dtype == dtype
    p.plan(np.zeros(1), dynamics, cost)
    assert seen and all(pair == (dtype, dtype) for pair in seen)
    assert p.mean.dtype == dtype and p.past_action.dtype == dtype


def test_unfiltered_population_is_the_clipped_mean_plus_sigma_times_the_generators_noise():
    cfg = MPPIConfig(horizon=4, population=50, sigma=0.7, beta=1.0)
    p = MPPI(LOW, HIGH, cfg, seed=11, dtype=torch.float64)
    p.mean = torch.full((4, 2), 0.25, dtype=torch.float64)
    got = p.sample_population()
    g = torch.Generator().manual_seed(11)
    eps = torch.randn(50, 4, 2, generator=g, dtype=torch.float64)
    assert torch.equal(got, (0.25 + 0.7 * eps).clamp(-1.0, 1.0))
    assert p.sample_population(n=5).shape == (5, 4, 2)


def test_filtered_candidates_are_clipped_even_from_a_previous_action_outside_the_box():
    # u_0 = clip(beta raw_0 + (1 - beta) u_prev): from u_prev = (+5, -5) the filter lands at
    # >= 2.6 / <= -2.6 before the clip, so every first action is exactly (1, -1)
    p = MPPI(LOW, HIGH, MPPIConfig(horizon=2, population=20, beta=0.4), seed=3)
    p.past_action = torch.tensor([5.0, -5.0])
    u = p.sample_population()
    assert torch.equal(u[:, 0], torch.tensor([1.0, -1.0]).expand(20, 2))
    assert u.min() >= -1.0 and u.max() <= 1.0


def test_a_dynamics_objects_own_rollout_is_used_for_the_whole_horizon():
    calls = {"rollout": 0, "step": 0}

    class Fused:
        def rollout(self, state, actions):
            calls["rollout"] += 1
            b, h, _ = actions.shape
            return torch.full((b, h + 1, state.shape[0]), 7.0)

        def __call__(self, s, a, t):  # never used when rollout exists
            calls["step"] += 1
            return s

    p = MPPI(LOW, HIGH, MPPIConfig(horizon=3, population=5))
    states = p.rollout(torch.zeros(4), torch.zeros(5, 3, 2), Fused())
    assert torch.equal(states, torch.full((5, 4, 4), 7.0)) and calls == {"rollout": 1, "step": 0}
    p.plan(np.zeros(4), Fused(), lambda s, a: s[:, -1, 0])
    assert calls == {"rollout": 3, "step": 0}  # 2 iterations, one fused rollout each


def test_normalized_and_env_units_map_into_each_other():
    p = MPPI(LOW, HIGH)
    u = torch.tensor([[-1.0, -1.0], [0.0, 0.5], [1.0, 1.0]])
    env = p.to_env(u)
    assert torch.equal(env, torch.tensor([[-1.0, -2.0], [1.0, 1.0], [3.0, 2.0]]))
    assert torch.equal(p.to_normalized(env), u)
    assert torch.equal(p.to_normalized(torch.tensor([3.0, 0.0])), torch.tensor([1.0, 0.0]))
