"""Whether pybullet's GUI can open, decided once for every env.

pybullet's GUI on Linux without an X or Wayland display does not raise: it kills Python
without a traceback or hangs. So every env asks :func:`gui_for` before connecting in GUI
mode, and ``render_mode="human"`` without a display runs headless with a warning instead
(which also lets gymnasium's ``check_env``, which makes a ``"human"`` env, run anywhere).
"""

from __future__ import annotations

import os
import sys
import warnings


def has_display() -> bool:
    """False on Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY``; True elsewhere."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def gui_for(render_mode: str | None, env_name: str = "this env") -> bool:
    """Whether to open pybullet's GUI: only for ``"human"`` with a display.

    ``"human"`` without a display warns and returns False (the env runs headless; its
    ``render()`` then returns ``None``, as human rendering does).
    """
    if render_mode != "human":
        return False
    if has_display():
        return True
    warnings.warn(
        f"{env_name}: render_mode='human' needs a display (DISPLAY or WAYLAND_DISPLAY); "
        "none found, running headless. Use render_mode='rgb_array' for frames.",
        RuntimeWarning,
        stacklevel=3,
    )
    return False
