"""The contract every ``sa_envs`` env keeps, and a checker for your own env.

Beyond Gymnasium's API, an env here promises:

- ``env.unwrapped.platform``: a :class:`~sa_envs.core.platform.Platform` whose
  ``state_layout`` describes ``info["state"]`` and whose ``action_names`` match the action
  space;
- in the ``info`` of ``reset`` and of every ``step`` (:data:`INFO_KEYS`): ``state`` (float64,
  finite, the layout's size), ``latent`` (int, the hidden condition that governed the step
  just taken; after ``reset``, the one active for the first step) and ``latent_name``,
  ``success`` (bool: task completed), ``targets_reached`` (int: goals / waypoints / gates
  reached this episode) and ``crashed`` (bool: the robot failed: flipped, capsized,
  collided);
- every ``info`` key keeps one type (and, for an array, one dtype and shape) on every reset
  and step: vector envs stack each key into an array typed by its first value, so a key
  that is ``None`` on some steps and a number on others breaks them (use -1 or NaN);
- the hidden condition is never in the observation.

:func:`check_env` runs an env through reset and a few steps and raises ``AssertionError``
naming the first broken promise; use it next to Gymnasium's ``check_env``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sa_envs.core.platform import Platform

#: Keys in every ``info`` (reset and step), with the type each must have.
INFO_KEYS: dict[str, type | tuple[type, ...]] = {
    "state": np.ndarray,
    "latent": (int, np.integer),
    "latent_name": str,
    "success": (bool, np.bool_),
    "targets_reached": (int, np.integer),
    "crashed": (bool, np.bool_),
}


def _check_info(info: dict, platform: Platform, where: str) -> None:
    for key, kind in INFO_KEYS.items():
        assert key in info, f"{where}: info lacks {key!r} (the contract needs {list(INFO_KEYS)})"
        assert isinstance(info[key], kind), (
            f"{where}: info[{key!r}] is {type(info[key]).__name__}, expected {kind}"
        )
    s = info["state"]
    size = platform.state_layout.size
    assert s.dtype == np.float64 and s.shape == (size,), (
        f"{where}: info['state'] must be float64 of shape ({size},), got {s.dtype} {s.shape}"
    )
    assert np.all(np.isfinite(s)), f"{where}: info['state'] has non-finite entries"
    assert info["targets_reached"] >= 0, f"{where}: targets_reached < 0"


def info_signature(info: dict, prefix: str = "") -> dict[str, tuple]:
    """Each key of ``info`` (nested dicts as ``"outer.inner"``) with its type, and for an
    array its dtype and shape: what must stay the same for a vector env to stack it."""
    out: dict[str, tuple] = {}
    for key, value in info.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(info_signature(value, f"{name}."))
        elif isinstance(value, np.ndarray):
            out[name] = (np.ndarray, value.dtype, value.shape)
        else:
            out[name] = (type(value),)
    return out


class _InfoTypes:
    """The signature each info key had when first seen; later infos must repeat it."""

    def __init__(self) -> None:
        self.first: dict[str, tuple[tuple, str]] = {}

    def check(self, info: dict, where: str) -> None:
        for key, sig in info_signature(info).items():
            seen, at = self.first.setdefault(key, (sig, where))
            assert sig == seen, (
                f"{where}: info[{key!r}] is {_describe(sig)}, at {at} it was {_describe(seen)} "
                "(a key keeps one type and shape: use -1 or NaN, not None, for a missing value)"
            )


def _describe(sig: tuple) -> str:
    if sig[0] is np.ndarray:
        return f"ndarray {sig[1]} {sig[2]}"
    return sig[0].__name__


def check_env(env: Any, steps: int = 20, seed: int = 0) -> None:
    """Check the ``sa_envs`` contract (module docstring) on ``env`` (plain or wrapped).

    Resets with ``seed``, takes ``steps`` seeded random actions (resetting on termination),
    and checks the platform descriptor and every ``info`` (its keys, and that each keeps
    one type and shape throughout). ``AssertionError`` on a breach.
    """
    u = env.unwrapped
    platform = getattr(u, "platform", None)
    assert isinstance(platform, Platform), (
        f"{type(u).__name__} has no platform descriptor: set env.platform to a "
        "sa_envs.core.platform.Platform"
    )
    layout = getattr(u, "state_layout", platform.state_layout)
    assert layout == platform.state_layout, "env.state_layout differs from its platform's"
    shape = env.action_space.shape
    assert shape is not None and int(np.prod(shape)) == platform.action_dim, (
        f"action space {env.action_space} does not match the platform's actions "
        f"{platform.action_names}"
    )
    types = _InfoTypes()
    _, info = env.reset(seed=seed)
    _check_info(info, platform, "reset")
    types.check(info, "reset")
    env.action_space.seed(seed)
    for t in range(steps):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        _check_info(info, platform, f"step {t + 1}")
        types.check(info, f"step {t + 1}")
        if terminated or truncated:
            _, info = env.reset(seed=seed + t + 1)
            _check_info(info, platform, f"reset after step {t + 1}")
            types.check(info, f"reset after step {t + 1}")
