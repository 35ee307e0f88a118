"""Input checks shared by the situation core."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def as_vector(x: object, name: str, dim: int | None = None) -> np.ndarray:
    """``x`` as a finite float64 vector, of length ``dim`` when given."""
    v = np.asarray(x, dtype=np.float64)
    if v.ndim != 1:
        raise ValueError(f"{name} must be a 1-D vector, got shape {v.shape}")
    if dim is not None and v.shape[0] != dim:
        raise ValueError(f"{name} must have length {dim}, got {v.shape[0]}")
    if not np.isfinite(v).all():
        raise ValueError(f"{name} has non-finite entries (NaN or inf)")
    return v


def as_matrix(x: object, cols: int | None, name: str) -> np.ndarray:
    """``x`` as a finite float64 2-D array with ``cols`` columns when given."""
    m = np.asarray(x, dtype=np.float64)
    if m.ndim != 2:
        raise ValueError(f"{name} must be 2-D, got shape {m.shape}")
    if cols is not None and m.shape[1] != cols:
        raise ValueError(f"{name} must have {cols} columns, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{name} has non-finite entries (NaN or inf)")
    return m


def number(name: str, v: Any, low: float | None = None, low_open: bool = True) -> float:
    """``v`` as a finite float (> ``low``, or >= with ``low_open=False``), else ValueError."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {v!r}")
    f = float(v)
    bad = not math.isfinite(f) or (low is not None and (f <= low if low_open else f < low))
    if bad:
        bound = "" if low is None else f" {'>' if low_open else '>='} {low}"
        raise ValueError(f"{name} must be finite{bound}, got {v!r}")
    return f


def integer(name: str, v: Any, minimum: int = 1) -> int:
    """``v`` as an int >= ``minimum`` (an integral float is fine, a bool is not)."""
    if (
        isinstance(v, bool)
        or not isinstance(v, (int, float, np.integer, np.floating))
        or not float(v).is_integer()
        or int(v) < minimum
    ):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    return int(v)


def check_positive_finite(value: float, name: str) -> None:
    """``ValueError`` naming ``name`` unless ``value`` is a finite number above 0 (NaN and
    inf fail: ``nan <= 0`` is False, so a plain sign test lets them through)."""
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value}")


def check_state_kind(meta: dict, kind: str) -> None:
    """``ValueError`` unless a saved prior's state names ``kind`` (files written before the
    tag existed have none and hold the only kind there was then)."""
    saved = meta.get("kind", kind)
    if saved != kind:
        raise ValueError(f"the saved prior is a {saved!r}, not a {kind!r}")


def saved_dim_and_metadata(header: dict) -> tuple[int, dict]:
    """A saved identifier header's ``dim`` (an int: a float or bool is a corrupt file, not a
    truncation) and ``metadata`` (a mapping, ``{}`` when absent); ``KeyError`` without
    ``dim``, ``ValueError`` naming the bad field."""
    dim, metadata = header["dim"], header.get("metadata") or {}
    if isinstance(dim, bool) or not isinstance(dim, int):
        raise ValueError(f"dim must be an integer, got {dim!r}")
    if not isinstance(metadata, dict):
        raise ValueError(f"metadata must be a mapping, got {metadata!r}")
    return dim, dict(metadata)


def _plain(value: object) -> object:
    """A tuple, list or array as a list (a saved file gives back arrays or lists for the
    caller's tuples), anything else as it is: a scalar never equals a sequence."""
    if isinstance(value, (tuple, list, np.ndarray)):
        return np.asarray(value).tolist()
    return value


def check_metadata(saved: dict, expected: dict) -> None:
    """Compare saved metadata with the caller's; ``ValueError`` naming the first mismatch."""
    for key, want in expected.items():
        if want is None or key not in saved:
            continue
        want, have = _plain(want), _plain(saved[key])
        if have != want:
            raise ValueError(
                f"the saved library was learned with {key}={have!r}, this env has {want!r}: "
                "a library does not transfer across platforms"
            )
