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
    """

    def __init__(
        self,
        model: _StepModel,
        members: int,
        symbol: np.ndarray | torch.Tensor | None = None,
        sample: bool = True,
        generator: torch.Generator | None = None,
        device: str | torch.device = "cpu",
    ):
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
