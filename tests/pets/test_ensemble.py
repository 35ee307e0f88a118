"""Batched ensemble layers (the loss itself is tested in test_trainer.py)."""

import pytest
import torch
from torch import nn

from sa_agents.pets.ensemble import BatchedLinear, ProbabilisticEnsemble
from sa_agents.pets.trainer import gaussian_nll
from sa_agents.util import single_thread


@pytest.mark.parametrize("arch", ["mlp", "resmlp"])
def test_shapes_and_logvar_bounds(arch):
    net = ProbabilisticEnsemble(7, 3, members=4, arch=arch, hidden=32)
    mean, logvar = net(torch.randn(4, 11, 7) * 100)
    assert mean.shape == logvar.shape == (4, 11, 3)
    assert torch.all(logvar <= net.max_logvar + 1e-3)
    assert torch.all(logvar >= net.min_logvar - 1e-3)
    with pytest.raises(ValueError):
        net(torch.randn(3, 11, 7))
    with pytest.raises(ValueError):
        ProbabilisticEnsemble(7, 3, arch="transformer")


def test_batched_linear_equals_per_member_linear():
    torch.manual_seed(0)
    layer = BatchedLinear(3, 5, 4)
    x = torch.randn(3, 8, 5)
    y = layer(x)
    for m in range(3):
        ref = nn.Linear(5, 4)
        with torch.no_grad():
            ref.weight.copy_(layer.weight[m].T)
            ref.bias.copy_(layer.bias[m, 0])
        torch.testing.assert_close(y[m], ref(x[m]))


def test_members_are_initialised_differently():
    layer = BatchedLinear(2, 5, 4)
    assert not torch.allclose(layer.weight[0], layer.weight[1])


@pytest.mark.parametrize("arch", ["mlp", "resmlp"])
def test_nll_decreases_on_toy_problem(arch):
    torch.manual_seed(0)
    x = torch.rand(256, 2) * 4 - 2
    y = torch.stack([torch.sin(x[:, 0]) * x[:, 1], x[:, 0] ** 2], 1) + 0.05 * torch.randn(256, 2)
    net = ProbabilisticEnsemble(2, 2, members=3, arch=arch, hidden=32)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    X = x.expand(3, -1, -1)

    def loss():
        return gaussian_nll(*net(X), y)

    with single_thread():  # two threads are 10-30x slower on these small matmuls
        first = float(loss())
        for _ in range(300):
            opt.zero_grad()
            (loss() + 0.01 * net.bound_penalty()).backward()
            opt.step()
        last = float(loss())
    assert last < first - 1.0
    assert last < -1.0  # noise std 0.05 -> well below a unit-variance fit
