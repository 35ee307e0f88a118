"""Network inputs and targets: the column plan, angle handling, row checks, normalizers."""

import math

import numpy as np
import pytest
import torch

from sa_agents.pets.inputs import (
    InputFeatures,
    StateDeltas,
    as_rows,
    column_stats,
    safe_std,
    wrap_angle,
)
from sa_envs.core.state import GROUND_STATE_LAYOUT as LAYOUT


def test_features_follow_the_input_order_with_angles_as_sin_cos():
    f = InputFeatures(("symbol", "x", "vx", "yaw", "action"), LAYOUT, action_dim=2, symbol_dim=3)
    assert f.dim == 3 + 1 + 1 + 2 + 2
    s = torch.arange(12, dtype=torch.float32)[None] / 10  # x = 0, yaw = 0.5, vx = 0.6
    a, sym = torch.tensor([[7.0, 8.0]]), torch.tensor([[1.0, 2.0, 3.0]])
    expect = [1, 2, 3, 0.0, 0.6, math.sin(0.5), math.cos(0.5), 7, 8]
    torch.testing.assert_close(f(s, a, sym)[0], torch.tensor(expect))
    with pytest.raises(ValueError, match="symbol"):
        f(s, a, None)
    assert InputFeatures((), LAYOUT, 2, 0).dim == 0


def test_state_deltas_wrap_angles_and_advance_inverts_them():
    d = StateDeltas(LAYOUT, ("x", "yaw"))
    s = torch.zeros(2, 12)
    s2 = torch.zeros(2, 12)
    s[:, 5], s2[:, 5] = math.pi - 0.1, -math.pi + 0.1  # +0.2 across the +-pi seam
    s2[:, 0] = torch.tensor([1.5, -2.0])
    delta = d(s, s2)
    torch.testing.assert_close(delta, torch.tensor([[1.5, 0.2], [-2.0, 0.2]]))
    torch.testing.assert_close(d.advance(s, delta), s2[:, [0, 5]])
    torch.testing.assert_close(wrap_angle(torch.tensor([math.pi, -math.pi, 3 * math.pi / 2])),
                               torch.tensor([-math.pi, -math.pi, -math.pi / 2]))  # fmt: skip


def test_as_rows_checks_shape_and_finiteness():
    assert as_rows(np.arange(3.0), 1, "v").shape == (3, 1)
    assert as_rows(np.zeros((4, 2)), 2, "a").dtype == torch.float32
    with pytest.raises(ValueError, match=r"states must be \[N, 12\]"):
        as_rows(np.zeros((4, 11)), 12, "states")
    with pytest.raises(ValueError, match="non-finite"):
        as_rows(np.array([[np.inf, 0.0]]), 2, "a")


def test_normalizer_stats_give_constant_columns_unit_scale():
    x = torch.tensor([[1.0, 5.0, 0.0], [3.0, 5.0, 1e-8]])
    mean, std = column_stats(x)
    torch.testing.assert_close(mean, torch.tensor([2.0, 5.0, 5e-9]))
    torch.testing.assert_close(std, torch.tensor([1.0, 1.0, 1.0]))  # population std of col 0
    torch.testing.assert_close(safe_std(torch.tensor([[0.0, 2.0], [4.0, 2.0]])),
                               torch.tensor([2.0, 1.0]))  # fmt: skip
    torch.testing.assert_close(safe_std(torch.tensor([[3.0, 4.0]])), torch.tensor([1.0, 1.0]))
