"""Typed identifier settings: one frozen dataclass per identifier kind.

An :class:`IdentifierConfig` is everything needed to build an identifier except the vector
length, the mode (training or frozen) and what the vectors are (metadata). It is validated
when it is made (``ValueError`` naming the setting), saved with the library, and it knows
which of the env's state entries its identifier reads:

- ``targets``: the state entries the hidden condition acts on (the identifier models them
  given the regressors); ``state_entries``: the only state entries it sees at all (in both
  ``f(s_prev)`` and ``f(s)``, with every action); ``inputs="regressors"``: the targets are
  regressed on the platform's transition regressors alone instead of ``[f(s_prev), a]``.
- :meth:`IdentifierConfig.resolve` turns those names into the column selection ``select`` and
  the regressor count ``n_inputs`` of a featurizer's vectors, once, when a tracker is built.

The kinds themselves (which class a config builds, which file format it saves) are declared
in :mod:`sa_agents.situation.registry`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from sa_agents.situation.features import TransitionFeaturizer
from sa_agents.situation.regressor_features import RegressorFeaturizer
from sa_agents.situation.symbol import SymbolEncoder
from sa_agents.situation.tracker import SituationTracker
from sa_agents.situation.validation import integer, number
from sa_envs.core.platform import Platform
from sa_envs.core.state import StateLayout

#: What the situation models regress on: ``"state"``, ``[f(s_prev), a]`` (default), or
#: ``"regressors"``, the platform's transition regressors alone.
INPUT_KINDS = ("state", "regressors")

#: The settings that say which columns an identifier reads (not the identifier's own).
SPEC_FIELDS = ("targets", "state_entries", "inputs")


def _names(name: str, v: Any) -> tuple[str, ...] | None:
    if v is None:
        return None
    if isinstance(v, str) or not all(isinstance(s, str) for s in v):
        raise ValueError(f"{name} must be a sequence of state entry names, got {v!r}")
    return tuple(v)


@dataclass(frozen=True)
class IdentifierConfig:
    """Base of every identifier kind's settings (see the module docstring).

    Subclasses set :attr:`kind`, add their fields (all with defaults), validate them in
    ``__post_init__`` (calling ``super().__post_init__()``) and implement
    :meth:`symbol_dim`; :func:`~sa_agents.situation.registry.register_identifier` ties a
    config class to the identifier class it builds.
    """

    kind: ClassVar[str] = ""
    #: whether :meth:`resolve` gives ``n_inputs`` the featurizer's regressor count
    needs_inputs: ClassVar[bool] = False

    targets: tuple[str, ...] | None = None
    state_entries: tuple[str, ...] | None = None
    inputs: str = "state"
    select: tuple[int, ...] | None = None
    n_inputs: int | None = None

    def __post_init__(self) -> None:
        self._set("targets", _names("targets", self.targets))
        self._set("state_entries", _names("state_entries", self.state_entries))
        if self.inputs not in INPUT_KINDS:
            raise ValueError(f"inputs must be one of {INPUT_KINDS}, got {self.inputs!r}")
        if self.select is not None:
            sel = tuple(integer("select entry", i, 0) for i in self.select)
            if not sel:
                raise ValueError("select must name at least one entry")
            self._set("select", sel)
        if self.n_inputs is not None:
            self._set("n_inputs", integer("n_inputs", self.n_inputs))

    def _set(self, name: str, value: Any) -> None:
        """Normalise a field in ``__post_init__`` (the dataclass is frozen)."""
        object.__setattr__(self, name, value)

    # ---------------------------------------------------------------- conversion
    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, settings: Mapping[str, Any]) -> IdentifierConfig:
        """This kind's config from plain settings (a file's, a user's); ``ValueError`` naming
        any key it does not have."""
        unknown = sorted(set(settings) - set(cls.field_names()))
        if unknown:
            raise ValueError(
                f"unknown {cls.kind!r} identifier settings {unknown}; "
                f"it has {sorted(cls.field_names())}"
            )
        return cls(**dict(settings))

    def to_dict(self) -> dict[str, Any]:
        """Plain settings (lists for tuples: JSON-able), with ``"kind"``."""
        out: dict[str, Any] = {"kind": self.kind}
        for name in self.field_names():
            v = getattr(self, name)
            out[name] = list(v) if isinstance(v, tuple) else v
        return out

    def own_settings(self) -> dict[str, Any]:
        """The identifier's own settings, without the kind and the column names."""
        d = self.to_dict()
        for k in ("kind", *SPEC_FIELDS):
            d.pop(k)
        return d

    def replace(self, **changes: Any) -> IdentifierConfig:
        """A validated copy with some settings changed (``ValueError`` on an unknown key)."""
        unknown = sorted(set(changes) - set(self.field_names()))
        if unknown:
            raise ValueError(
                f"unknown {self.kind!r} identifier settings {unknown}; "
                f"it has {sorted(self.field_names())}"
            )
        return dataclasses.replace(self, **changes)

    # ---------------------------------------------------------------- building
    def build(self, dim: int, *, training: bool = True, metadata: dict | None = None) -> Any:
        """A new identifier of this kind for ``dim``-D vectors (the class registered for it)."""
        cls = getattr(type(self), "_identifier_cls", None)
        if cls is None:
            raise ValueError(f"{type(self).__name__} is not registered (register_identifier)")
        return cls(dim, config=self, training=training, metadata=metadata)

    def symbol_dim(self, dim: int | None = None) -> int:
        """The symbol length its identifier will have for ``dim``-D vectors (``ValueError``
        where it depends on ``dim`` and that is None)."""
        raise NotImplementedError

    def featurizer(
        self,
        platform: Platform | None,
        action_dim: int | None = None,
        layout: StateLayout | None = None,
    ) -> TransitionFeaturizer | RegressorFeaturizer:
        """The featurizer whose columns this config selects: the platform's state layout
        (or ``layout``) with ``action_dim`` actions (default the platform's), plus the
        platform's regressors for ``inputs="regressors"``."""
        if platform is not None and not isinstance(platform, Platform):
            raise TypeError(f"platform must be a Platform, got {type(platform).__name__}")
        if platform is None:
            if layout is None or action_dim is None:
                raise ValueError("a featurizer needs a platform, or a state layout and action_dim")
            if self.inputs == "regressors":
                raise ValueError("inputs='regressors' needs a platform that declares regressors")
            return TransitionFeaturizer(layout, int(action_dim))
        n = platform.action_dim if action_dim is None else int(action_dim)
        base = TransitionFeaturizer(platform.state_layout, n)
        if self.inputs != "regressors":
            return base
        if platform.regressors is None:
            raise ValueError(f"platform {platform.name!r} declares no regressors")
        return RegressorFeaturizer(base, platform.regressors)

    def build_tracker(
        self,
        action_space: gym.Space,
        platform: Platform | None = None,
        *,
        layout: StateLayout | None = None,
        featurizer: Any = None,
        dim: int | None = None,
        training: bool = True,
        preset: str | None = None,
    ) -> SituationTracker:
        """A :class:`SituationTracker` with a new identifier of this config for an env with
        this action space and platform (or state ``layout``): its own featurizer unless
        one is given, the named entries resolved to columns (:meth:`resolve`, against the
        platform's featurizer), and, on a platform, metadata saying what the vectors are
        (checked when a saved library is loaded into an env)."""
        action_dim = action_dim_of(action_space)
        names_from = None
        if platform is not None:
            names_from = self.featurizer(platform)
        elif featurizer is None or hasattr(featurizer, "state_feature_dim"):
            names_from = featurizer or self.featurizer(None, action_dim, layout)
        if featurizer is None:
            featurizer = self.featurizer(platform, action_dim, layout)
        cfg = self.resolve(names_from, featurizer) if names_from is not None else self
        if cfg.n_inputs is None and cfg.uses_inputs():
            cfg = cfg.replace(n_inputs=getattr(featurizer, "input_dim", None))
        metadata = None
        if platform is not None:
            metadata = {
                "platform": platform.name,
                "featurizer_dim": getattr(featurizer, "dim", None),
                "state_layout": list(platform.state_layout.names),
                "preset": preset,
            }
        return SituationTracker(
            featurizer, config=cfg, action_space=action_space, dim=dim, training=training,
            metadata=metadata,
        )  # fmt: skip

    def resolve(self, featurizer: Any, inputs_from: Any = None) -> IdentifierConfig:
        """The column selection of ``featurizer``'s vectors that the named entries mean.

        ``select`` stays if given; otherwise ``targets`` / ``state_entries`` /
        ``inputs="regressors"`` select the regressors (``[f(s_prev), a]`` or the platform's
        regressors) followed by the target columns of ``f(s)``, and ``n_inputs`` becomes the
        number of regressors. A kind that regresses on the leading entries
        (:meth:`uses_inputs`) gets the ``input_dim`` of ``inputs_from`` (default
        ``featurizer``) otherwise."""
        changes: dict[str, Any] = {}
        regress = self.inputs == "regressors"
        if self.select is None and (self.targets or self.state_entries or regress):
            kept = list(range(featurizer.state_feature_dim))
            if self.state_entries is not None:
                kept = feature_columns(featurizer, self.state_entries)
            first = featurizer.state_feature_dim
            actions = list(range(first, first + featurizer.action_dim))
            inputs = list(featurizer.regressor_columns) if regress else kept + actions
            outputs = kept if self.targets is None else feature_columns(featurizer, self.targets)
            ni = featurizer.input_dim
            changes["select"] = tuple(inputs + [ni + i for i in outputs])
            if self.n_inputs is None and (self.targets is not None or regress):
                changes["n_inputs"] = len(inputs)
        if self.n_inputs is None and "n_inputs" not in changes and self.uses_inputs():
            source = featurizer if inputs_from is None else inputs_from
            changes["n_inputs"] = getattr(source, "input_dim", None)
        return dataclasses.replace(self, **changes) if changes else self

    def uses_inputs(self) -> bool:
        """Whether the identifier regresses on the leading ``n_inputs`` entries."""
        return self.needs_inputs

    def check_layout(self, layout: Any, regressors: Any = None, where: str = "") -> None:
        """``ValueError`` naming a state entry the layout does not have (or regressors the
        platform does not declare)."""
        for name in (*(self.targets or ()), *(self.state_entries or ())):
            try:
                layout.index(name)
            except KeyError as e:
                raise ValueError(
                    f"{where}{self.kind} preset names unknown state entry {name!r}"
                ) from e
        if self.inputs == "regressors" and regressors is None:
            raise ValueError(f"{where}inputs='regressors' needs the platform's regressors")


def action_dim_of(space: gym.Space) -> int:
    """Entries of an action: a ``Box``'s size, 1 for a ``Discrete``; ``TypeError`` else."""
    if isinstance(space, gym.spaces.Box):
        return int(np.prod(space.shape))
    if isinstance(space, gym.spaces.Discrete):
        return 1
    raise TypeError(f"unsupported action space {space}")


def feature_columns(featurizer: Any, entries: Sequence[str]) -> list[int]:
    """Columns of ``f(s)`` that come from the named state entries (an angle gives two)."""
    names = featurizer.state_feature_names
    cols = [i for n in entries for i, f in enumerate(names) if f in (n, f"sin_{n}", f"cos_{n}")]
    return sorted(cols)


#: The paper's library models and detectors (see :mod:`sa_agents.situation.identifier`).
LIBRARY_MODELS = ("joint", "conditional", "residual")
DETECTOR_NAMES = ("joint", "conditional")


@dataclass(frozen=True)
class PaperConfig(IdentifierConfig):
    """Settings of :class:`~sa_agents.situation.identifier.SituationIdentifier` (the
    paper's Algorithm 2 and its variants; every option is described there)."""

    kind: ClassVar[str] = "paper"

    hazard_lambda: float = 60.0
    tau: float = 80.0
    min_support: int = 60
    max_run_length: int | None = 300
    warmup: int | None = None
    symbol: str = "logmgf"
    symbol_kwargs: dict | None = None
    shrinkage: float = 0.1
    min_variance: float = 1e-6
    confirm: int = 5
    detector: str = "joint"
    library_model: str = "joint"
    match: str = "mahalanobis"
    match_window: int | None = None
    refine: bool = False
    library_floor: float = 0.0
    symbol_source: str = "library"
    prior_kwargs: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        super().__post_init__()
        if number("hazard_lambda", self.hazard_lambda) <= 1.0:
            raise ValueError(
                f"hazard_lambda must be > 1 (hazard 1/lambda), got {self.hazard_lambda!r}"
            )
        self._set("hazard_lambda", float(self.hazard_lambda))
        self._set("tau", number("tau", self.tau, 0.0))
        self._set("min_support", integer("min_support", self.min_support, 2))
        self._set("confirm", integer("confirm", self.confirm, 1))
        if self.max_run_length is not None:
            self._set("max_run_length", integer("max_run_length", self.max_run_length, 1))
        if self.warmup is not None:
            self._set("warmup", integer("warmup", self.warmup, 2))
        shrinkage = number("shrinkage", self.shrinkage)
        if not 0.0 <= shrinkage <= 1.0:
            raise ValueError(f"shrinkage must be in [0, 1], got {self.shrinkage!r}")
        self._set("shrinkage", shrinkage)
        self._set("min_variance", number("min_variance", self.min_variance, 0.0))
        self._check_models()
        if self.match_window is not None:
            self._set("match_window", integer("match_window", self.match_window, 1))
        self._set("refine", bool(self.refine))
        self._set("symbol_kwargs", None if self.symbol_kwargs is None else dict(self.symbol_kwargs))
        self._set("prior_kwargs", dict(self.prior_kwargs or {}))

    def _check_models(self) -> None:
        if self.detector not in DETECTOR_NAMES:
            raise ValueError(
                f"unknown detector {self.detector!r}; choose from {sorted(DETECTOR_NAMES)}"
            )
        if self.library_model not in LIBRARY_MODELS:
            raise ValueError(
                f"library_model must be one of {LIBRARY_MODELS}, got {self.library_model!r}"
            )
        if self.library_model != "joint" and self.detector != "conditional":
            raise ValueError(
                f"library_model={self.library_model!r} needs detector='conditional' (its prior)"
            )
        if self.symbol_source not in ("library", "run"):
            raise ValueError(
                f"symbol_source must be 'library' or 'run', got {self.symbol_source!r}"
            )
        if self.symbol_source == "run" and self.symbol == "onehot":
            raise ValueError("a one-hot symbol needs library ids: use symbol_source='library'")
        floor = number("library_floor", self.library_floor)
        if floor < 0:
            raise ValueError(f"library_floor must be >= 0, got {self.library_floor}")
        self._set("library_floor", floor)
        joint = self.library_model == "joint" and self.detector == "joint"
        if floor > 0 and not (self.library_model == "residual" or joint):
            raise ValueError(
                "library_floor scales the prior's noise covariance: it needs the joint library "
                "with the joint detector, or the residual library"
            )

    def uses_inputs(self) -> bool:
        return self.detector == "conditional"

    def symbol_dim(self, dim: int | None = None) -> int:
        if self.symbol == "mean":
            if dim is None:
                raise ValueError(
                    "the 'mean' symbol is as long as the situation vector: pass dim= (or a "
                    "featurizer with a .dim attribute)"
                )
            n = int(dim) if self.select is None else len(self.select)
            if self.library_model == "residual":
                n -= int(self.n_inputs or 0)
            return n
        return SymbolEncoder(1, self.symbol, **(self.symbol_kwargs or {})).dim


#: The dynamics identifier's symbols and changepoint sources.
FILTER_SYMBOLS = ("posterior", "bias", "onehot", "logmgf")
CHANGEPOINT_SOURCES = ("filter", "bocd")


@dataclass(frozen=True)
class FilterConfig(IdentifierConfig):
    """Settings of :class:`~sa_agents.situation.dynamics_identifier.DynamicsIdentifier`
    (dynamics models learned without labels and a filter over them; see its docstring)."""

    kind: ClassVar[str] = "filter"
    needs_inputs: ClassVar[bool] = True

    hazard_lambda: float = 30.0
    max_situations: int = 8
    n_situations: int | None = None
    min_support: int = 15
    novelty: float = 0.0
    warmup: int = 300
    refit_every: int = 1000
    refit_min: int = 1000
    buffer_size: int = 20000
    em_restarts: int = 2
    em_windows: tuple[int, ...] = (7,)
    merge_below: float = 0.0
    stickiness: float = 1000.0
    tied_slopes: bool = True
    prior_strength: float = 20.0
    max_run_length: int = 300
    prune_mass: float = 1e-4
    symbol: str = "posterior"
    changepoint_source: str = "filter"
    confirm: int = 3
    confirm_prob: float = 0.0
    keep_belief: bool = False
    unknown_penalty: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.select is not None and len(set(self.select)) != len(self.select):
            raise ValueError(f"select must be distinct indices, got {list(self.select)}")
        if self.symbol not in FILTER_SYMBOLS:
            raise ValueError(f"symbol must be one of {FILTER_SYMBOLS}, got {self.symbol!r}")
        if self.changepoint_source not in CHANGEPOINT_SOURCES:
            raise ValueError(f"changepoint_source must be one of {CHANGEPOINT_SOURCES}")
        hazard = number("hazard_lambda", self.hazard_lambda, 1.0)
        self._set("hazard_lambda", hazard)
        max_k = integer("max_situations", self.max_situations)
        self._set("max_situations", max_k)
        if self.n_situations is not None:
            n_fit = integer("n_situations", self.n_situations)
            if n_fit > max_k:
                raise ValueError(f"n_situations must be in [1, max_situations={max_k}]")
            self._set("n_situations", n_fit)
        windows = tuple(integer("em_windows entry", w) for w in self.em_windows)
        if not windows:
            raise ValueError("em_windows must name at least one smoothing window")
        self._set("em_windows", windows)
        cprob = number("confirm_prob", self.confirm_prob, 0.0, low_open=False)
        if not cprob < 1.0:
            raise ValueError(f"confirm_prob must be in [0, 1), got {self.confirm_prob!r}")
        self._set("confirm_prob", cprob)
        self._set("warmup", integer("warmup", self.warmup, 2))
        if self.n_inputs is not None and self.warmup < 2 * self.n_inputs:
            raise ValueError(
                f"warmup={self.warmup} must be >= 2 n_inputs = {2 * self.n_inputs} "
                "(the prior's fit)"
            )
        self._check_numbers()

    def _check_numbers(self) -> None:
        for name, low in (("min_support", 2), ("refit_every", 0), ("refit_min", 2),
                          ("buffer_size", 2), ("em_restarts", 0), ("max_run_length", 1),
                          ("confirm", 1)):  # fmt: skip
            self._set(name, integer(name, getattr(self, name), low))
        self._set("novelty", number("novelty", self.novelty))
        for name in ("merge_below", "stickiness", "unknown_penalty"):
            self._set(name, number(name, getattr(self, name), 0.0, low_open=False))
        self._set("prior_strength", number("prior_strength", self.prior_strength, 0.0))
        prune = number("prune_mass", self.prune_mass, 0.0)
        if not prune < 0.1:
            raise ValueError(f"prune_mass must be in (0, 0.1), got {self.prune_mass}")
        self._set("prune_mass", prune)
        self._set("tied_slopes", bool(self.tied_slopes))
        self._set("keep_belief", bool(self.keep_belief))
        self._set("seed", int(self.seed))

    def symbol_dim(self, dim: int | None = None) -> int:
        if self.symbol in ("posterior", "onehot"):
            return self.max_situations
        if self.symbol == "logmgf":
            return 1
        n = len(self.select) if self.select is not None else dim
        if n is None or self.n_inputs is None:
            raise ValueError("the 'bias' symbol's size needs select= (or dim=) and n_inputs=")
        return int(n) - self.n_inputs
