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
import torch.nn.functional as F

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
        matmul_dtype: ``torch.bfloat16`` runs the ``"mlp"`` network's layers in bf16 in the
            fused :meth:`rollout` (faster where the hardware has bf16 units; plans then differ
            from float32 by rounding). Default float32: the same plans as step by step.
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
        if matmul_dtype not in (torch.float32, torch.bfloat16):
            raise ValueError(f"matmul_dtype must be float32 or bfloat16, got {matmul_dtype}")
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
        the same Gaussian draws in the same order. What is not repeated per step: sorting the
        candidates by member (members are fixed over the horizon, so the population is kept
        in member order and put back once at the end), the padding buffers (allocated once),
        the state copy per step, and for the ``"mlp"`` network the activation allocations
        (:class:`_BufferedMLP`). A model without the :class:`DynamicsModel` internals (a
        context model) is rolled step by step.
        """
        model = self.model
        if not all(hasattr(model, k) for k in _FUSED_NEEDS):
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
        m = model.spec.members
        perm = torch.argsort(self.members, stable=True)
        sorted_m = self.members[perm]
        counts = torch.bincount(self.members, minlength=m)
        offsets = torch.cumsum(counts, 0) - counts
        pos = torch.arange(b, device=dev) - offsets[sorted_m]
        c = int(counts.max())
        flat = sorted_m * c + pos  # row of each (sorted) candidate in the [M * C] batch
        a32 = actions[perm].to(torch.float32)
        sym = None
        if model.spec.uses_symbol:
            if self.symbol is None:
                raise ValueError("this model reads the situation symbol: pass symbols")
            sym = self.symbol.reshape(1, -1).expand(b, -1)
        xp = torch.zeros(m * c, model.features.dim, device=dev)
        if model.net.arch == "mlp":
            forward = _BufferedMLP(model.net, m, c, dev, self.matmul_dtype)
        elif self.matmul_dtype == torch.float32:
            forward = model.net
        else:
            raise ValueError(f"matmul_dtype {self.matmul_dtype} needs the 'mlp' network")
        idx = model.deltas.index
        out = torch.empty(b, h + 1, s0.shape[1], dtype=dtype, device=dev)
        out[:, 0] = s0
        s = s0.expand(b, -1)
        model.net.eval()
        for t in range(h):
            s32 = s.to(torch.float32)
            x = (model.features(s32, a32[:, t], sym) - model.in_mean) / model.in_std
            xp.index_copy_(0, flat, x)  # the padded [M, C, in] batch of DynamicsModel.step
            mean, logvar = forward(xp.view(m, c, -1))
            mean = mean.reshape(m * c, -1).index_select(0, flat)
            logvar = logvar.reshape(m * c, -1).index_select(0, flat)
            if self.sample:
                noise = torch.randn(mean.shape, generator=self.generator, device=dev)
                mean = mean + torch.exp(0.5 * logvar) * noise
            delta = mean * model.out_std + model.out_mean
            nxt = out[:, t + 1]
            nxt.copy_(s)
            nxt[:, idx] = model.deltas.advance(s32, delta).to(dtype)
            s = nxt
        result = torch.empty_like(out)
        result[perm] = out
        return result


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


class _BufferedMLP:
    """The ``"mlp"`` ensemble's forward with its activations in buffers allocated once.

    In ``float32`` the same operations as :meth:`ProbabilisticEnsemble.forward`
    (``baddbmm``, LeakyReLU, soft-bounded log-variance) on the same padded batch, so the
    numbers are the same to the bit (tested); only the per-step allocations are gone. In
    ``bfloat16`` the wide layers (both sides >= 64, e.g. the 200 x 200 ones) are cast once
    per rollout and run in bf16 (the input layer and the head stay float32): ~2.4x faster
    matmuls on a CPU with bf16 units, plans that differ from float32 by the rounding
    (measured in ``examples/bench_planning.py``).
    """

    def __init__(self, net, members: int, rows: int, device: torch.device, dtype: torch.dtype):
        self.net = net
        self.layers = []
        for layer in (*net.body, net.head):
            # bf16 only pays on the wide layers (small ones take slow bf16 kernels)
            dt = dtype if min(layer.in_dim, layer.out_dim) >= _BF16_MIN_WIDTH else torch.float32
            w, b = layer.weight.detach().to(dt), layer.bias.detach().to(dt)
            buf = torch.empty(members, rows, layer.out_dim, dtype=dt, device=device)
            self.layers.append((w, b, buf))

    def __call__(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        net, h = self.net, x
        last = len(self.layers) - 1
        for i, (w, b, buf) in enumerate(self.layers):
            torch.baddbmm(b, h.to(w.dtype), w, out=buf)
            h = buf if i == last else F.leaky_relu_(buf)
        mean, raw = h[..., : net.out_dim], h[..., net.out_dim :]
        logvar = net.max_logvar - F.softplus(net.max_logvar - raw)
        logvar = net.min_logvar + F.softplus(logvar - net.min_logvar)
        return mean, logvar


#: Layers narrower than this stay float32 under ``matmul_dtype=torch.bfloat16``.
_BF16_MIN_WIDTH = 64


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
