"""Dynamics functions for the planner: ``(states [B, S], actions [B, a], t) -> next [B, S]``.

- :class:`EnsembleDynamics` rolls candidates through a learned :class:`DynamicsModel` with
  trajectory sampling (PETS's TS-1 per candidate): each candidate is assigned one ensemble
  member for the whole horizon, drawn when a rollout starts (``t == 0``), and the situation
  symbol is held constant over the horizon (the paper's planning assumption).
- :class:`DubinsDynamics` is the analytic unicycle (no learning), for tests and the Dubins
  baseline.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from sa_agents.pets.ensemble import MATMUL_DTYPES, GroupedForward
from sa_agents.pets.inputs import wrap_angle
from sa_agents.util import single_thread
from sa_envs.core.state import GROUND_STATE_LAYOUT, StateLayout


class _StepModel(Protocol):
    """What :class:`EnsembleDynamics` needs from a dynamics model."""

    def step(
        self,
        states: torch.Tensor,
        actions: torch.Tensor,
        symbols: torch.Tensor | None,
        members: torch.Tensor,
        sample: bool = True,
        generator: torch.Generator | None = None,
    ) -> torch.Tensor: ...


class EnsembleDynamics:
    """Trajectory-sampled rollouts through an ensemble, with a constant situation symbol.

    Args:
        model: a model with ``step(states, actions, symbols, members, sample, generator)``.
        members: ensemble size ``M``; each candidate gets a member drawn uniformly.
        symbol: the current situation symbol ``[k]``, or ``None`` for a model without one.
        sample: draw the next state from the predicted Gaussian (PETS) or use its mean.
        generator: seeds member draws and Gaussian samples (determinism).
        device: where the rollout runs (the model's device).
        matmul_dtype: ``torch.bfloat16`` runs the network's wide (hidden) layers' matmuls in
            bf16 in the fused :meth:`rollout` (faster where the hardware has bf16 units:
            AVX512-BF16, AMX, a GPU; plans then differ from float32 by the bf16 rounding).
            Needs a model the fused rollout can read (a :class:`DynamicsModel`, not a
            context model). Default float32: the same plans as step by step.
    """

    def __init__(
        self,
        model: _StepModel,
        members: int,
        symbol: np.ndarray | torch.Tensor | None = None,
        sample: bool = True,
        generator: torch.Generator | None = None,
        device: str | torch.device = "cpu",
        matmul_dtype: torch.dtype = torch.float32,
    ):
        if matmul_dtype not in MATMUL_DTYPES.values():
            raise ValueError(f"matmul_dtype must be float32 or bfloat16, got {matmul_dtype}")
        #: whether :meth:`rollout` can fuse the horizon (a model with the DynamicsModel
        #: internals) or rolls step by step
        self.fused = all(hasattr(model, k) for k in _FUSED_NEEDS)
        if matmul_dtype != torch.float32 and not self.fused:
            raise ValueError(
                f"matmul_dtype {matmul_dtype} needs the fused rollout of a DynamicsModel; "
                f"{type(model).__name__} is rolled step by step, in float32"
            )
        self.matmul_dtype = matmul_dtype
        self.model = model
        self.n_members = int(members)
        self.sample = bool(sample)
        self.generator = generator
        self.device = torch.device(device)
        self.symbol = (
            None
            if symbol is None
            else torch.as_tensor(
                np.asarray(symbol), dtype=torch.float32, device=self.device
            ).reshape(-1)
        )
        self.members: torch.Tensor | None = None

    def __call__(self, states: torch.Tensor, actions: torch.Tensor, t: int) -> torch.Tensor:
        b = states.shape[0]
        if t == 0 or self.members is None or self.members.shape[0] != b:
            self.members = torch.randint(
                self.n_members, (b,), generator=self.generator, device=self.device
            )
        symbols = None if self.symbol is None else self.symbol.expand(b, -1)
        return self.model.step(
            states, actions, symbols, self.members, sample=self.sample, generator=self.generator
        )

    # ------------------------------------------------------------------ fused rollout
    def rollout(self, state: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """States ``[B, H+1, S]`` from ``state [S]`` under ``actions [B, H, a]``, fused.

        The same numbers as calling this object once per step (:meth:`__call__`, which runs
        ``model.step``): the same member draw, the same padded ``[M, C, in]`` batch per step,
        the same Gaussian draws in the same order; to the bit for the ``"mlp"`` network, within
        float32 rounding for the 1024-wide ``"resmlp"`` (see
        :class:`~sa_agents.pets.ensemble.GroupedForward`). What is not repeated per step:
        sorting the candidates by member and padding them (members are fixed over the
        horizon, so the population stays in the padded member layout and is put back in
        candidate order once at the end), the buffers and weights' views (once per rollout),
        the input columns that do not change (the symbol, entries the model does not
        predict) and the actions' normalization (once for every step), the copy of the held
        state entries. A model without the :class:`DynamicsModel` internals (a context
        model) is rolled step by step.
        """
        if not self.fused:
            return rollout_steps(self, state, actions)
        b, h = actions.shape[:2]
        dev = self.device
        s0 = state.reshape(1, -1).to(dev)
        dtype = s0.dtype
        self.members = torch.randint(self.n_members, (b,), generator=self.generator, device=dev)
        with single_thread():
            return self._fused(s0, actions.to(dev), b, h, dtype)

    def _fused(self, s0, actions, b: int, h: int, dtype: torch.dtype) -> torch.Tensor:
        model, dev = self.model, self.device
        sym = None
        if model.spec.uses_symbol:
            if self.symbol is None:
                raise ValueError("this model reads the situation symbol: pass symbols")
            sym = self.symbol.reshape(1, -1)
        # the population in member order, in the padded layout of DynamicsModel.step
        perm = torch.argsort(self.members, stable=True)
        counts = torch.bincount(self.members, minlength=model.spec.members).tolist()
        forward = GroupedForward(model.net, counts, dev, self.matmul_dtype)
        row = torch.empty_like(forward.index)  # padded row of each candidate
        row[perm] = forward.index
        rows = forward.input.shape[0]
        padded = actions.new_zeros(rows, *actions.shape[1:])
        padded[row] = actions
        feats = _StepFeatures(model, s0, sym, padded, forward.input)
        idx, is_angle = model.deltas.index, model.deltas.is_angle
        out_std, out_mean = model.out_std, model.out_mean
        targets = torch.empty(h + 1, rows, idx.numel(), device=dev)  # the predicted entries
        targets[0] = s0[:, idx].to(torch.float32)
        noise = torch.zeros(rows, idx.numel(), device=dev)  # zero on the padding rows
        model.net.eval()
        for t in range(h):
            cur = targets[t]
            feats.write(cur, t)
            mean, logvar = forward()  # buffers / fresh tensors: updated in place below
            if self.sample:  # drawn for the candidates in member order, as step by step
                draw = torch.randn(b, idx.numel(), generator=self.generator, device=dev)
                noise.index_copy_(0, forward.index, draw)
                mean += logvar.mul_(0.5).exp_().mul_(noise)
            new = mean.mul_(out_std).add_(out_mean).add_(cur)  # StateDeltas.advance
            torch.where(is_angle, wrap_angle(new), new, out=targets[t + 1])
        out = s0.expand(b, h + 1, -1).clone()  # the entries not predicted are held
        pred = targets[1:].index_select(1, row).transpose(0, 1).to(dtype)
        cols = _columns(idx.tolist(), dev)
        if isinstance(cols, slice):
            out[:, 1:, cols] = pred
        else:
            out[:, 1:].index_copy_(2, cols, pred)
        return out


class _StepFeatures:
    """Writes the network inputs of one fused rollout step into ``GroupedForward.input``.

    The columns that do not change over the rollout (the symbol, state entries the model
    does not predict) are normalized and written once, the actions' columns for every step
    at once; per step only the predicted state entries' columns are computed (angles as
    ``sin, cos``). Each value is the one :class:`~sa_agents.pets.inputs.InputFeatures` and
    the input normalization give (the same elementwise operations, to the bit).
    """

    def __init__(self, model, s0, sym, actions, buf):
        feats, targets = model.features, model.deltas.index.tolist()
        dev, b = buf.device, buf.shape[0]
        first = (feats(s0.to(torch.float32), actions[:1, 0].to(torch.float32),
                       sym) - model.in_mean) / model.in_std  # fmt: skip
        buf.copy_(first.expand_as(buf))  # the constant columns (and placeholders)
        raw_p, raw_c, ang_p, sin_c, act_c, col = [], [], [], [], [], 0
        for kind, arg in feats.parts:
            if kind == "raw":
                for i in arg.tolist():
                    if i in targets:
                        raw_p.append(targets.index(i))
                        raw_c.append(col)
                    col += 1
            elif kind == "angle":
                if arg in targets:
                    ang_p.append(targets.index(arg))
                    sin_c.append(col)
                col += 2
            elif kind == "action":
                act_c.extend(range(col, col + actions.shape[2]))
                col += actions.shape[2]
            else:
                col += sym.shape[1]
        cols = raw_c + sin_c + [c + 1 for c in sin_c]  # the order of write's columns
        self.cols = torch.tensor(cols, dtype=torch.long, device=dev)
        self.mu, self.sd = model.in_mean[self.cols], model.in_std[self.cols]
        self.raw_p, self.ang_p = _columns(raw_p, dev), _columns(ang_p, dev)
        self.act = None
        if act_c:
            ac = torch.tensor(act_c, dtype=torch.long, device=dev)
            a32 = actions.to(torch.float32).transpose(0, 1)  # [H, B, a]
            run = _columns(act_c, dev)
            view = buf[:, run] if isinstance(run, slice) else None
            self.act = ((a32 - model.in_mean[ac]) / model.in_std[ac]).contiguous(), ac, view
        self.buf, self.tmp = buf, torch.empty(b, len(cols), device=dev)

    def write(self, cur: torch.Tensor, t: int) -> None:
        """The inputs of step ``t`` from the predicted entries ``cur`` ``[B, n_targets]``."""
        if self.cols.numel():
            # contiguous inputs and outputs: sin / cos take a 10x slower scalar loop otherwise
            parts = [] if self.raw_p is None else [_take(cur, self.raw_p)]
            if self.ang_p is not None:
                ang = _take(cur, self.ang_p).contiguous()
                parts += [torch.sin(ang), torch.cos(ang)]
            feats = torch.cat(parts, dim=1) if len(parts) > 1 else parts[0]
            torch.sub(feats, self.mu, out=self.tmp)
            self.buf.index_copy_(1, self.cols, self.tmp.div_(self.sd))
        if self.act is not None:
            an, ac, view = self.act
            if view is None:
                self.buf.index_copy_(1, ac, an[t])
            else:
                view.copy_(an[t])


def _columns(positions: list[int], device) -> slice | torch.Tensor | None:
    """Column positions as a slice when they are a contiguous run (a view, no copy), else
    an index tensor; ``None`` when empty."""
    if not positions:
        return None
    if positions == list(range(positions[0], positions[0] + len(positions))):
        return slice(positions[0], positions[0] + len(positions))
    return torch.tensor(positions, dtype=torch.long, device=device)


def _take(x: torch.Tensor, cols: slice | torch.Tensor) -> torch.Tensor:
    return x[:, cols] if isinstance(cols, slice) else x.index_select(1, cols)


#: What :meth:`EnsembleDynamics.rollout` reads of a model to fuse the rollout.
_FUSED_NEEDS = ("spec", "features", "deltas", "net", "in_mean", "in_std", "out_mean", "out_std")


def rollout_steps(dynamics, state: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """The generic rollout: ``dynamics(s, a_t, t)`` once per step, states stacked
    (``[B, H+1, S]`` from ``state [S]`` and ``actions [B, H, a]``)."""
    b, h = actions.shape[:2]
    s = state.reshape(1, -1).expand(b, -1)
    states = [s]
    for t in range(h):
        s = dynamics(s, actions[:, t], t)
        states.append(s)
    return torch.stack(states, dim=1)


class DubinsDynamics:
    """Unicycle: ``x += v cos(yaw) dt``, ``y += v sin(yaw) dt``, ``yaw += omega dt``.

    Actions are ``[v, omega]``. Besides the pose, the body-frame forward speed and yaw rate
    entries (``vx``, ``wz`` when the layout has them) are set to the commanded values, so a
    cost or a logger reading velocities sees the same thing the model assumes. Other entries
    are carried over unchanged (the unicycle knows nothing about them).
    """

    def __init__(self, dt: float = 0.1, layout: StateLayout = GROUND_STATE_LAYOUT):
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        self.dt = float(dt)
        self.ix, self.iy, self.iyaw = layout.indices("x", "y", "yaw")
        names = layout.names
        self.ivx = names.index("vx") if "vx" in names else None
        self.iwz = names.index("wz") if "wz" in names else None

    def __call__(self, states: torch.Tensor, actions: torch.Tensor, t: int) -> torch.Tensor:
        v, omega = actions[:, 0], actions[:, 1]
        yaw = states[:, self.iyaw]
        out = states.clone()
        out[:, self.ix] = states[:, self.ix] + v * torch.cos(yaw) * self.dt
        out[:, self.iy] = states[:, self.iy] + v * torch.sin(yaw) * self.dt
        out[:, self.iyaw] = (
            torch.remainder(yaw + omega * self.dt + torch.pi, 2 * torch.pi) - torch.pi
        )
        if self.ivx is not None:
            out[:, self.ivx] = v
        if self.iwz is not None:
            out[:, self.iwz] = omega
        return out
