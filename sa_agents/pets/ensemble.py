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
    """:meth:`ProbabilisticEnsemble.forward` on rows grouped by member, without padding.

    Row block ``k`` (``counts[k]`` consecutive rows) goes through member ``k``: each layer is
    one ``addmm`` per member on its own rows, into buffers allocated (and sliced) once, so the
    hidden layers run on the rows there are, not on a padded ``[members, max_count, in]``
    batch (~10 % wasted rows at a population of 500), and nothing is gathered or scattered
    per call. The caller writes the inputs into :attr:`input` ``[rows, in]`` and calls the
    object. Only the head writes into a padded ``[members, max_count, 2 out]`` buffer: the
    soft-bounded log-variance is then computed on the memory layout of
    :meth:`ProbabilisticEnsemble.forward` on the padded batch (a vectorized ``softplus``
    rounds differently from its scalar tail, so the layout matters to the last bit). Weights
    and the row split are fixed at construction (once per rollout).

    In ``float32`` the numbers are those of :meth:`ProbabilisticEnsemble.forward` on the
    padded batch to the bit (tested; for ``"resmlp"`` when ``hidden`` is a multiple of 32,
    else to the rounding of ``mish``). ``matmul_dtype=torch.bfloat16`` (``"mlp"`` only) runs
    the wide layers (both sides >= :data:`BF16_MIN_WIDTH`) in bf16: faster on a CPU with
    bf16 units, numbers that differ by the rounding.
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
        if matmul_dtype not in (torch.float32, torch.bfloat16):
            raise ValueError(f"matmul_dtype must be float32 or bfloat16, got {matmul_dtype}")
        if matmul_dtype != torch.float32 and net.arch != "mlp":
            raise ValueError(f"matmul_dtype {matmul_dtype} needs the 'mlp' network")
        self.net, self.rows = net, int(sum(counts))
        self.blocks: list[tuple[int, int, int]] = []  # (member, first row, end row)
        start = 0
        for k, c in enumerate(counts):
            if c:
                self.blocks.append((k, start, start + int(c)))
            start += int(c)
        self.input = torch.empty(self.rows, net.in_dim, device=device)
        m, c_max = net.members, max(counts)
        self.head_buf = torch.empty(m, c_max, 2 * net.out_dim, device=device)
        sizes = [int(c) for c in counts]
        used = [k for k, c in enumerate(sizes) if c]
        # member k's rows of the padded head batch: every other piece of this split
        padded = [n for c in sizes for n in (c, c_max - c)]
        member = torch.repeat_interleave(  # the member of each row
            torch.arange(m, device=device), torch.tensor(sizes, device=device)
        )
        # per layer: its input, that input cast to the layer's dtype, the output, each
        # output row's bias (copied in before the matmuls: what addmm(bias, x, w) does
        # first, here once for all members), the bias and per member (k, x, w, out) views
        self.layers: list[tuple[Tensor, Tensor, Tensor, Tensor, Tensor, list]] = []
        h = (
            self.input
            if net.arch == "mlp"
            else torch.empty(self.rows, net.head.in_dim, device=device)
        )
        layers = (*net.body, net.head) if net.arch == "mlp" else (net.head,)
        for i, layer in enumerate(layers):
            last = i == len(layers) - 1
            wide = min(layer.in_dim, layer.out_dim) >= BF16_MIN_WIDTH
            dt = matmul_dtype if wide else torch.float32
            w, b = layer.weight.detach().to(dt), layer.bias.detach().to(dt)[:, 0]
            x = (
                h
                if h.dtype == dt
                else torch.empty(self.rows, layer.in_dim, dtype=dt, device=device)
            )
            if last:  # the padded head batch
                out, bias = self.head_buf, b[:, None].expand(m, c_max, -1).contiguous()
                outs = out.view(m * c_max, -1).split(padded)[::2]
            else:
                out = torch.empty(self.rows, layer.out_dim, dtype=dt, device=device)
                bias = b.index_select(0, member)
                outs = out.split(sizes)
            xs, ws = x.split(sizes), w.unbind(0)
            views = [(k, xs[k], ws[k], outs[k]) for k in used]
            self.layers.append((h, x, out, bias, b, views))
            h = out
        self.gather = torch.cat(  # row of each (grouped) candidate in the padded head batch
            [k * c_max + torch.arange(sizes[k]) for k in used]
        ).to(device)

    @torch.no_grad()
    def __call__(self) -> tuple[Tensor, Tensor]:
        """Mean and log-variance ``[rows, out]`` of the rows in :attr:`input` (no autograd)."""
        if self.net.arch != "mlp":
            for k, a, e in self.blocks:
                self.layers[-1][1][a:e] = self._resmlp_body(k, self.input[a:e])
        last = len(self.layers) - 1
        for i, (h, x, out, bias, b, views) in enumerate(self.layers):
            if x is not h:
                x.copy_(h)
            out.copy_(bias)
            for k, xk, wk, ok in views:
                if xk.shape[0] > 1:
                    ok.addmm_(xk, wk)
                else:  # one row takes a matrix-vector kernel that rounds differently
                    ok.copy_(torch.addmm(b[k], xk.expand(2, -1), wk)[:1])
            if i < last:
                F.leaky_relu_(out)
        mean, logvar = self.net.split_head(self.head_buf)
        n = self.net.out_dim
        mean = mean.reshape(-1, n).index_select(0, self.gather)
        logvar = logvar.reshape(-1, n).index_select(0, self.gather)
        return mean, logvar

    def _resmlp_body(self, k: int, x: Tensor) -> Tensor:
        """Member ``k``'s hidden layers of the ``"resmlp"`` network on its rows ``x``."""
        net = self.net

        def lin(layer: BatchedLinear, h: Tensor) -> Tensor:
            out = torch.empty(h.shape[0], layer.out_dim, dtype=h.dtype, device=h.device)
            return _addmm(layer.bias[k, 0], h, layer.weight[k], out)

        def norm(layer: BatchedLayerNorm, h: Tensor) -> Tensor:
            return F.layer_norm(h, (layer.dim,), eps=layer.eps) * layer.weight[k] + layer.bias[k]

        h = F.mish(norm(net.inp_norm, lin(net.inp, x)))
        for blk in net.blocks:
            z = lin(blk.fc1, F.mish(norm(blk.norm1, h)))
            h = h + lin(blk.fc2, F.mish(norm(blk.norm2, z)))
        return h


def _addmm(bias: Tensor, x: Tensor, w: Tensor, out: Tensor) -> Tensor:
    """``out = bias + x @ w`` with the rounding of a batched matmul of many rows (one row
    alone takes a matrix-vector kernel that rounds differently: it is computed as two)."""
    if x.shape[0] > 1:
        return torch.addmm(bias, x, w, out=out)
    out.copy_(torch.addmm(bias, x.expand(2, -1), w)[:1])
    return out


#: Layers narrower than this stay float32 under ``matmul_dtype=torch.bfloat16`` (small
#: ones take slow bf16 kernels).
BF16_MIN_WIDTH = 64
