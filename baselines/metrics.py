"""The paper's navigation metrics, as pure numpy functions on recorded trajectories.

All metrics take samples at a fixed control period ``dt`` [s] and use finite differences;
angles are unwrapped along time first, so a yaw that crosses +-pi is a smooth rotation, not a
2 pi spike. Every function validates its input (shape, finite values, ``dt > 0``) and raises
``ValueError`` otherwise.

- ``success_rate(s) = (1/N) sum_i s_i``, s_i in {0, 1}.
- ``position_jerk(p, dt) = 1/(T-3) sum_t || Delta^3 p_t || / dt^3``  [m/s^3].
- ``orientation_vibration(q, dt) = 1/(T-1) sum_t || Delta u_t || / dt``  [rad/s], with
  ``u = unwrap(q)``, q = (roll, pitch, yaw): mean norm of the Euler-angle rate (the paper's
  "orientation vibration [rad/s]").
- ``orientation_jerk(q, dt) = 1/(T-3) sum_t || Delta^3 u_t || / dt^3``  [rad/s^3].
- ``control_inconsistency(P, R) = 1/(T k) sum_{t,j} e_tj^2``, ``e = P - R`` with angle columns
  wrapped to [-pi, pi): mean squared error between the poses a model predicted for the
  executed commands and the poses actually reached.
- ``path_length(p) = sum_t || p_{t+1} - p_t ||``  [m].
- ``trajectory_metrics(states, dt, success)``: the above on a [T, 12] state log.

``Delta`` is the forward difference ``Delta x_t = x_{t+1} - x_t`` and ``Delta^3`` its third
power (``np.diff(x, n=3)``); on a cubic ``p = c t^3`` sampled exactly, ``Delta^3 p / dt^3 = 6c``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from sa_envs.core.state import GROUND_STATE_LAYOUT, StateLayout

__all__ = [
    "success_rate",
    "position_jerk",
    "orientation_vibration",
    "orientation_jerk",
    "control_inconsistency",
    "path_length",
    "trajectory_metrics",
]


def _check_dt(dt: float) -> float:
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt must be a positive number, got {dt!r}") from None
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"dt must be a positive finite number, got {dt!r}")
    return value


def _check_series(x: object, name: str, cols: int | None, min_rows: int) -> np.ndarray:
    """``x`` as a finite float64 [T, cols] array with at least ``min_rows`` rows."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or (cols is not None and a.shape[1] != cols) or a.shape[1] == 0:
        want = f"[T, {cols}]" if cols is not None else "[T, k]"
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if a.shape[0] < min_rows:
        raise ValueError(f"{name} needs at least {min_rows} samples, got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has non-finite entries (NaN or inf)")
    return a


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Map angles to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def success_rate(successes: Iterable[bool] | np.ndarray) -> float:
    """Fraction of successful episodes: ``(1/N) sum_i s_i``; each s_i must be 0/1 or bool."""
    s = np.asarray(list(successes) if not isinstance(successes, np.ndarray) else successes)
    if s.ndim != 1 or s.size == 0:
        raise ValueError(f"successes must be a non-empty 1-D sequence, got shape {s.shape}")
    s = s.astype(np.float64)
    if not np.all(np.isfinite(s)) or not np.all((s == 0) | (s == 1)):
        raise ValueError("successes must be booleans or 0/1")
    return float(s.mean())


def position_jerk(positions: np.ndarray, dt: float) -> float:
    """Mean jerk magnitude ``1/(T-3) sum_t ||Delta^3 p_t|| / dt^3`` [m/s^3]; needs T >= 4.

    Smoothness of the driven path: jerky commands (bang-bang, switching policies) score high.
    """
    p = _check_series(positions, "positions", 3, 4)
    h = _check_dt(dt)
    jerk = np.diff(p, n=3, axis=0) / h**3
    return float(np.linalg.norm(jerk, axis=1).mean())


def orientation_vibration(orientations: np.ndarray, dt: float) -> float:
    """Mean Euler-angle rate ``1/(T-1) sum_t ||Delta u_t|| / dt`` [rad/s], u = unwrap(q).

    q = (roll, pitch, yaw). The paper's "orientation vibration [rad/s]". Unwrapping along time
    first keeps a yaw crossing +-pi from counting as a 2 pi jump (assumes |rate| * dt < pi).
    """
    q = _check_series(orientations, "orientations", 3, 2)
    h = _check_dt(dt)
    rate = np.diff(np.unwrap(q, axis=0), axis=0) / h
    return float(np.linalg.norm(rate, axis=1).mean())


def orientation_jerk(orientations: np.ndarray, dt: float) -> float:
    """Mean angular jerk ``1/(T-3) sum_t ||Delta^3 u_t|| / dt^3`` [rad/s^3], u = unwrap(q); T >= 4.

    Separates steady turning (zero) from shaking (high), which the rate alone cannot.
    """
    q = _check_series(orientations, "orientations", 3, 4)
    h = _check_dt(dt)
    jerk = np.diff(np.unwrap(q, axis=0), n=3, axis=0) / h**3
    return float(np.linalg.norm(jerk, axis=1).mean())


def control_inconsistency(
    predicted_poses: np.ndarray,
    reached_poses: np.ndarray,
    angle_columns: Sequence[int] = (),
) -> float:
    """MSE ``1/(T k) sum_{t,j} e_tj^2`` between predicted and reached poses, e = P - R.

    Row t of ``predicted_poses`` is the pose the model predicted for the command executed at
    t; row t of ``reached_poses`` is the pose the robot reached. Errors in ``angle_columns``
    are wrapped to [-pi, pi) so predicting 3.1 rad for a reached -3.1 rad costs 0.08, not 6.2.
    The unit is that of the squared columns (m^2 for positions, rad^2 for angles).
    """
    p = _check_series(predicted_poses, "predicted_poses", None, 1)
    r = _check_series(reached_poses, "reached_poses", None, 1)
    if p.shape != r.shape:
        raise ValueError(f"predicted {p.shape} and reached {r.shape} poses differ in shape")
    cols = [int(c) for c in angle_columns]
    if len(set(cols)) != len(cols) or any(not 0 <= c < p.shape[1] for c in cols):
        raise ValueError(f"angle_columns {tuple(angle_columns)} invalid for {p.shape[1]} columns")
    err = p - r
    if cols:
        err[:, cols] = _wrap(err[:, cols])
    return float(np.mean(err**2))


def path_length(positions: np.ndarray) -> float:
    """Length of the polyline ``sum_t ||p_{t+1} - p_t||`` [m] (0 for a single sample)."""
    p = _check_series(positions, "positions", 3, 1)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def trajectory_metrics(
    states: np.ndarray,
    dt: float,
    success: bool,
    layout: StateLayout = GROUND_STATE_LAYOUT,
) -> dict[str, float | int | bool]:
    """Per-episode metrics from the [T, 12] log of ``info["state"]`` (one row per step).

    ``layout`` says where position and (roll, pitch, yaw) sit: GROUND_STATE_LAYOUT for the
    UGV and the boat, ``QUADX_STATE_LAYOUT`` for the quadrotor (PyFlyt's order). Episodes too
    short for a metric (jerk needs 4 samples, the rate 2) get NaN for it instead of raising,
    so a harness can average with ``np.nanmean`` over episodes that ended early.
    Returns position_jerk, orientation_vibration, orientation_jerk, path_length, steps,
    success.
    """
    s = _check_series(states, "states", layout.size, 1)
    h = _check_dt(dt)
    if len(layout.position) != 3 or len(layout.angles) != 3:
        raise ValueError("layout must name 3 position and 3 angle entries")
    pos = s[:, list(layout.position)]
    ang = s[:, list(layout.angles)]
    n = s.shape[0]
    nan = float("nan")
    return {
        "position_jerk": position_jerk(pos, h) if n >= 4 else nan,
        "orientation_vibration": orientation_vibration(ang, h) if n >= 2 else nan,
        "orientation_jerk": orientation_jerk(ang, h) if n >= 4 else nan,
        "path_length": path_length(pos),
        "steps": int(n),
        "success": bool(success),
    }
