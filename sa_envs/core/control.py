"""Action checking and goal geometry that every platform shares.

Every env treats actions the same way: the wrong shape or a non-finite entry is an error
(silently clipping NaN would hide a broken agent), while finite values outside the box are
clipped to it (documented behaviour of all ``sa_envs`` envs).
"""

from __future__ import annotations

import numbers

import numpy as np
from gymnasium import spaces


def checked_action(action: object, space: spaces.Box, names: str = "") -> np.ndarray:
    """``action`` as float64 clipped to ``space``; ValueError on a wrong shape (naming the
    shape given), a value that is not numbers (naming it: ``None``, a string) or NaN/inf."""
    what = f" {names}" if names else ""
    want = f"action must have shape {space.shape}{what}"
    try:  # a ragged list or non-numbers fail here
        ndim = np.ndim(action)
        a = np.asarray(action, dtype=np.float64).reshape(-1) if ndim else None
    except (TypeError, ValueError):
        raise ValueError(f"{want}, got {_shown(action)}") from None
    number = isinstance(action, (numbers.Number, np.generic))
    if isinstance(action, (str, bytes)) or (ndim == 0 and not number):
        raise ValueError(f"{want}, got {_shown(action)}")
    if a is None or a.shape != (int(np.prod(space.shape)),):
        raise ValueError(f"{want}, got {np.shape(action)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite (no NaN or inf), got {a.tolist()}")
    return np.clip(a, space.low.reshape(-1), space.high.reshape(-1))


def _shown(value: object) -> str:
    """``value`` for an error message: its type and a short repr."""
    if value is None:
        return "None"
    r = repr(value)
    return f"{type(value).__name__} {r if len(r) <= 80 else r[:77] + '...'}"


def yaw_frame_offset(state: np.ndarray, target_xy: np.ndarray, dz: float) -> np.ndarray:
    """Target relative to a robot with state ``[x, y, z, roll, pitch, yaw, ...]``, in the
    yaw-aligned frame: ``[forward, left, dz]`` (metres)."""
    dx, dy = float(target_xy[0]) - state[0], float(target_xy[1]) - state[1]
    c, s = np.cos(state[5]), np.sin(state[5])
    return np.array([c * dx + s * dy, -s * dx + c * dy, dz])
