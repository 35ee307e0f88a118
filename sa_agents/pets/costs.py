"""Task costs for the planner: ``(states [B, H+1, S], actions [B, H, a]) -> cost [B]``.

``states[:, 0]`` is the current state (the same for every candidate, so it is not scored);
the cost sums over the predicted states ``1..H``.

- :class:`GoalCost` (ground robot, boat): the paper's
  ``sum_h ||p_h - p_goal|| + rho B(p_h)`` with the log barrier ``B = -log d`` to the nearest
  obstacle surface, plus a failure penalty (flip, collision) that stays on once incurred.
- :class:`GatesCost` (quadrotor): PyFlyt's gates task, as a distance along the remaining gate
  sequence, plus a crash penalty; optionally a damping of the velocity across the line to
  the gate, an aim point beside the gate's bars and the bars as obstacles (what made PETS
  fly the course on E1: ``results/pets-gates-E1/README.md``).
- :func:`task_cost` builds the right one from a live env's platform descriptor and its last
  ``info``, with the settings of a :class:`~sa_agents.pets.cost_config.CostConfig` (whose
  defaults are the constructors' defaults here).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from sa_agents.pets.cost_config import GATES_SETTINGS, GOAL_SETTINGS, CostConfig
from sa_envs.core.platform import GatesTarget, GoalTarget, platform_of
from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT, StateLayout

_D = CostConfig()  # the settings' defaults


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
        rho: float = _D.rho,
        barrier_range: float = _D.barrier_range,
        min_clearance: float = _D.min_clearance,
        flip_angle: float = _D.flip_angle,
        failure_penalty: float = _D.failure_penalty,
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

    Optional velocity terms (all off by default), on the world-frame velocity of the
    predicted positions, ``v_h = (p_h - p_{h-1}) / dt`` (``p_0`` the current position):

    - ``lateral_weight``: ``w |v_perp|`` per step, with ``v_perp`` the part of ``v_h`` across
      the line to the current gate. The distance alone does not penalise flying *around* a
      gate (tangential speed barely changes the distance over a short horizon), so a drone
      that arrives too fast orbits it; this term damps the orbit.
    - ``speed_limit`` / ``speed_weight``: ``w max(0, |v_h| - speed_limit)^2`` per step, to keep
      the flight within the speeds the model was trained on.
    - ``terminal_weight``: the last step's distance term counts ``1 + terminal_weight`` times.
    - ``action_low`` / ``action_high`` / ``action_weight``: ``w sum_i max(0, a_i - high_i,
      low_i - a_i)`` per step, for commands outside the range the model was trained on
      (the planner samples the whole action box; the gate data's thrust spans ~0.19-0.39 of
      its [0, 0.8]).

    Aiming beside the bars (``aim_offset`` > 0, needs ``frames``, the gates' rotations):
    PyFlyt's course runs *in* each gate's plane (the next gate lies along the gate's local
    y axis), so a straight line to the centre meets a side bar (0.05 m thick, its inner face
    ~0.2 m from the centre) before the reach sphere. The distance term then measures to the
    point ``aim_offset`` off the gate's plane (along its local x) on the side the next gate
    lies on (for the last gate: the side the drone is on), like the PID baseline; a gate
    counts as passed within ``reach_distance`` of its centre and, with ``aim_reach``, only
    within ``aim_reach`` of the aim point too (so a candidate that grazes the reach sphere
    next to a bar does not count).

    Gate bars as obstacles (``bar_margin`` > 0, needs ``frames``; ``passed`` /
    ``passed_frames`` add the gates already flown through): each gate is PyFlyt's
    ``race_gate.urdf``, four 0.05 m bars around a 0.4 m square opening in its local y-z
    plane. A predicted position within ``bar_radius`` of a bar (the drone's size) is a
    failure; within ``bar_margin`` it pays ``bar_weight (1 - dist / bar_margin)^2``.
    """

    def __init__(
        self,
        gates: np.ndarray,
        reach_distance: float = 0.21,
        crash_height: float = _D.crash_height,
        tilt_limit: float = _D.tilt_limit,
        out_of_range: float = _D.out_of_range,
        failure_penalty: float = _D.failure_penalty,
        layout: StateLayout = QUADX_STATE_LAYOUT,
        dt: float = 1.0 / 40.0,
        lateral_weight: float = _D.lateral_weight,
        speed_limit: float = _D.speed_limit,
        speed_weight: float = _D.speed_weight,
        terminal_weight: float = _D.terminal_weight,
        frames: np.ndarray | None = None,
        aim_offset: float = _D.aim_offset,
        aim_reach: float = _D.aim_reach,
        action_low: np.ndarray | None = None,
        action_high: np.ndarray | None = None,
        action_weight: float = _D.action_weight,
        bar_margin: float = _D.bar_margin,
        bar_radius: float = _D.bar_radius,
        bar_weight: float = _D.bar_weight,
        passed: np.ndarray | None = None,
        passed_frames: np.ndarray | None = None,
    ):
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        g = np.asarray(gates, dtype=np.float32).reshape(-1, 3)
        if g.shape[0] == 0:
            raise ValueError("GatesCost needs at least one gate")
        self.gates = torch.as_tensor(g)
        self.aim_offset = float(aim_offset)
        self.aim_reach = float(aim_reach)
        #: [n, 3] signed offset directions of the aim points (None: aim at the centres)
        self.normals = _aim_normals(g, frames) if self.aim_offset else None
        self.action_weight = float(action_weight)
        self.action_low, self.action_high = _action_box(action_low, action_high)
        self.bar_margin = float(bar_margin)
        self.bar_radius = float(bar_radius)
        self.bar_weight = float(bar_weight)
        self.obstacles: tuple[torch.Tensor, torch.Tensor] | None = None
        if self.bar_margin:
            self.obstacles = _gate_bodies(g, frames, passed, passed_frames)
        self.remaining = _remaining_path(g)
        self.reach_distance = float(reach_distance)
        self.crash_height = float(crash_height)
        self.tilt_limit = float(tilt_limit)
        self.out_of_range = float(out_of_range)
        self.failure_penalty = float(failure_penalty)
        self.dt = float(dt)
        self.lateral_weight = float(lateral_weight)
        self.speed_limit = float(speed_limit)
        self.speed_weight = float(speed_weight)
        self.terminal_weight = float(terminal_weight)
        self.ipos = layout.indices("x", "y", "z")
        self.itilt = layout.indices("roll", "pitch")

    def __call__(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        s = states[:, 1:]
        pos = s[..., self.ipos]  # [B, H, 3]
        vel = torch.diff(states[..., self.ipos], dim=1) / self.dt  # [B, H, 3], world frame
        b, h = pos.shape[:2]
        n = self.gates.shape[0]
        # one extra row so "all gates done" indexes safely (its distance is masked to 0)
        gates = torch.cat([self.gates, self.gates[-1:]]).to(pos)
        aims = gates
        if self.normals is not None:
            normals = self.normals.to(pos).clone()
            p0 = states[0, 0, self.ipos]
            if float(((p0 - gates[n - 1]) * normals[n - 1]).sum()) < 0.0:
                normals[n - 1] = -normals[n - 1]
            normals = torch.cat([normals, normals[-1:]])
            aims = gates + self.aim_offset * normals
        remaining = self.remaining.to(pos)
        k = torch.zeros(b, dtype=torch.long, device=pos.device)
        per_step, far = [], []
        for t in range(h):
            d = torch.linalg.vector_norm(pos[:, t] - gates[k], dim=-1)
            passed = d < self.reach_distance
            if self.normals is not None and self.aim_reach < float("inf"):
                passed &= torch.linalg.vector_norm(pos[:, t] - aims[k], dim=-1) < self.aim_reach
            k = torch.where(passed & (k < n), k + 1, k)
            e = aims[k] - pos[:, t]
            d = torch.linalg.vector_norm(e, dim=-1)
            done = k >= n
            c = d + remaining[k]
            if self.lateral_weight:
                v = vel[:, t]
                u = e / d.clamp(min=1e-6)[:, None]
                v_perp = v - (v * u).sum(dim=-1, keepdim=True) * u
                c = c + self.lateral_weight * torch.linalg.vector_norm(v_perp, dim=-1)
            if t == h - 1 and self.terminal_weight:
                c = c + self.terminal_weight * (d + remaining[k])
            per_step.append(torch.where(done, torch.zeros_like(d), c))
            far.append(~done & (d > self.out_of_range))
        cost = torch.stack(per_step, dim=1)
        if self.speed_weight:
            excess = torch.relu(torch.linalg.vector_norm(vel, dim=-1) - self.speed_limit)
            cost = cost + self.speed_weight * excess**2
        fail = (
            (pos[..., 2] < self.crash_height)
            | (s[..., self.itilt].abs() > self.tilt_limit).any(dim=-1)
            | torch.stack(far, dim=1)
        )
        if self.action_weight:
            lo, hi = self.action_low.to(actions), self.action_high.to(actions)
            out = torch.relu(actions - hi) + torch.relu(lo - actions)
            cost = cost + self.action_weight * out.sum(dim=-1)
        if self.obstacles is not None:
            dist = self.bar_distance(pos)
            fail = fail | (dist < self.bar_radius)
            near = torch.relu(1.0 - dist / self.bar_margin)
            cost = cost + self.bar_weight * near**2
        return (cost + self.failure_penalty * _sticky(fail)).sum(dim=1)

    def bar_distance(self, pos: torch.Tensor) -> torch.Tensor:
        """Distance (m) from each position ``[..., 3]`` to the nearest gate bar."""
        centres, rots = (t.to(pos) for t in self.obstacles)
        # local coordinates in every gate's frame: [..., G, 3]
        local = torch.einsum("gij,...gi->...gj", rots, pos[..., None, :] - centres)
        q = local[..., None, :].abs() - _BAR_CENTRES.to(pos)  # [..., G, 2, 3]: side, top/bottom
        q = q.abs() - _BAR_HALF.to(pos)
        d = torch.linalg.vector_norm(torch.relu(q), dim=-1)  # 0 inside a bar
        return d.flatten(-2).min(dim=-1).values


#: PyFlyt's race_gate.urdf: bar centres (|local| coordinates, the bars come in +- pairs) and
#: half-extents; side bars at y = +-0.225 (0.4 m tall), top and bottom at z = +-0.225 (0.5 m).
_BAR_CENTRES = torch.tensor([[0.0, 0.225, 0.0], [0.0, 0.0, 0.225]])
_BAR_HALF = torch.tensor([[0.025, 0.025, 0.2], [0.025, 0.25, 0.025]])


def _aim_normals(g: np.ndarray, frames: np.ndarray | None) -> torch.Tensor:
    """Per gate, its plane's normal pointing to the side the next gate lies on (the last
    gate's: +x, flipped to the drone's side at call time)."""
    if frames is None:
        raise ValueError("aim_offset needs the gates' frames")
    f = np.asarray(frames, dtype=np.float64).reshape(-1, 3, 3)
    if f.shape[0] != g.shape[0]:
        raise ValueError(f"{f.shape[0]} frames for {g.shape[0]} gates")
    x = f[:, :, 0]  # each gate's local x axis (its plane's normal) in the world
    side = np.ones(len(g))
    if len(g) > 1:
        ahead = np.einsum("ki,ki->k", g[1:] - g[:-1], x[:-1])
        side[:-1] = np.where(ahead >= 0.0, 1.0, -1.0)
    return torch.as_tensor((x * side[:, None]).astype(np.float32))


def _action_box(low: np.ndarray | None, high: np.ndarray | None) -> tuple[torch.Tensor, ...]:
    """The commands' trusted range as float32 tensors (``None``: unbounded)."""
    lo = -np.inf if low is None else np.asarray(low, dtype=np.float32)
    hi = np.inf if high is None else np.asarray(high, dtype=np.float32)
    lo, hi = np.broadcast_arrays(np.float32(lo) if np.ndim(lo) == 0 else lo, hi)
    return torch.tensor(lo, dtype=torch.float32), torch.tensor(hi, dtype=torch.float32)


def _gate_bodies(
    g: np.ndarray,
    frames: np.ndarray | None,
    passed: np.ndarray | None,
    passed_frames: np.ndarray | None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Centres ``[G, 3]`` and rotations ``[G, 3, 3]`` of the remaining and passed gates."""
    if frames is None:
        raise ValueError("bar_margin needs the gates' frames")
    centres = [g.astype(np.float64)]
    rots = [np.asarray(frames, dtype=np.float64).reshape(-1, 3, 3)]
    if passed is not None and passed_frames is not None and len(passed):
        centres.append(np.asarray(passed, dtype=np.float64).reshape(-1, 3))
        rots.append(np.asarray(passed_frames, dtype=np.float64).reshape(-1, 3, 3))
    c, r = np.concatenate(centres), np.concatenate(rots)
    return torch.as_tensor(c, dtype=torch.float32), torch.as_tensor(r, dtype=torch.float32)


def _remaining_path(g: np.ndarray) -> torch.Tensor:
    """``[n + 1]``: the path length from gate ``k`` through the last gate; 0 at ``n``."""
    seg = np.linalg.norm(np.diff(g, axis=0), axis=1) if len(g) > 1 else np.zeros(0)
    remaining = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0, 0.0]]).astype(np.float32)
    return torch.as_tensor(remaining[: len(g) + 1])


def task_cost(
    env: Any,
    info: dict,
    config: CostConfig | Mapping[str, Any] | None = None,
    **overrides: Any,
) -> GoalCost | GatesCost:
    """The cost of the task ``env`` is on now (call again when the target changes).

    The env's platform descriptor says what the task is (``platform.task(env, info)``): a
    :class:`~sa_envs.core.platform.GatesTarget` gives :class:`GatesCost` on the remaining
    gates (its gate radius and the platform's control step unless ``config`` sets them), a
    :class:`~sa_envs.core.platform.GoalTarget` gives :class:`GoalCost` with its obstacles.
    ``config``: the settings (a :class:`CostConfig` or a dict of its fields; ``None``: the
    defaults); ``overrides``: settings that replace the config's. ``ValueError`` for an
    unknown setting or one the task's cost does not read.
    """
    cfg = CostConfig.coerce(config)
    if overrides:
        cfg = cfg.with_(**overrides)
    u = env.unwrapped
    platform = platform_of(u)
    target = platform.task(u, info)
    layout = platform.state_layout
    if isinstance(target, GatesTarget):
        kwargs = cfg.settings_for(GATES_SETTINGS, "gates")
        kwargs.setdefault("reach_distance", target.reach_distance)
        kwargs.setdefault("dt", platform.control_dt)
        if cfg.aim_offset or cfg.bar_margin:
            if target.frames is None:
                raise ValueError("aim_offset / bar_margin need the gates' frames, which this "
                                 "env's task does not give")  # fmt: skip
            kwargs["frames"] = target.frames
        if cfg.bar_margin:
            kwargs.update(passed=target.passed, passed_frames=target.passed_frames)
        return GatesCost(target.gates, layout=layout, **kwargs)
    if isinstance(target, GoalTarget):
        kwargs = cfg.settings_for(GOAL_SETTINGS, "goal")
        return GoalCost(target.goal, target.obstacles, layout=layout, **kwargs)
    raise TypeError(f"no planner cost for a {type(target).__name__} task")
