"""The identifier contract: what the tracker, the wrappers and SA-PETS use of an identifier.

An identifier turns a stream of situation vectors into situations: :meth:`Identifier.step`
per transition, :meth:`Identifier.end_run` at an episode end, a training mode that grows
its library and a frozen one that only identifies, a fixed symbol length, and a file it
saves to and loads from. A new kind subclasses :class:`Identifier`, takes its typed
:class:`~sa_agents.situation.config.IdentifierConfig`, and is registered in
:mod:`sa_agents.situation.registry` (docs/identifiers.md walks through one).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from sa_agents.situation.validation import check_metadata


@dataclass(frozen=True)
class SituationStep:
    """The identifier's answer for one situation vector (``id = -1``: no situation yet)."""

    id: int
    symbol: np.ndarray
    distance: float
    changepoint: bool
    changepoint_at: int | None
    run_length: int
    created: int | None
    #: the filter's belief over situations (the dynamics identifier; empty otherwise)
    posterior: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: posterior probability of ``id`` (0 where there is none)
    probability: float = 0.0

    def as_info(self) -> dict:
        return {
            "id": self.id,
            "symbol": self.symbol.copy(),
            "distance": self.distance,
            "changepoint": self.changepoint,
            "changepoint_at": self.changepoint_at,
            "run_length": self.run_length,
            "created": self.created,
            "posterior": np.array(self.posterior, dtype=np.float64),
            "probability": self.probability,
        }


def no_situation(symbol: np.ndarray, created: int | None = None) -> SituationStep:
    """The result before any situation exists: id -1, ``symbol`` (zeros), no run yet."""
    return SituationStep(
        id=-1,
        symbol=np.array(symbol, dtype=np.float64),
        distance=float("inf"),
        changepoint=False,
        changepoint_at=None,
        run_length=0,
        created=created,
    )


class Identifier(ABC):
    """Base class of every identifier kind.

    Attributes every kind has: ``dim`` (vector length), ``config`` (its typed settings),
    ``metadata`` (what the vectors are: platform, featurizer size, state layout; saved and
    checked on load) and ``training`` (True: the library grows). ``FORMAT`` names its file
    format (the registry dispatches :func:`~sa_agents.situation.registry.load_identifier`
    on it).
    """

    FORMAT: ClassVar[str] = ""

    dim: int
    config: Any  # the kind's IdentifierConfig
    metadata: dict
    training: bool

    @property
    @abstractmethod
    def symbol_dim(self) -> int:
        """Length of every symbol it returns (fixed at construction)."""

    @property
    @abstractmethod
    def n_situations(self) -> int:
        """Situations the library holds now."""

    @property
    def can_save(self) -> bool:
        """Whether :meth:`save` has a library to write (False while it is still warming up)."""
        return True

    @property
    def library_version(self) -> int:
        """Changes whenever existing situations are renumbered or refitted (a model trained
        on their symbols then needs refitting); 0 for a library that only grows."""
        return 0

    @abstractmethod
    def step(self, x: np.ndarray) -> SituationStep:
        """Feed one situation vector (length ``dim``); the situation now."""

    @abstractmethod
    def end_run(self) -> int | None:
        """An episode ended: close the current run; the id of a situation it created."""

    @abstractmethod
    def symbol_of(self, situation_id: int) -> np.ndarray:
        """The symbol of a library situation (-1: none, all zeros)."""

    @abstractmethod
    def set_training(self, training: bool) -> None:
        """True grows the library; False freezes it (test phase)."""

    @abstractmethod
    def save(self, path: str | Path) -> Path:
        """Write the library and settings to a versioned file, atomically."""

    @classmethod
    @abstractmethod
    def load(cls, path: str | Path, training: bool = False, **expected: Any) -> Identifier:
        """Read a saved identifier (frozen by default); ``expected`` metadata is checked."""

    def reset_step(self, created: int | None = None) -> SituationStep:
        """The answer before an episode's first transition (same keys as a step's)."""
        return no_situation(self.symbol_of(-1), created)

    def fork(self) -> Identifier:
        """A run state for another stream (a vector env's sub-env) that shares this
        identifier's library, so an id means the same situation in every stream."""
        raise NotImplementedError(f"{type(self).__name__} cannot share its library (no fork)")

    @property
    def can_fork(self) -> bool:
        return type(self).fork is not Identifier.fork

    def check_compatible(self, **expected: Any) -> None:
        """``ValueError`` when the saved ``metadata`` (e.g. ``platform``, ``featurizer_dim``,
        ``state_layout``) differs from the caller's; keys missing on either side are skipped."""
        check_metadata(self.metadata, expected)
