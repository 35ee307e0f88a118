"""CaDM baseline (Lee et al. 2020, "Context-aware Dynamics Model for Generalization in
Model-Based Reinforcement Learning").

A context encoder reads the current episode's past ``K = 10`` (state change, action) pairs
and outputs a 10-D context; the forward model is the PETS probabilistic ensemble with the
context appended to its inputs (Gaussian NLL), and a backward model predicts the previous
state from the next state, the action and the same context (MSE, weight 0.5). The backward
loss is CaDM's device for making the context about the *dynamics* (it must explain the step
in both directions) rather than about the particular states visited. Everything is trained
jointly; when planning the context is held constant over the MPPI horizon. Simplification:
one-step prediction losses only (the paper also sums multi-step future losses).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import gymnasium as gym
import torch
from torch import Tensor, nn

from baselines.context_agent import ContextAgent, ContextModel, make_context_agent
from sa_agents.pets.mppi import MPPIConfig
from sa_agents.pets.spec import ModelSpec
from sa_agents.pets.trainer import AuxLoss, Prediction
from sa_envs.core.state import StateLayout


def _mlp(n_in: int, hidden: tuple[int, ...], n_out: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(n_in, h), nn.ReLU()]
        n_in = h
    layers.append(nn.Linear(n_in, n_out))
    return nn.Sequential(*layers)


class CaDMModel(ContextModel):
    """Forward ensemble + backward model sharing a context encoder over ``K`` past steps.

    Args:
        spec, layout, action_dim, seed, device: as :class:`ContextModel`.
        window: past transitions ``K`` the encoder reads (10).
        context_dim: context size (10).
        encoder_hidden: hidden widths of the encoder MLP (over the flattened window, each
            slot's features plus a "present" flag, most recent last).
        backward_hidden: hidden widths of the backward model.
        backward_weight: weight of the backward MSE in the joint loss (0.5).
    """

    align = "right"  # slot k always means "k steps before the last": an MLP can use that

    def __init__(
        self,
        spec: ModelSpec,
        layout: StateLayout,
        action_dim: int,
        window: int = 10,
        context_dim: int = 10,
        encoder_hidden: tuple[int, ...] = (200, 200),
        backward_hidden: tuple[int, ...] = (200, 200),
        backward_weight: float = 0.5,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ):
        self.encoder_hidden = tuple(int(h) for h in encoder_hidden)
        self.backward_hidden = tuple(int(h) for h in backward_hidden)
        self.backward_weight = float(backward_weight)
        super().__init__(spec, layout, action_dim, window, context_dim, ("action",), seed, device)

    def _config(self) -> dict:
        return {
            "window": self.window,
            "context_dim": self.context_dim,
            "encoder_hidden": list(self.encoder_hidden),
            "backward_hidden": list(self.backward_hidden),
            "backward_weight": self.backward_weight,
        }

    def _new_nets(self) -> nn.ModuleDict:
        enc_in = self.window * (self.history_dim + 1)
        n_in, n_out = self.base.features.dim, len(self.spec.targets)
        return nn.ModuleDict(
            {
                "encoder": _mlp(enc_in, self.encoder_hidden, self.context_dim),
                "backward": _mlp(n_in, self.backward_hidden, n_out),
            }
        )

    def _encode(self, windows: Tensor, lengths: Tensor) -> Tensor:
        R, W, _ = windows.shape
        slots = torch.arange(W, device=windows.device)
        present = (slots[None, :] >= W - lengths[:, None]).to(windows.dtype)
        x = torch.cat([windows, present[..., None]], dim=2).reshape(R, -1)
        return self.nets["encoder"](x)

    def _aux_losses(self, data: dict[str, Tensor]) -> list[AuxLoss]:
        """The backward model's MSE, weight :attr:`backward_weight`."""
        return [AuxLoss("backward", self.backward_weight, partial(self._backward_mse, data))]

    def _backward_mse(self, data: dict[str, Tensor], rows: Tensor, pred: Prediction) -> Tensor:
        """``(s', a, c) -> s - s'`` (normalized: the negated forward target), ``c`` the
        minibatch's contexts from the forward pass."""
        xin = torch.cat([pred.extra, data["x2n"][rows, self.context_dim :]], dim=1)
        return ((self.nets["backward"](xin) + data["yn"][rows]) ** 2).mean()


def make_cadm_agent(
    env: gym.Env,
    seed: int = 0,
    planner: MPPIConfig | str = "cpu",
    device: str | torch.device = "cpu",
    progress: bool = False,
    metrics_csv: str | Path | None = None,
    **model_kw,
) -> ContextAgent:
    """CaDM agent on the env's PETS input set (``ModelSpec.ground_pets`` / ``quadx_pets``).

    ``model_kw``: :class:`ModelSpec` fields (``hidden``, ``members``, ``max_epochs``, ...) and
    :class:`CaDMModel` arguments (``window``, ``context_dim``, ``encoder_hidden``, ...).
    """
    return make_context_agent(
        CaDMModel, env, seed, planner, device, progress, metrics_csv, **model_kw
    )
