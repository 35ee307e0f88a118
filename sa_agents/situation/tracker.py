"""The per-step situation logic, written once: featurizer + identifier + previous state.

Every consumer of the situation (the observation wrapper, the vector-env wrapper, SA-PETS,
the dataset annotator) feeds transitions through a :class:`SituationTracker`, so they all
build the same vector ``x_t = f(s_{t-1}, a_{t-1}, s_t)`` from the same previous state and the
same action (as the env applied it: finite values clipped to the action box), and all
report the same result, including before any situation exists.

The tracker's :attr:`~SituationTracker.current` result is the situation the agent has *now*:
after :meth:`~SituationTracker.reset` the "no situation yet" result (id -1, zero symbol, the
same keys as a step's), after :meth:`~SituationTracker.step` the identifier's answer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from sa_agents.situation.base import SituationStep, no_situation
from sa_agents.situation.features import TransitionFeaturizer
from sa_agents.situation.regressor_features import RegressorFeaturizer
from sa_agents.situation.validation import as_vector
from sa_envs.core.control import checked_action

Featurizer = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


class Identifier(Protocol):
    """What a tracker needs of an identifier (every
    :class:`~sa_agents.situation.base.Identifier` has it, and so has a shared run state)."""

    dim: int

    @property
    def symbol_dim(self) -> int: ...

    def step(self, x: np.ndarray) -> SituationStep: ...

    def end_run(self) -> int | None: ...

    def symbol_of(self, situation_id: int) -> np.ndarray: ...


def action_vector(action: Any, space: gym.Space | None) -> np.ndarray:
    """The action as the env applied it: clipped to a ``Box`` (``ValueError`` on a wrong
    shape or NaN, as the env would raise), as float64; a discrete action as a 1-vector."""
    if isinstance(space, gym.spaces.Box):
        return checked_action(action, space)
    return np.asarray(action, dtype=np.float64).reshape(-1)


_clip = np.core.umath.clip if hasattr(np, "core") and hasattr(np.core, "umath") else np.clip


class _BoxAction:
    """:func:`action_vector` for one ``Box`` with its bounds flattened once: the same checks
    (shape, finite) and the same clipped float64 vector, without the per-step set-up."""

    def __init__(self, space: gym.spaces.Box):
        self.space = space
        self.n = int(np.prod(space.shape))
        self.low = np.asarray(space.low).reshape(-1)
        self.high = np.asarray(space.high).reshape(-1)

    def __call__(self, action: Any) -> np.ndarray:
        if not np.ndim(action):
            return checked_action(action, self.space)  # raises the env's error
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape[0] != self.n or not np.isfinite(a).all():
            return checked_action(action, self.space)  # raises the env's error
        return _clip(a, self.low, self.high)  # what np.clip computes, without its wrapper


class SituationTracker:
    """Turns a stream of ``(action, state)`` into situations, one transition at a time.

    Args:
        featurizer: ``(s_prev, a, s) -> x``: a :class:`~sa_agents.situation.TransitionFeaturizer`
            or any function.
        identifier: the identifier the vectors go to; or none, and ``config``: an
            :class:`~sa_agents.situation.config.IdentifierConfig` that builds one for
            vectors of length ``dim`` (default ``featurizer.dim``; a plain function without
            one gets its identifier at the first step, sized from the first vector).
        action_space: actions are recorded as the env applied them (clipped to this ``Box``).
        dim: the vector length, for a featurizer without a ``.dim``.
        training, metadata: a new identifier's mode and metadata.
    """

    def __init__(
        self,
        featurizer: Featurizer,
        identifier: Identifier | None = None,
        *,
        config: Any = None,
        action_space: gym.Space | None = None,
        dim: int | None = None,
        training: bool = True,
        metadata: dict | None = None,
    ):
        if not callable(featurizer):
            raise TypeError(f"featurizer must be callable (s_prev, a, s) -> x, got {featurizer!r}")
        self.featurizer = featurizer  # (the setter picks the fast path for a TransitionFeaturizer)
        self.action_space = action_space
        feat_dim = getattr(featurizer, "dim", None)
        if dim is not None and (isinstance(dim, bool) or int(dim) < 1):
            raise ValueError(f"dim must be a positive integer, got {dim!r}")
        if dim is not None and feat_dim is not None and int(dim) != int(feat_dim):
            raise ValueError(f"dim={dim} but the featurizer builds {feat_dim}-D vectors")
        self._dim = int(dim) if dim is not None else feat_dim
        self._identifier: Identifier | None = None
        self._new: tuple[Any, bool, dict | None] | None = None  # built at the first step
        if (identifier is None) == (config is None):
            raise TypeError("give a tracker an identifier or a config to build one, not both")
        if identifier is not None:
            self.identifier = identifier
        elif self._dim is not None:
            self.identifier = config.build(int(self._dim), training=training, metadata=metadata)
        else:
            self._symbol_dim = config.symbol_dim()
            self._new = (config, training, metadata)
        self._prev: np.ndarray | None = None
        self._box = _BoxAction(action_space) if isinstance(action_space, gym.spaces.Box) else None
        self.current: SituationStep = no_situation(self._none_symbol())

    # ----------------------------------------------------------------- featurizer
    @property
    def featurizer(self) -> Featurizer:
        """``(s_prev, a, s) -> x``; assigning another one (e.g. a recording wrapper) is fine."""
        return self._featurizer

    @featurizer.setter
    def featurizer(self, featurizer: Featurizer) -> None:
        self._featurizer = featurizer
        #: the project's featurizers compute each state's features once (a step's f(s) is
        #: the next step's f(s_prev)); any other featurizer is called as it is
        self._fast = type(featurizer) in (TransitionFeaturizer, RegressorFeaturizer)
        self._prev_features: np.ndarray | None = None

    # ----------------------------------------------------------------- identifier
    @property
    def identifier(self) -> Identifier | None:
        """The identifier (``None`` until the first step for a featurizer of unknown size)."""
        return self._identifier

    @identifier.setter
    def identifier(self, identifier: Identifier) -> None:
        """Swap in another identifier (e.g. a saved library) of the same sizes."""
        dim = int(identifier.dim)
        if self._dim is not None and dim != int(self._dim):
            raise ValueError(f"identifier takes {dim}-D vectors, the featurizer builds {self._dim}")
        if self._identifier is not None and identifier.symbol_dim != self.symbol_dim:
            raise ValueError(
                f"identifier has {identifier.symbol_dim}-D symbols, this tracker "
                f"{self.symbol_dim}-D (observation spaces are built on it)"
            )
        self._identifier, self._dim = identifier, dim
        self._symbol_dim = int(identifier.symbol_dim)

    @property
    def dim(self) -> int | None:
        """Length of the situation vectors (``None`` until known)."""
        return self._dim

    @property
    def symbol_dim(self) -> int:
        return self._symbol_dim

    def _none_symbol(self) -> np.ndarray:
        if self._identifier is None:
            return np.zeros(self._symbol_dim)
        return np.asarray(self._identifier.symbol_of(-1), dtype=np.float64)

    def no_situation(self, created: int | None = None) -> SituationStep:
        """The "no situation yet" result of this tracker's identifier (its own, with a
        fixed-length posterior, where it has one)."""
        reset_step = getattr(self._identifier, "reset_step", None)
        if reset_step is not None:
            return reset_step(created)
        return no_situation(self._none_symbol(), created)

    # ---------------------------------------------------------------- the stream
    @property
    def prev_state(self) -> np.ndarray | None:
        """The state the next transition starts from (``None`` before :meth:`reset`)."""
        return self._prev

    def reset(self, state: np.ndarray | None = None) -> SituationStep:
        """Episode start: close the identifier's run (it may become a situation) and start
        from ``state`` (the reset state; ``None`` if every step will pass ``prev_state``)."""
        created = self._identifier.end_run() if self._identifier is not None else None
        self._prev = None if state is None else np.array(state, dtype=np.float64)
        self._prev_features = None
        self.current = self.no_situation(created)
        return self.current

    def step(
        self, action: Any, state: np.ndarray, prev_state: np.ndarray | None = None
    ) -> SituationStep:
        """One transition: ``action`` taken from the previous state (``prev_state``, default
        the last state this tracker saw) led to ``state``. Returns (and keeps as
        :attr:`current`) the identifier's result."""
        s_prev = self._prev if prev_state is None else np.asarray(prev_state, dtype=np.float64)
        if s_prev is None:
            raise RuntimeError("call reset(state) before step(), or pass prev_state")
        s = np.array(state, dtype=np.float64)
        a = self._box(action) if self._box is not None else action_vector(action, self.action_space)
        if self._fast:  # the same vector as featurizer(s_prev, a, s), each state featurized once
            f = self.featurizer
            f_prev = self._prev_features if prev_state is None else None
            if f_prev is None:
                f_prev = f.state_features(s_prev)
            if s.shape != (f.layout.size,) or not np.isfinite(s).all():
                f.layout.check(s)  # raises the layout's error
            if self._box is None:
                a = as_vector(a, "action", f.action_dim)
            elif a.shape != (f.action_dim,):
                raise ValueError(f"action must have length {f.action_dim}, got {a.shape[0]}")
            f_s = f._features(s)  # s: checked just above
            x = f.assemble_transition(f_prev, a, f_s, s_prev, s)
        else:
            x, f_s = self.featurizer(s_prev, a, s), None
        if self._identifier is None:
            self._build_identifier(x)
        assert self._identifier is not None
        self.current = self._identifier.step(x)
        self._prev, self._prev_features = s, f_s
        return self.current

    def _build_identifier(self, x: np.ndarray) -> None:
        """First vector of a featurizer of unknown size: now the identifier can be built."""
        x = np.asarray(x)
        if x.ndim != 1 or x.size < 1:
            raise ValueError(f"the featurizer must return a 1-D vector, got shape {x.shape}")
        cfg, training, metadata = self._new
        ident = cfg.build(x.size, training=training, metadata=metadata)
        if ident.symbol_dim != self._symbol_dim:  # pragma: no cover (symbol_dim()'s promise)
            raise RuntimeError("symbol size changed when the identifier was built")
        self.identifier = ident

    def restore(self, situation_id: int, symbol: np.ndarray) -> None:
        """Set the current situation (an agent loaded from a file resumes with its own)."""
        self.current = replace(
            self.no_situation(), id=int(situation_id), symbol=np.array(symbol, dtype=np.float64)
        )
