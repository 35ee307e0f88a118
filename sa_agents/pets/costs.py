"""Task costs for the planner: ``(states [B, H+1, S], actions [B, H, a]) -> cost [B]``.

``states[:, 0]`` is the current state (the same for every candidate, so it is not scored);
the cost sums over the predicted states ``1..H``.

- :class:`GoalCost` (ground robot, boat): the paper's
  ``sum_h ||p_h - p_goal|| + rho B(p_h)`` with the log barrier ``B = -log d`` to the nearest
  obstacle surface, plus a failure penalty (flip, collision) that stays on once incurred.
- :class:`GatesCost` (quadrotor): PyFlyt's gates task, as a distance along the remaining gate
  sequence, plus a crash penalty.
- :func:`task_cost` builds the right one from a live env's platform descriptor and its last
  ``info``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from sa_envs.core.platform import GatesTarget, GoalTarget, platform_of
from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT, StateLayout


def _sticky(fail: torch.Tensor) -> torch.Tensor:
    """``fail [B, H]`` (bool) -> float, true from the first failure on (a flip is final)."""
    return torch.cummax(fail.to(torch.float32), dim=1).values


class GoalCost:
    """Reach an x-y goal; avoid obstacles (log barrier) and flipping.

    Args:
        goal: ``[x, y]`` (m).
        obstacles: rows ``[x, y, radius]`` (m), e.g. ``env.unwrapped.obstacles``; may be empty.
        rho: barrier weight (the paper's rho).
        barrier_range: the barrier is ``max(0, -log(d / barrier_range))`` with ``d`` the distance
            to the nearest obstacle *surface*. The paper's bare ``-log d`` is negative beyond
            1 m and keeps paying the planner to move away from obstacles however far they are;
            cut at ``barrier_range`` it only acts near them. Inside an obstacle ``d`` is clamped
            to ``min_clearance`` and the step counts as a failure.
        flip_angle: |roll| or |pitch| beyond this (rad) counts as a failure (the UGV env flips
            at a 60 deg tilt; 0.9 rad ~ 52 deg keeps a margin for model error).
        failure_penalty: added per step from the first failure on.
    """

    def __init__(
        self,
        goal: np.ndarray,
        obstacles: np.ndarray | None = None,
        rho: float = 1.0,
        barrier_range: float = 1.0,
        min_clearance: float = 1e-3,
        flip_angle: float = 0.9,
        failure_penalty: float = 100.0,
        layout: StateLayout = GROUND_STATE_LAYOUT,
    ):
        self.goal = torch.as_tensor(np.asarray(goal, dtype=np.float32).reshape(-1)[:2])
        obs = np.zeros((0, 3)) if obstacles is None else np.asarray(obstacles, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1] != 3:
            raise ValueError(f"obstacles must be rows [x, y, radius], got shape {obs.shape}")
        self.obstacles = torch.as_tensor(obs, dtype=torch.float32)
        self.rho = float(rho)
        self.barrier_range = float(barrier_range)
        self.min_clearance = float(min_clearance)
        self.flip_angle = float(flip_angle)
        self.failure_penalty = float(failure_penalty)
        self.ixy = layout.indices("x", "y")
        self.itilt = layout.indices("roll", "pitch")

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        s = states[:, 1:]
        xy = s[..., self.ixy]
        goal = self.goal.to(xy)
        cost = torch.linalg.vector_norm(xy - goal, dim=-1)  # [B, H]
        fail = (s[..., self.itilt].abs() > self.flip_angle).any(dim=-1)
        if self.obstacles.shape[0]:
            obs = self.obstacles.to(xy)
            centre_d = torch.linalg.vector_norm(xy[..., None, :] - obs[:, :2], dim=-1)
            surface = (centre_d - obs[:, 2]).min(dim=-1).values  # [B, H]
            fail = fail | (surface <= 0)
            d = surface.clamp(min=self.min_clearance) / self.barrier_range
            cost = cost + self.rho * torch.relu(-torch.log(d))
        cost = cost + self.failure_penalty * _sticky(fail)
        return cost.sum(dim=1)


class GatesCost:
    """Fly through the remaining gates in order (PyFlyt's gates task), without crashing.

    Per step the cost is the distance to the current gate plus the path length through the
    gates after it; a candidate's current gate advances when it comes within
    ``reach_distance``. Passing a gate therefore does not raise the cost (the distance to the
    next gate replaces the path length that included it), so the planner is not discouraged
    from going through. Crash (a failure, sticky): ``z < crash_height`` (floor), tilt beyond
    ``tilt_limit``, or farther than ``out_of_range`` from the current gate (PyFlyt terminates
    at twice the maximum gate distance).
    """

    def __init__(
        self,
        gates: np.ndarray,
        reach_distance: float = 0.21,
        crash_height: float = 0.1,
        tilt_limit: float = 1.2,
        out_of_range: float = 8.0,
        failure_penalty: float = 100.0,
        layout: StateLayout = QUADX_STATE_LAYOUT,
    ):
        g = np.asarray(gates, dtype=np.float32).reshape(-1, 3)
        if g.shape[0] == 0:
            raise ValueError("GatesCost needs at least one gate")
        self.gates = torch.as_tensor(g)
        seg = np.linalg.norm(np.diff(g, axis=0), axis=1) if len(g) > 1 else np.zeros(0)
        # remaining[k]: path length from gate k through the last gate; remaining[n] = 0
        remaining = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0, 0.0]]).astype(np.float32)
        self.remaining = torch.as_tensor(remaining[: len(g) + 1])
        self.reach_distance = float(reach_distance)
        self.crash_height = float(crash_height)
        self.tilt_limit = float(tilt_limit)
        self.out_of_range = float(out_of_range)
        self.failure_penalty = float(failure_penalty)
        self.ipos = layout.indices("x", "y", "z")
        self.itilt = layout.indices("roll", "pitch")

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        s = states[:, 1:]
        pos = s[..., self.ipos]  # [B, H, 3]
        b, h = pos.shape[:2]
        n = self.gates.shape[0]
        # one extra row so "all gates done" indexes safely (its distance is masked to 0)
        gates = torch.cat([self.gates, self.gates[-1:]]).to(pos)
        remaining = self.remaining.to(pos)
        k = torch.zeros(b, dtype=torch.long, device=pos.device)
        per_step, far = [], []
        for t in range(h):
            d = torch.linalg.vector_norm(pos[:, t] - gates[k], dim=-1)
            k = torch.where((d < self.reach_distance) & (k < n), k + 1, k)
            d = torch.linalg.vector_norm(pos[:, t] - gates[k], dim=-1)
            done = k >= n
            per_step.append(torch.where(done, torch.zeros_like(d), d + remaining[k]))
            far.append(~done & (d > self.out_of_range))
        cost = torch.stack(per_step, dim=1)
        fail = (
            (pos[..., 2] < self.crash_height)
            | (s[..., self.itilt].abs() > self.tilt_limit).any(dim=-1)
            | torch.stack(far, dim=1)
        )
        return (cost + self.failure_penalty * _sticky(fail)).sum(dim=1)


def task_cost(env: Any, info: dict, **kwargs: Any) -> GoalCost | GatesCost:
    """The cost of the task ``env`` is on now (call again when the target changes).

    The env's platform descriptor says what the task is (``platform.task(env, info)``): a
    :class:`~sa_envs.core.platform.GatesTarget` gives :class:`GatesCost` on the remaining
    gates, a :class:`~sa_envs.core.platform.GoalTarget` gives :class:`GoalCost` with its
    obstacles. ``kwargs`` go to the cost's constructor.
    """
    u = env.unwrapped
    platform = platform_of(u)
    target = platform.task(u, info)
    layout = platform.state_layout
    if isinstance(target, GatesTarget):
        kwargs.setdefault("reach_distance", target.reach_distance)
        return GatesCost(target.gates, layout=layout, **kwargs)
    if isinstance(target, GoalTarget):
        return GoalCost(target.goal, target.obstacles, layout=layout, **kwargs)
    raise TypeError(f"no planner cost for a {type(target).__name__} task")
