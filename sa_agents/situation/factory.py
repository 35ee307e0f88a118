"""Build or load either identifier from settings: the paper's or the dynamics filter.

Platform presets are plain settings dictionaries; the key ``"kind"`` names the class:
``"paper"`` (default, :class:`~.identifier.SituationIdentifier`, the paper's Algorithm 2 and
its variants) or ``"filter"`` (:class:`~.dynamics_identifier.DynamicsIdentifier`, dynamics
models + sticky-HMM filter). Files say which one they hold, so :func:`load_identifier`
needs no hint.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sa_agents.situation.dynamics_identifier import FORMAT as FILTER_FORMAT
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.identifier import FORMAT as PAPER_FORMAT
from sa_agents.situation.identifier import SituationIdentifier
from sa_agents.situation.symbol import SymbolEncoder
from sa_agents.util import npz_format

KINDS = ("paper", "filter")


def _kind(settings: dict[str, Any]) -> str:
    kind = settings.pop("kind", "paper")
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return kind


def make_identifier(dim: int, **settings: Any) -> SituationIdentifier | DynamicsIdentifier:
    """A new identifier for ``dim``-D situation vectors (``kind=`` picks the class)."""
    settings = dict(settings)
    if _kind(settings) == "filter":
        return DynamicsIdentifier(dim, **settings)
    return SituationIdentifier(dim, **settings)


def load_identifier(
    path: str | Path, training: bool = False, **expected: Any
) -> SituationIdentifier | DynamicsIdentifier:
    """Load a saved identifier of either kind (frozen by default; ``expected`` metadata such
    as ``platform=`` is checked)."""
    fmt = npz_format(path, "situation identifier")
    if fmt == FILTER_FORMAT:
        return DynamicsIdentifier.load(path, training=training, **expected)
    if fmt == PAPER_FORMAT:
        return SituationIdentifier.load(path, training=training, **expected)
    raise ValueError(
        f"{path} holds {fmt!r}, expected a situation identifier "
        f"({PAPER_FORMAT!r} or {FILTER_FORMAT!r})"
    )


def symbol_dim_of(settings: dict[str, Any]) -> int:
    """The symbol length an identifier built with these settings will have, before the
    vector length is known (``ValueError`` where it depends on it)."""
    settings = dict(settings)
    if _kind(settings) == "filter":
        symbol = settings.get("symbol", "posterior")
        if symbol in ("posterior", "onehot"):
            return int(settings.get("max_situations", 8))
        if symbol == "logmgf":
            return 1
        sel, ni = settings.get("select"), settings.get("n_inputs")
        if sel is None or ni is None:
            raise ValueError("the 'bias' symbol's size needs select= and n_inputs=")
        return len(sel) - int(ni)
    encoding = settings.get("symbol", "logmgf")
    if encoding == "mean":
        raise ValueError(
            "the 'mean' symbol is as long as the situation vector: pass dim= (or a featurizer "
            "with a .dim attribute)"
        )
    return SymbolEncoder(1, encoding, **(settings.get("symbol_kwargs") or {})).dim
