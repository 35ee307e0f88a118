"""What a robot platform *is*, in one place: the descriptor every consumer reads.

Each ``sa_envs`` env carries its :class:`Platform` at ``env.unwrapped.platform``, and every
consumer reads it instead of keying on env IDs: the state layout, the control period, what
the actions mean, the planner presets, which dynamics-model inputs apply, the exploratory
policy, the task geometry the planner's cost is built from, and platform constants such as
the quadrotor's hover thrust. Adding a platform is adding one descriptor ("Adding an
environment" in the docs). How a platform's situations are identified is the agents'
business: its identifier presets live in ``sa_agents.situation.presets``.

Only plain data and numpy live here (``sa_envs`` never imports ``sa_agents``): planner
presets are ``MPPIConfig`` keyword dicts, model choices are ``ModelSpec`` preset names, and
the task is returned as a :class:`GoalTarget` or :class:`GatesTarget` from which
``sa_agents.pets.costs.task_cost`` builds the torch cost.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np

from sa_envs.core.regressors import TransitionRegressors
from sa_envs.core.state import StateLayout


class Explorer(Protocol):
    """An exploratory data-collection policy: ``policy(obs, info, rng) -> action``."""

    def reset(self) -> None: ...

    def __call__(self, obs: np.ndarray, info: dict, rng: np.random.Generator) -> np.ndarray: ...


@dataclass(frozen=True)
class GoalTarget:
    """Reach ``goal`` (x, y) while avoiding ``obstacles`` (rows [x, y, radius])."""

    goal: np.ndarray
    obstacles: np.ndarray


@dataclass(frozen=True)
class GatesTarget:
    """Fly through ``gates`` (rows [x, y, z], in order); a gate counts within ``reach``.

    ``frames`` (optional, ``[n, 3, 3]``): each gate's rotation, columns = its local axes in
    the world frame (a PyFlyt gate's opening faces its local x; the course runs along its
    local y, in the gate's plane). ``passed`` / ``passed_frames`` (optional, ``[m, 3]`` /
    ``[m, 3, 3]``): the gates already flown through, still standing (obstacles).
    """

    gates: np.ndarray
    reach_distance: float
    frames: np.ndarray | None = None
    passed: np.ndarray | None = None
    passed_frames: np.ndarray | None = None


TaskTarget = GoalTarget | GatesTarget


def goal_task(env: Any, info: dict) -> GoalTarget:
    """Goal-reaching envs (ground robot, boat): ``info["goal"]`` and ``env.obstacles``."""
    obstacles = np.asarray(getattr(env, "obstacles", np.zeros((0, 3))), dtype=np.float64)
    return GoalTarget(np.asarray(info["goal"], dtype=np.float64)[:2], obstacles.reshape(-1, 3))


def _frozen(d: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType({k: MappingProxyType(dict(v)) if isinstance(v, Mapping) else v
                             for k, v in d.items()})  # fmt: skip


@dataclass(frozen=True)
class Platform:
    """A robot platform's descriptor (see the module docstring).

    Args:
        name: short name (``"ugv"``, ``"quadx"``, ``"asv"``, or a user's).
        state_layout: what ``info["state"]`` holds.
        action_names: one name per action entry, in order.
        action_doc: what the actions mean (units, frames).
        control_dt: seconds per env step.
        planner: ``MPPIConfig`` keyword arguments per preset name (``"paper"``, ``"cpu"``).
        models: ``ModelSpec`` preset name per model role (``"sa"``, ``"pets"`` and, where the
            inputs apply, the ablations ``"pe_y"``, ``"pe_rpy_vw"``, ``"full"``).
        explorer: builds the platform's exploratory policy (keyword arguments allowed).
        task: ``(env.unwrapped, info) -> GoalTarget | GatesTarget``, the task right now.
        constants: named physical constants (e.g. ``hover_thrust``).
        episode_cap: steps per episode of exploratory data collection.
        regressors: extra named regressors of a transition ``(s_prev, a, s)`` for the
            situation models (:class:`~sa_envs.core.regressors.TransitionRegressors`),
            e.g. the ground robot's inverse-dynamics terms; None for none.
        simulator: builds the privileged :class:`~sa_envs.core.simulator.Simulator` of an
            env (``simulator(env.unwrapped)``): its own physics, for the ``Sim-MPC``
            ceilings only; None where the platform has none.
    """

    name: str
    state_layout: StateLayout
    action_names: tuple[str, ...]
    action_doc: str
    control_dt: float
    planner: Mapping[str, Mapping[str, Any]]
    models: Mapping[str, str]
    explorer: Callable[..., Explorer]
    task: Callable[[Any, dict], TaskTarget]
    constants: Mapping[str, float] = field(default_factory=dict)
    episode_cap: int = 200
    regressors: TransitionRegressors | None = None
    simulator: Callable[[Any], Any] | None = None

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise ValueError(f"platform name must be a non-empty string, got {self.name!r}")
        if not (np.isfinite(self.control_dt) and self.control_dt > 0):
            raise ValueError(f"{self.name}: control_dt must be > 0, got {self.control_dt}")
        if not self.action_names:
            raise ValueError(f"{self.name}: action_names is empty")
        for role in ("sa", "pets"):
            if role not in self.models:
                raise ValueError(f"{self.name}: models needs a {role!r} entry")
        object.__setattr__(self, "planner", _frozen(self.planner))
        object.__setattr__(self, "models", MappingProxyType(dict(self.models)))
        object.__setattr__(self, "constants", MappingProxyType(dict(self.constants)))

    @property
    def action_dim(self) -> int:
        return len(self.action_names)

    def planner_settings(self, preset: str) -> dict[str, Any]:
        """A copy of the ``MPPIConfig`` keyword arguments of ``preset``."""
        if preset not in self.planner:
            raise ValueError(
                f"platform {self.name!r} has no planner preset {preset!r}; "
                f"have {sorted(self.planner)}"
            )
        return dict(self.planner[preset])

    def model(self, role: str) -> str:
        """The ``ModelSpec`` preset name for ``role``; ``ValueError`` where it does not apply."""
        if role not in self.models:
            raise ValueError(
                f"model {role!r} does not apply to platform {self.name!r} "
                f"(its models: {sorted(self.models)})"
            )
        return self.models[role]

    def with_(self, **changes: Any) -> Platform:
        """A copy with some fields changed (e.g. an env built at another control rate)."""
        return replace(self, **changes)


def platform_of(env: Any) -> Platform:
    """The descriptor of a (possibly wrapped) env; ``TypeError`` if it has none."""
    p = getattr(getattr(env, "unwrapped", env), "platform", None)
    if not isinstance(p, Platform):
        name = type(getattr(env, "unwrapped", env)).__name__
        raise TypeError(
            f"{name} has no platform descriptor (env.unwrapped.platform, a "
            "sa_envs.core.platform.Platform); see README 'Adding an environment'"
        )
    return p
