"""Probabilistic ensemble of Gaussian networks, all members in one batched matmul.

Why batched: PETS-style planning evaluates every ensemble member on thousands of candidate
states per step, and a Python loop over ``m`` small ``nn.Linear`` modules is dominated by
dispatch overhead. Here every layer holds weights ``[members, in, out]`` and one
``torch.baddbmm`` runs all members; the input is always ``[members, batch, in]``.

Each member outputs a mean and a log-variance. The log-variance is soft-bounded between a
learnable ``min_logvar`` and ``max_logvar`` (Chua et al. 2018, PETS), which keeps the variance
from collapsing to zero on training points or blowing up off-distribution; a small penalty
``bound_coef * (sum(max_logvar) - sum(min_logvar))`` (:meth:`ProbabilisticEnsemble.bound_penalty`)
keeps the bounds tight. The training loss and loop are :mod:`sa_agents.pets.trainer`.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

ARCHS = ("mlp", "resmlp")


class BatchedLinear(nn.Module):
    """``members`` independent linear layers: ``y[m] = x[m] @ W[m] + b[m]``.

    Initialised like ``nn.Linear`` (uniform in ``+-1/sqrt(in)``), independently per member,
    so an ensemble starts diverse.
    """

    def __init__(self, members: int, in_dim: int, out_dim: int):
        super().__init__()
        self.members, self.in_dim, self.out_dim = int(members), int(in_dim), int(out_dim)
        bound = 1.0 / math.sqrt(self.in_dim)
        self.weight = nn.Parameter(torch.empty(members, in_dim, out_dim).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, out_dim).uniform_(-bound, bound))

    def forward(self, x: Tensor) -> Tensor:
        return torch.baddbmm(self.bias, x, self.weight)

    def extra_repr(self) -> str:
        return f"members={self.members}, in={self.in_dim}, out={self.out_dim}"


class BatchedLayerNorm(nn.Module):
    """LayerNorm over the feature axis with a separate affine transform per member."""

    def __init__(self, members: int, dim: int, eps: float = 1e-5):
        super().__init__()
        self.dim, self.eps = int(dim), float(eps)
        self.weight = nn.Parameter(torch.ones(members, 1, dim))
        self.bias = nn.Parameter(torch.zeros(members, 1, dim))

    def forward(self, x: Tensor) -> Tensor:
        return F.layer_norm(x, (self.dim,), eps=self.eps) * self.weight + self.bias


class _ResBlock(nn.Module):
    """``h + Linear(Mish(LN(Linear(Mish(LN(h))))))``: pre-norm residual block of two layers."""

    def __init__(self, members: int, dim: int):
        super().__init__()
        self.norm1 = BatchedLayerNorm(members, dim)
        self.fc1 = BatchedLinear(members, dim, dim)
        self.norm2 = BatchedLayerNorm(members, dim)
        self.fc2 = BatchedLinear(members, dim, dim)

    def forward(self, h: Tensor) -> Tensor:
        z = self.fc1(F.mish(self.norm1(h)))
        return h + self.fc2(F.mish(self.norm2(z)))


class ProbabilisticEnsemble(nn.Module):
    """``members`` Gaussian networks ``x -> (mean, logvar)`` evaluated together.

    Args:
        in_dim, out_dim: input and output sizes (normalization is the caller's job).
        members: ensemble size.
        arch: ``"mlp"`` (the paper's ground robot: 3 hidden layers of ``hidden`` with
            LeakyReLU) or ``"resmlp"`` (the paper's quadrotor: linear to ``hidden`` (1024 in
            the paper), LayerNorm, Mish, two residual blocks of two LayerNorm+Mish+linear
            layers, projection).
        hidden: hidden width.
        layers: hidden layers of the ``"mlp"`` arch.
        init_max_logvar, init_min_logvar: initial soft bounds (PETS uses 0.5 and -10).
    """

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        members: int = 5,
        arch: str = "mlp",
        hidden: int = 200,
        layers: int = 3,
        init_max_logvar: float = 0.5,
        init_min_logvar: float = -10.0,
    ):
        super().__init__()
        if arch not in ARCHS:
            raise ValueError(f"arch must be one of {ARCHS}, got {arch!r}")
        if min(in_dim, out_dim, members, hidden, layers) < 1:
            raise ValueError("in_dim, out_dim, members, hidden and layers must be >= 1")
        self.in_dim, self.out_dim, self.members = int(in_dim), int(out_dim), int(members)
        self.arch = arch
        m = self.members
        if arch == "mlp":
            dims = [in_dim] + [hidden] * layers
            pairs = zip(dims[:-1], dims[1:], strict=True)
            self.body = nn.ModuleList(BatchedLinear(m, a, b) for a, b in pairs)
        else:
            self.inp = BatchedLinear(m, in_dim, hidden)
            self.inp_norm = BatchedLayerNorm(m, hidden)
            self.blocks = nn.ModuleList([_ResBlock(m, hidden), _ResBlock(m, hidden)])
        self.head = BatchedLinear(m, hidden, 2 * out_dim)
        self.max_logvar = nn.Parameter(torch.full((1, 1, out_dim), float(init_max_logvar)))
        self.min_logvar = nn.Parameter(torch.full((1, 1, out_dim), float(init_min_logvar)))

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """``x`` ``[members, batch, in]`` -> mean and soft-bounded log-variance ``[M, B, out]``."""
        if x.ndim != 3 or x.shape[0] != self.members or x.shape[2] != self.in_dim:
            raise ValueError(
                f"expected input [{self.members}, batch, {self.in_dim}], got {tuple(x.shape)}"
            )
        if self.arch == "mlp":
            h = x
            for layer in self.body:
                h = F.leaky_relu(layer(h))
        else:
            h = F.mish(self.inp_norm(self.inp(x)))
            for block in self.blocks:
                h = block(h)
        out = self.head(h)
        mean, raw = out[..., : self.out_dim], out[..., self.out_dim :]
        logvar = self.max_logvar - F.softplus(self.max_logvar - raw)
        logvar = self.min_logvar + F.softplus(logvar - self.min_logvar)
        return mean, logvar

    def bound_penalty(self) -> Tensor:
        """``sum(max_logvar) - sum(min_logvar)``: added (times a small coefficient) to the loss."""
        return self.max_logvar.sum() - self.min_logvar.sum()
