"""The ``reset(options=...)`` check every env shares.

Gymnasium passes ``options`` through untouched, so a string or a list would reach the env's
own lookups and fail there with a message about dict updates; a misspelt key would be
silently ignored. Every env therefore takes its options through :func:`checked_options`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


def checked_options(options: object, accepted: frozenset[str]) -> dict[str, Any]:
    """``options`` as a new dict (``None``: empty); ``ValueError`` naming what was given
    when it is not a mapping or has a key outside ``accepted``."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        shown = repr(options)
        shown = shown if len(shown) <= 80 else shown[:77] + "..."
        raise ValueError(
            f"reset options must be a dict (or None), got {type(options).__name__} {shown}"
        )
    unknown = sorted(map(repr, set(options) - accepted))
    if unknown:
        raise ValueError(
            f"unknown reset option(s) [{', '.join(unknown)}]; accepted: {sorted(accepted)}"
        )
    return dict(options)
