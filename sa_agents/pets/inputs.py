"""Network inputs and targets built from raw ``(state, action, symbol)`` rows, and their
normalization.

Angles enter as ``(sin, cos)`` so a network never sees the +-pi jump, and angle *changes*
are wrapped to ``[-pi, pi)`` for the same reason. Shared by :class:`~sa_agents.pets.model.
DynamicsModel` and the learned-context baselines (whose encoders read the same features).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from sa_envs.core.state import StateLayout


def wrap_angle(a: Tensor) -> Tensor:
    """Wrap to ``[-pi, pi)``."""
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


def as_rows(x, cols: int | None, name: str, device: str | torch.device = "cpu") -> Tensor:
    """``x`` as a finite float32 ``[N, cols]`` tensor (a 1-D ``x`` is one column when
    ``cols == 1``); a clear ``ValueError`` naming ``name`` otherwise."""
    t = torch.as_tensor(np.asarray(x, dtype=np.float32), device=device)
    if t.ndim == 1 and cols is not None and cols == 1:
        t = t[:, None]
    if t.ndim != 2 or (cols is not None and t.shape[1] != cols):
        raise ValueError(f"{name} must be [N, {cols}], got {tuple(t.shape)}")
    if not torch.isfinite(t).all():
        raise ValueError(f"{name} has non-finite entries")
    return t


def safe_std(x: Tensor, floor: float = 1e-6) -> Tensor:
    """Per-column std; constant columns (e.g. a symbol that never changed) get 1."""
    s = x.std(0, unbiased=False) if x.shape[0] > 1 else torch.ones_like(x[0])
    return torch.where(s < floor, torch.ones_like(s), s)


def column_stats(x: Tensor) -> tuple[Tensor, Tensor]:
    """``(mean, safe_std)`` per column: the normalizer ``(x - mean) / std`` of rows ``x``."""
    return x.mean(0), safe_std(x)


class InputFeatures:
    """Column plan of an input vector: state entries (angles as sin, cos), symbol, action.

    ``inputs`` names state entries of ``layout``, ``"symbol"`` and ``"action"`` in the order
    they are concatenated; :attr:`dim` is the resulting width.
    """

    def __init__(
        self,
        inputs: Sequence[str],
        layout: StateLayout,
        action_dim: int,
        symbol_dim: int,
        device: str | torch.device = "cpu",
    ):
        self.parts: list[tuple[str, object]] = []
        angles = set(layout.angles)
        raw: list[int] = []
        dim = 0

        def flush() -> None:
            nonlocal raw
            if raw:
                self.parts.append(("raw", torch.tensor(raw, dtype=torch.long, device=device)))
                raw = []

        for name in inputs:
            if name == "symbol":
                flush()
                self.parts.append(("symbol", None))
                dim += symbol_dim
            elif name == "action":
                flush()
                self.parts.append(("action", None))
                dim += action_dim
            else:
                i = layout.index(name)
                if i in angles:
                    flush()
                    self.parts.append(("angle", i))
                    dim += 2
                else:
                    raw.append(i)
                    dim += 1
        flush()
        self.dim = dim

    def __call__(self, s: Tensor, a: Tensor, sym: Tensor | None) -> Tensor:
        cols = []
        for kind, arg in self.parts:
            if kind == "raw":
                cols.append(s[:, arg])
            elif kind == "angle":
                cols.append(torch.stack([torch.sin(s[:, arg]), torch.cos(s[:, arg])], dim=1))
            elif kind == "action":
                cols.append(a)
            else:
                if sym is None:
                    raise ValueError("this model reads the situation symbol: pass symbols")
                cols.append(sym)
        return torch.cat(cols, dim=1)


class StateDeltas:
    """The change ``s'[names] - s[names]`` of some state entries, angle changes wrapped, and
    its inverse :meth:`advance` (how a predicted change moves a state)."""

    def __init__(
        self, layout: StateLayout, names: Sequence[str], device: str | torch.device = "cpu"
    ):
        angles = set(layout.angles)
        idx = layout.indices(*names)
        self.index = torch.tensor(idx, dtype=torch.long, device=device)
        self.is_angle = torch.tensor([i in angles for i in idx], device=device)

    def __call__(self, s: Tensor, s2: Tensor) -> Tensor:
        d = s2[:, self.index] - s[:, self.index]
        return torch.where(self.is_angle, wrap_angle(d), d)

    def advance(self, s: Tensor, delta: Tensor) -> Tensor:
        """``s[names] + delta`` with angles wrapped to ``[-pi, pi)`` (the named entries only)."""
        new = s[:, self.index] + delta
        return torch.where(self.is_angle, wrap_angle(new), new)
