"""Experiment sizes: ``smoke`` (seconds per job: the tests; the numbers mean nothing),
``quick`` (a first real look in minutes: one seed, few pairs), ``cpu`` (this 2-core
machine, hours at most) and ``paper`` (the paper's scale; a GPU is recommended).

A preset is plain data; every experiment reads only the fields it needs, so adding an
experiment adds fields here rather than new knobs on the command line.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

#: The quadrotor's passive training data sources (``Preset.quad_data``).
QUAD_DATA = ("explore", "gates")

#: The platform name that stands for any platform without its own entry.
ANY_PLATFORM = "*"


def _allowed_keys(kind: str) -> frozenset[str] | None:
    """The keyword names an override of ``kind`` may set (``None``: not checked here)."""
    if kind == "planner":
        from sa_agents.pets.mppi import MPPIConfig

        return frozenset(f.name for f in dataclasses.fields(MPPIConfig))
    if kind == "model":
        from sa_agents.pets.spec import ModelSpec

        return frozenset(f.name for f in dataclasses.fields(ModelSpec))
    return None


def _plain(value: Any) -> Any:
    """A deep copy of ``value`` with every mapping a plain dict."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(_plain(v) for v in value)
    return value


@dataclass(frozen=True, eq=False)
class Overrides(Mapping):
    """Keyword overrides of one kind of settings (``kind``: ``"planner"``, MPPIConfig
    fields; ``"model"``, ModelSpec fields; ``"explore"``, ``"cost"``, ``"sim_mpc"``,
    ``"context"``: the arguments of the explorer, the task cost, Sim-MPC's settings, the
    context models), read-only; ``ValueError`` for a key the kind does not have. A mapping
    (``**overrides``, ``==`` a dict of the same items)."""

    kind: str
    values: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.values, Mapping):
            raise ValueError(f"{self.kind} overrides must be a mapping, got {self.values!r}")
        bad = [k for k in self.values if not isinstance(k, str)]
        allowed = _allowed_keys(self.kind)
        if allowed is not None:
            bad += sorted(k for k in self.values if isinstance(k, str) and k not in allowed)
        if bad:
            raise ValueError(f"{self.kind} overrides: unknown key(s) {bad}")
        object.__setattr__(self, "values", _plain(self.values))

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def __iter__(self):
        return iter(self.values)

    def __len__(self) -> int:
        return len(self.values)

    def to_dict(self) -> dict:
        return _plain(self.values)


@dataclass(frozen=True, eq=False)
class PerPlatform(Mapping):
    """One kind of :class:`Overrides` per platform name (``env.unwrapped.platform.name``;
    ``"*"``: any platform without its own entry, where the kind falls back to it); a
    mapping of platform name -> :class:`Overrides`."""

    kind: str
    table: Mapping[str, Overrides] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.table, Mapping):
            raise ValueError(f"{self.kind}: a mapping of platform name -> overrides, "
                             f"got {self.table!r}")  # fmt: skip
        table = {}
        for name, entry in self.table.items():
            if not isinstance(name, str) or not name:
                raise ValueError(f"{self.kind}: platform names are non-empty strings, got {name!r}")
            if isinstance(entry, Overrides):
                if entry.kind != self.kind:
                    raise ValueError(f"{self.kind}[{name!r}] holds {entry.kind} overrides")
                table[name] = entry
            else:
                table[name] = Overrides(self.kind, entry)
        object.__setattr__(self, "table", table)

    def __getitem__(self, platform: str) -> Overrides:
        return self.table[platform]

    def __iter__(self):
        return iter(self.table)

    def __len__(self) -> int:
        return len(self.table)

    def for_platform(self, platform: str, fallback: bool = True) -> dict:
        """The overrides of ``platform`` (else, with ``fallback``, ``"*"``'s; else {})."""
        entry = self.table.get(platform)
        if entry is None and fallback:
            entry = self.table.get(ANY_PLATFORM)
        return {} if entry is None else entry.to_dict()

    def to_dict(self) -> dict:
        return {name: entry.to_dict() for name, entry in self.table.items()}


#: The Preset fields holding overrides, and their kinds.
_SHARED = {"planner_overrides": "planner", "context_model": "context"}
_PER_PLATFORM = {"platform_planner": "planner", "model": "model", "explore": "explore",
                 "cost": "cost", "sim_mpc": "sim_mpc"}  # fmt: skip
#: Integer sizes: every one counts something there must be at least one of.
_COUNTS = ("train_episodes", "train_max_steps", "pairs", "eval_max_steps", "curve_episodes",
           "curve_max_steps", "quad_budget", "quad_eval_episodes", "sb3_timesteps",
           "predict_train_steps", "predict_test_steps", "detect_steps", "seeds")  # fmt: skip


@dataclass(frozen=True)
class Preset:
    """Sizes for every ``sa-compare`` experiment.

    ``planner``: the agent's MPPI preset ("cpu"/"paper") and ``planner_overrides`` on top of
    it, then ``platform_planner``'s overrides for the env's platform (e.g. the quadrotor's
    planning box, ``MPPIConfig.action_low`` / ``action_high``). ``model``:
    :class:`~sa_agents.pets.model.ModelSpec` overrides per platform name
    (``env.unwrapped.platform.name``; ``"*"`` for any other platform); ``context_model``:
    keyword arguments of the PE+LSTM and CaDM models. Navigation: ``train_episodes`` active
    episodes (the first explores at random) of at most ``train_max_steps`` on the world
    itself, then ``pairs`` seeded start/goal pairs of at most ``eval_max_steps``. Curves:
    ``curve_episodes`` active episodes in the Inspection World. Quadrotor: train until
    ``quad_budget`` transitions, then ``quad_eval_episodes`` test episodes. SB3 methods get
    ``sb3_timesteps`` (navigation, curves) or ``quad_budget`` transitions. Prediction:
    ``predict_train_steps`` / ``predict_test_steps`` transitions of exploratory driving.
    ``quad_data``: the quadrotor's passive training data, ``"explore"`` (the platform's
    exploratory stream) or ``"gates"`` (gate flight by a noisy PID,
    :mod:`baselines.gate_flight`).
    Detection: ``detect_steps``. ``sim_mpc``: overrides of the privileged Sim-MPC's
    planner size per platform name (``"*"`` for any). ``explore``: explorer arguments per
    platform name for the training data (quadrotor attitude set-points up to 0.6 rad).
    ``cost``: task-cost arguments per platform name (the quadrotor's
    :class:`~sa_agents.pets.costs.GatesCost`).
    A tilt limit at the data's tilt keeps MPPI inside the region the model was trained on
    (with PyFlyt's 1.2 rad and near-hover data the planner tilted past what the model had
    seen, its one-step error grew tenfold and more, and the inspected E3 episodes crashed
    after 40-60 steps).

    The override fields may be given as plain dicts (as ``--set`` parses them): they are
    stored as :class:`Overrides` / :class:`PerPlatform`, checked here, and :meth:`to_dict`
    gives the plain dicts back (the form job files record, so a rerun resumes).
    """

    name: str
    planner: str = "cpu"
    planner_overrides: Overrides = field(default_factory=dict)
    platform_planner: PerPlatform = field(default_factory=dict)
    model: PerPlatform = field(default_factory=dict)
    context_model: Overrides = field(default_factory=dict)
    train_episodes: int = 5
    train_max_steps: int = 300
    pairs: int = 10
    eval_max_steps: int = 400
    curve_episodes: int = 10
    curve_max_steps: int = 600
    quad_budget: int = 2000
    quad_eval_episodes: int = 10
    quad_data: str = "explore"
    sb3_timesteps: int = 20_000
    predict_train_steps: int = 3000
    predict_test_steps: int = 1000
    detect_steps: int = 3000
    seeds: int = 3
    explore: PerPlatform = field(default_factory=lambda: {"quadx": {"max_tilt": 0.6}})
    cost: PerPlatform = field(default_factory=lambda: {"quadx": {"tilt_limit": 0.6}})
    sim_mpc: PerPlatform = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.quad_data not in QUAD_DATA:
            raise ValueError(f"quad_data must be one of {QUAD_DATA}, got {self.quad_data!r}")
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"a preset's name is a non-empty string, got {self.name!r}")
        for k in _COUNTS:
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{k} must be an integer >= 1, got {v!r}")
        for k, kind in _SHARED.items():
            v = getattr(self, k)
            object.__setattr__(self, k, v if isinstance(v, Overrides) else Overrides(kind, v))
        for k, kind in _PER_PLATFORM.items():
            v = getattr(self, k)
            if not isinstance(v, PerPlatform):
                object.__setattr__(self, k, PerPlatform(kind, v))
            elif v.kind != kind:
                raise ValueError(f"{k} holds {v.kind} overrides, not {kind}")

    def to_dict(self) -> dict:
        """Plain data (JSON-able): the overrides as nested dicts."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.to_dict() if isinstance(v, Overrides | PerPlatform) else v
        return out

    def planner_for(self, platform: str) -> dict:
        """The MPPI overrides for platform ``platform``: ``planner_overrides``, then its own."""
        return {
            **self.planner_overrides.to_dict(),
            **self.platform_planner.for_platform(platform, False),
        }

    def model_for(self, platform: str) -> dict:
        """The ModelSpec overrides for platform ``platform`` (its own, else ``"*"``)."""
        return self.model.for_platform(platform)

    def explore_for(self, platform: str) -> dict:
        """The explorer arguments for platform ``platform`` ({} if none)."""
        return self.explore.for_platform(platform, False)

    def sim_mpc_for(self, platform: str) -> dict:
        """Overrides of Sim-MPC's settings (:data:`baselines.sim_mpc.SIM_MPC_SETTINGS`) for
        platform ``platform`` (its own, else ``"*"``; {} if none)."""
        return self.sim_mpc.for_platform(platform)

    def cost_for(self, platform: str) -> dict:
        """The task-cost arguments for platform ``platform`` ({} if none)."""
        return self.cost.for_platform(platform, False)


_SMOKE_MODEL = {"members": 2, "hidden": 16, "max_epochs": 3, "patience": 2}

# The paper's networks, except the quadrotor's 1024-wide resmlp (seconds per plan step on a
# CPU): the 3x200 mlp instead. Fits stop at 64 epochs (early stopping usually ends sooner).
_CPU_MODEL = {
    "*": {"max_epochs": 64},
    "quadx": {"arch": "mlp", "hidden": 200, "lr_plateau": False, "max_epochs": 64},
}

# The quadrotor's gates cost on the cpu preset (sa_agents.pets.costs.GatesCost). The
# velocity across the line to the gate is damped (without it the drone orbits the gate), the
# aim point is 0.13 m beside the gate's plane with the bars as obstacles (the course runs in
# the plane: a line to the centre meets a side bar) and the tilt stays below the data's (0.6
# at most). The ablation that chose it: docs/results.md, "Quadrotor gates under wind".
_CPU_QUADX_COST = {
    "tilt_limit": 0.45,
    "lateral_weight": 1.0,
    "aim_offset": 0.13,
    "aim_reach": 0.07,
    "bar_margin": 0.1,
}

# The quadrotor's planning box on the cpu preset (MPPIConfig.action_low / action_high): yaw
# rate within +-0.8 rad/s (the gate data's p99 is 0.75; the env allows +-pi), the other
# commands the env's. Without it MPPI spun the drone (yaw-rate commands to 2 rad/s), out of
# the data, and the plans' 20-step error grew past 1 m: a learned model is trusted only
# where its data went (what the box does to each method: docs/results.md, "Quadrotor gates
# under wind").
_CPU_QUADX_PLANNER = {
    "action_low": [-math.pi, -math.pi, -0.8, 0.0],
    "action_high": [math.pi, math.pi, 0.8, 0.8],
}

PRESETS: dict[str, Preset] = {
    "smoke": Preset(
        name="smoke",
        planner_overrides={"population": 32, "horizon": 4, "iterations": 1},
        model={"*": _SMOKE_MODEL, "quadx": {**_SMOKE_MODEL, "arch": "mlp"}},
        context_model={"hidden": 16, "max_epochs": 2, "members": 2},
        train_episodes=2,
        train_max_steps=12,
        pairs=2,
        eval_max_steps=10,
        curve_episodes=2,
        curve_max_steps=10,
        quad_budget=30,
        quad_eval_episodes=2,
        sb3_timesteps=64,
        predict_train_steps=120,
        predict_test_steps=60,
        detect_steps=150,
        seeds=1,
        sim_mpc={"*": {"population": 3, "horizon": 3, "replan_every": 2}},
    ),
    "quick": Preset(
        name="quick",
        planner_overrides={"population": 250},
        model=_CPU_MODEL,
        context_model={"max_epochs": 64},
        train_episodes=5,  # 3 x 200 steps left the ensembles at 0/5 goals on D1
        train_max_steps=300,
        pairs=5,
        eval_max_steps=300,
        curve_episodes=4,
        quad_budget=600,
        quad_eval_episodes=3,
        sb3_timesteps=5000,
        predict_train_steps=1500,
        predict_test_steps=500,
        detect_steps=1500,
        seeds=1,
    ),
    # Sized from measurements on the 2-core dev box: the 3x200 ensemble with population 250,
    # H 20 plans in ~50 ms; the quadrotor uses the same mlp (the paper's 1024-wide resmlp is
    # seconds per plan step on a CPU).
    "cpu": Preset(
        name="cpu",
        planner_overrides={"population": 250},
        model=_CPU_MODEL,
        context_model={"max_epochs": 64},
        quad_budget=5000,
        curve_max_steps=1800,  # 180 s: the mission takes ~150 s along the track
        cost={"quadx": _CPU_QUADX_COST},
        platform_planner={"quadx": _CPU_QUADX_PLANNER},
    ),
    # The paper: 50 pairs per world, its MPPI tables, its networks, 100k quadrotor transitions.
    "paper": Preset(
        name="paper",
        planner="paper",
        train_episodes=50,
        train_max_steps=600,
        pairs=50,
        eval_max_steps=600,
        curve_episodes=100,
        curve_max_steps=900,
        quad_budget=100_000,
        sb3_timesteps=1_000_000,
        predict_train_steps=20_000,
        predict_test_steps=5000,
        detect_steps=20_000,
        seeds=5,
    ),
}


def get_preset(name: str) -> Preset:
    """The named preset; ``ValueError`` listing the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose from {sorted(PRESETS)}") from None
