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
        return self.split_head(self.head(h))

    def split_head(self, out: Tensor) -> tuple[Tensor, Tensor]:
        """The head's output ``[..., 2 out]`` -> mean and soft-bounded log-variance."""
        mean, raw = out[..., : self.out_dim], out[..., self.out_dim :]
        logvar = self.max_logvar - F.softplus(self.max_logvar - raw)
        logvar = self.min_logvar + F.softplus(logvar - self.min_logvar)
        return mean, logvar

    def bound_penalty(self) -> Tensor:
        """``sum(max_logvar) - sum(min_logvar)``: added (times a small coefficient) to the loss."""
        return self.max_logvar.sum() - self.min_logvar.sum()


class GroupedForward:
    """:meth:`ProbabilisticEnsemble.forward` on a padded member batch, buffers allocated once.

    The rows live in the padded layout of the planner's trajectory sampling: member ``k``'s
    ``counts[k]`` candidates are rows ``k * C, ..., k * C + counts[k] - 1`` of
    :attr:`input` ``[members * C, in]``, ``C = max(counts)`` (:attr:`index`: the row of each
    candidate when they are listed member by member); the other rows are padding. The caller
    writes the inputs into :attr:`input` and calls the object; mean and log-variance come
    back ``[members * C, out]`` in the same layout. Weights, buffers and the split are fixed
    at construction (once per rollout):

    - ``"mlp"``: one ``baddbmm`` per layer on the whole padded batch into its buffer, LeakyReLU
      in place: the operations of :meth:`ProbabilisticEnsemble.forward`, so the numbers are
      the same to the bit (tested).
    - ``"resmlp"``: the body and the head run per member on its own rows only (the 1024-wide
      layers are most of the cost, and the padding ~10 % of the rows at a population of
      1024). Within float32 rounding of the padded forward, not to the bit: MKL blocks a
      1024-wide matmul by its number of rows, so a member's rows alone round differently
      from the same rows in the padded batch (~1 ulp; plans differ by ~1e-7).

    ``matmul_dtype=torch.bfloat16`` runs the wide layers' matmuls (both sides >=
    :data:`BF16_MIN_WIDTH`: the hidden layers) in bf16 and everything else (the narrow input
    and head layers, activations, LayerNorm, the log-variance bounds) in float32: plans
    1.5-2x faster on a CPU with bf16 units (AVX512-BF16, AMX) or a GPU, numbers that differ
    by the bf16 rounding (``benchmarks/planner_speed.py`` measures the plans' difference).

    The log-variance bounds are always computed on the whole padded head output, the memory
    layout of the padded forward (a vectorized ``softplus`` rounds differently from its
    scalar tail, so the layout matters to the last bit).
    """

    def __init__(
        self,
        net: ProbabilisticEnsemble,
        counts: list[int],
        device: torch.device | str = "cpu",
        matmul_dtype: torch.dtype = torch.float32,
    ):
        if len(counts) != net.members or min(counts) < 0 or sum(counts) < 1:
            raise ValueError(f"need {net.members} non-negative counts, got {counts}")
        if matmul_dtype not in MATMUL_DTYPES.values():
            raise ValueError(f"matmul_dtype must be float32 or bfloat16, got {matmul_dtype}")
        self.net = net
        m, c = net.members, max(int(n) for n in counts)
        self.shape = (m, c)
        self.blocks = [(k, k * c, k * c + int(n)) for k, n in enumerate(counts) if n]
        self.index = torch.cat([torch.arange(a, e) for _, a, e in self.blocks]).to(device)
        self.input = torch.zeros(m * c, net.in_dim, device=device)
        self.head_buf = torch.zeros(m, c, 2 * net.out_dim, device=device)
        self.layers: list[tuple[Tensor, Tensor, Tensor | None, Tensor]] = []
        if net.arch == "mlp":  # (weight, bias, cast input buffer or None, output buffer)
            h = self.input.view(m, c, -1)
            for layer in (*net.body, net.head):
                wide = min(layer.in_dim, layer.out_dim) >= BF16_MIN_WIDTH
                dt = matmul_dtype if wide else torch.float32
                w, b = layer.weight.detach().to(dt), layer.bias.detach().to(dt)
                cast = None if h.dtype == dt else torch.empty(h.shape, dtype=dt, device=device)
                out = (
                    self.head_buf
                    if layer is net.head
                    else torch.empty(m, c, layer.out_dim, dtype=dt, device=device)
                )
                self.layers.append((w, b, cast, out))
                h = out
        else:
            self.body_out = torch.zeros(m * c, net.head.in_dim, device=device)
            # the wide body layers' weights in ``matmul_dtype``, cast once per rollout
            self.low: dict[int, tuple[Tensor, Tensor]] = {}
            if matmul_dtype != torch.float32:
                for layer in (net.inp, *(fc for b in net.blocks for fc in (b.fc1, b.fc2))):
                    if min(layer.in_dim, layer.out_dim) >= BF16_MIN_WIDTH:
                        w, b = layer.weight.detach(), layer.bias.detach()
                        self.low[id(layer)] = (w.to(matmul_dtype), b.to(matmul_dtype))

    @torch.no_grad()
    def __call__(self) -> tuple[Tensor, Tensor]:
        """Mean and log-variance ``[members * C, out]`` of the rows in :attr:`input`."""
        net = self.net
        if net.arch == "mlp":
            h, last = self.input.view(*self.shape, -1), len(self.layers) - 1
            for i, (w, b, cast, out) in enumerate(self.layers):
                if cast is not None:
                    h = cast.copy_(h)
                torch.baddbmm(b, h, w, out=out)
                h = out if i == last else F.leaky_relu_(out)
        else:
            w, b = net.head.weight.detach(), net.head.bias.detach()
            self.head_buf.copy_(b.expand_as(self.head_buf))
            flat_head = self.head_buf.view(-1, self.head_buf.shape[2])
            for k, a, e in self.blocks:
                rows = self.body_out[a:e]
                rows.copy_(self._resmlp_body(k, self.input[a:e]))
                _addmm_(flat_head[a:e], rows, w[k], b[k, 0])
        n, out = net.out_dim, self.head_buf  # split_head's operations, parameters detached
        mean, raw = out[..., :n], out[..., n:]
        hi, lo = net.max_logvar.detach(), net.min_logvar.detach()
        logvar = hi - F.softplus(hi - raw)
        logvar = lo + F.softplus(logvar - lo)
        return mean.reshape(-1, n), logvar.reshape(-1, n)

    def _resmlp_body(self, k: int, x: Tensor) -> Tensor:
        """Member ``k``'s hidden layers of the ``"resmlp"`` network on its rows ``x``."""
        net = self.net

        def lin(layer: BatchedLinear, h: Tensor) -> Tensor:
            low = self.low.get(id(layer))
            if low is not None:  # bf16 matmul, float32 around it
                return torch.addmm(low[1][k, 0], h.to(low[0].dtype), low[0][k]).to(h.dtype)
            out = layer.bias.detach()[k].expand(h.shape[0], -1).clone()
            return _addmm_(out, h, layer.weight.detach()[k], layer.bias.detach()[k, 0])

        def norm(layer: BatchedLayerNorm, h: Tensor) -> Tensor:
            return F.layer_norm(h, (layer.dim,), eps=layer.eps) * layer.weight[k] + layer.bias[k]

        h = F.mish(norm(net.inp_norm, lin(net.inp, x)))
        for blk in net.blocks:
            z = lin(blk.fc1, F.mish(norm(blk.norm1, h)))
            h = h + lin(blk.fc2, F.mish(norm(blk.norm2, z)))
        return h


def _addmm_(out: Tensor, x: Tensor, w: Tensor, bias: Tensor) -> Tensor:
    """``out += x @ w`` (``out`` holds the bias), as a batched matmul of many rows rounds it
    (one row alone takes a matrix-vector kernel that rounds differently: done as two)."""
    if x.shape[0] > 1:
        return out.addmm_(x, w)
    return out.copy_(torch.addmm(bias, x.expand(2, -1), w)[:1])


#: Layers narrower than this stay float32 under ``matmul_dtype=torch.bfloat16`` (small
#: ones take slow bf16 kernels).
BF16_MIN_WIDTH = 64

#: The precisions of the wide layers' matmuls while planning, by name
#: (``MPPIConfig.matmul_dtype``, ``EnsembleDynamics``, :class:`GroupedForward`).
MATMUL_DTYPES = {"float32": torch.float32, "bfloat16": torch.bfloat16}
