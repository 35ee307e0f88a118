"""Sim-MPC: the platform's MPPI and cost planning through the env's own physics (privileged).

The ceiling of the closed loop: what a perfect learned model would reach with this planner
and this cost. Its model is the true simulator, hidden condition included
(:class:`~sa_envs.core.simulator.Simulator`: candidates rolled in the controlled env's own
pybullet client, which is then restored), so a task Sim-MPC fails is hard for the planner
or the cost, not for a model. ``blind=True`` (``Sim-MPC-blind``) plans in the same physics
with the hidden condition replaced by a nominal one: ceiling minus blind ceiling is what
knowing the condition is worth to this planner.

The planner is :class:`~sa_agents.pets.mppi.MPPI`, the one SA-PETS uses, with its own
population, horizon and replanning interval (:data:`SIM_MPC_SETTINGS`): a rollout here
costs a physics step per candidate and step, so the population is small and the plan is
recomputed every ``replan_every`` steps (in between, the next action of the current plan
is executed, :meth:`~sa_agents.pets.mppi.MPPI.advance`).

Privileged: it reads the env's physics. No agent may use it; it is a reference.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import gymnasium as gym
import numpy as np
import torch

from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.pets.cost_config import CostConfig
from sa_agents.pets.costs import task_cost
from sa_agents.pets.mppi import MPPIConfig
from sa_agents.wrappers import identifier_defaults
from sa_envs.core.platform import platform_of
from sa_envs.core.simulator import Simulator, simulator_of


@dataclass(frozen=True)
class SimMPCSettings:
    """Sim-MPC's planner size: MPPI population, horizon, iterations, and how many env steps
    one plan is followed before the next (``replan_every``)."""

    population: int
    horizon: int
    iterations: int = 1
    replan_every: int = 1
    gamma: float | None = None
    sigma: float | None = None

    def __post_init__(self) -> None:
        for k in ("population", "horizon", "iterations", "replan_every"):
            v = getattr(self, k)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"Sim-MPC {k} must be an integer >= 1, got {v!r}")
        for k in ("gamma", "sigma"):
            v = getattr(self, k)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ValueError(f"Sim-MPC {k} must be a number > 0 or None, got {v!r}")

    def planner(self, base: MPPIConfig) -> MPPIConfig:
        """``base`` (the platform's MPPI settings) at this size; gamma and sigma where set."""
        extra = {k: getattr(self, k) for k in ("gamma", "sigma") if getattr(self, k) is not None}
        return base.with_(population=self.population, horizon=self.horizon,
                          iterations=self.iterations, **extra)  # fmt: skip

    def with_(self, **changes) -> SimMPCSettings:
        known = {"population", "horizon", "iterations", "replan_every", "gamma", "sigma"}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ValueError(f"unknown Sim-MPC setting(s) {unknown}")
        return replace(self, **changes)


#: Per platform, sized so that 50 ground-robot pairs or 10 quadrotor episodes take about an
#: hour of one core of the 2-core development machine, measured there with the other core
#: busy: a ground-robot control step of physics ~3.5 ms and a restore ~0.05 ms; a
#: quadrotor step ~7 ms and a restore ~7 ms (pybullet restores every gate's links); a boat
#: step ~5.6 ms and a restore ~0.4 ms.
#: Ground robot: 32 candidates x 15 steps (1.5 s), a plan every 5 steps (0.5 s), with
#: much sharper weights (gamma 100: close to taking the best candidate, which an exact model
#: allows) and wider noise (sigma 0.8) than the learned models' MPPI. With 32 candidates the
#: platform's gamma 0.9 / sigma 0.4 averaged them to a crawl (D3 pair 0: 0.3 m/s, goal not
#: reached in 40 s; gamma 10 alone: not reached either; gamma 10 and sigma 0.8: reached in
#: 21.8 s), and where the robot is slowed every candidate moves alike, so even gamma 10
#: averaged them to a stop (D3 pairs 0-9: 8 of 10 at gamma 10; pair 3 stuck 13 s at a
#: wet-leaves border and not reached; at gamma 100 reached in 21.9 s).
#: Quadrotor: 32 x 15 steps (0.375 s), a plan every 3 steps, gamma 100. Boat: 32 x 20 steps
#: (2 s), a plan every 5 steps, gamma 100.
SIM_MPC_SETTINGS: dict[str, SimMPCSettings] = {
    "ugv": SimMPCSettings(population=32, horizon=15, replan_every=5, gamma=100.0, sigma=0.8),
    "quadx": SimMPCSettings(population=32, horizon=15, replan_every=3, gamma=100.0),
    "asv": SimMPCSettings(population=32, horizon=20, replan_every=5, gamma=100.0),
}


def settings_for(platform: str, overrides: dict | None = None) -> SimMPCSettings:
    """The Sim-MPC settings of ``platform`` with ``overrides`` (``ValueError`` for a platform
    without settings or an unknown key)."""
    if platform not in SIM_MPC_SETTINGS:
        raise ValueError(f"no Sim-MPC settings for platform {platform!r}; "
                         f"have {sorted(SIM_MPC_SETTINGS)}")  # fmt: skip
    return SIM_MPC_SETTINGS[platform].with_(**(overrides or {}))


class SimDynamics:
    """The planner's dynamics: every candidate rolled through the env's own physics.

    Only the whole-horizon form exists (``rollout``, which :class:`~sa_agents.pets.mppi.MPPI`
    uses when a dynamics object has one): a physics world steps one candidate at a time.
    """

    def __init__(self, simulator: Simulator, blind: bool = False):
        self.simulator = simulator
        self.blind = bool(blind)

    def rollout(self, state: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        states = self.simulator.rollout(actions.detach().cpu().double().numpy(), self.blind)
        return torch.as_tensor(states, dtype=actions.dtype, device=actions.device)

    def __call__(self, states: torch.Tensor, actions: torch.Tensor, t: int) -> torch.Tensor:
        raise TypeError("SimDynamics rolls whole action sequences (rollout), not batched steps")


class SimMPCAgent(SAPETSAgent):
    """SA-PETS's episode loop, planner and cost with the true simulator as its model.

    Nothing is learned or recorded (training episodes cost nothing but the driving).
    """

    def __init__(
        self,
        env: gym.Env,
        settings: SimMPCSettings,
        cost: CostConfig | dict | None = None,
        blind: bool = False,
        seed: int = 0,
    ):
        platform = platform_of(env)
        planner = settings.planner(MPPIConfig(**platform.planner_settings("cpu")))
        ident = identifier_defaults(env, "paper")  # built by the base class, never fed
        super().__init__(env, AgentConfig(planner=planner, identifier=ident, cost=cost,
                                          seed=seed, relabel=False, final_fit=False))  # fmt: skip
        self.settings = settings
        self.blind = bool(blind)
        self.simulator = simulator_of(env)
        self._dynamics = SimDynamics(self.simulator, self.blind)
        self._steps = 0

    def start_episode(self, train: bool) -> None:
        self.planner.reset()
        self._steps = 0

    def act(self, state: np.ndarray, info: dict) -> np.ndarray:
        replan = self._steps % self.settings.replan_every == 0
        self._steps += 1
        if not replan:
            return self.planner.advance()
        cost = task_cost(self.env, info, self.config.cost)
        return self.planner.plan(np.asarray(state, dtype=np.float64), self._dynamics, cost)

    def dynamics(self) -> SimDynamics:
        return self._dynamics

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        """Nothing to record or identify."""

    def train_model(self) -> dict:
        """Nothing to fit (the keys of a fit, so that loggers need no special case)."""
        return {"train_loss": [float("nan")], "best_val_loss": float("nan"), "epochs": 0}

    def predict_next(self, state: np.ndarray, action: np.ndarray) -> None:
        return None  # the simulator predicts exactly; control inconsistency is not scored

    def save(self, path):
        raise NotImplementedError("Sim-MPC has nothing learned to save")
