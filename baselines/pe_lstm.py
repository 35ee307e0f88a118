"""PE+LSTM baseline: an LSTM over the last ``W`` transitions gives the ensemble its context.

The recurrent-context baseline of the paper's comparison: instead of a situation symbol from
an explicit identifier, an LSTM reads the current episode's last ``W = 50`` transitions (each
as sin/cos orientation, velocities, action and state change, normalized) and its final
hidden state (32-D) is concatenated to the PETS ensemble's inputs. LSTM and ensemble are
trained jointly on the ensemble's Gaussian NLL, so the LSTM learns whatever summary of the
recent past predicts the next step best. Windows never cross episodes; shorter histories
are packed (no padding is ever read) and an empty history gives the zero context.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import torch
from torch import Tensor, nn
from torch.nn.utils.rnn import pack_padded_sequence

from baselines.context_agent import ContextAgent, ContextModel, make_context_agent
from sa_agents.pets.mppi import MPPIConfig
from sa_agents.pets.spec import ModelSpec
from sa_envs.core.state import StateLayout

#: Per-transition LSTM features besides the state change: orientation (sin, cos),
#: velocities, action. Positions are left out (the context should not be the map).
HISTORY_INPUTS = ("roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz", "action")


class PELSTMModel(ContextModel):
    """Probabilistic ensemble conditioned on an LSTM summary of the recent transitions.

    Args:
        spec, layout, action_dim, seed, device: as :class:`ContextModel`.
        window: transitions the LSTM reads (paper setting 50).
        lstm_hidden: LSTM width = context size (32).
        lstm_layers: stacked LSTM layers.
        history_inputs: per-transition features besides the state change.
    """

    align = "left"  # packed sequences: oldest first, padding last

    def __init__(
        self,
        spec: ModelSpec,
        layout: StateLayout,
        action_dim: int,
        window: int = 50,
        lstm_hidden: int = 32,
        lstm_layers: int = 1,
        history_inputs: tuple[str, ...] = HISTORY_INPUTS,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ):
        self.lstm_hidden, self.lstm_layers = int(lstm_hidden), int(lstm_layers)
        inputs = tuple(n for n in history_inputs if n == "action" or n in layout.names)
        super().__init__(spec, layout, action_dim, window, self.lstm_hidden, inputs, seed, device)

    def _config(self) -> dict:
        return {
            "window": self.window,
            "lstm_hidden": self.lstm_hidden,
            "lstm_layers": self.lstm_layers,
            "history_inputs": list(self.history_inputs),
        }

    def _new_nets(self) -> nn.ModuleDict:
        lstm = nn.LSTM(self.history_dim, self.lstm_hidden, self.lstm_layers, batch_first=True)
        return nn.ModuleDict({"encoder": lstm})

    def _encode(self, windows: Tensor, lengths: Tensor) -> Tensor:
        """Final hidden state; full windows run unpacked (packing was measured 5x slower on
        CPU), shorter ones packed, empty ones get zeros."""
        lstm = self.nets["encoder"]
        out = windows.new_zeros(windows.shape[0], self.lstm_hidden)
        full = lengths == windows.shape[1]
        part = (lengths > 0) & ~full
        if bool(full.any()):
            out[full] = lstm(windows[full])[1][0][-1]
        if bool(part.any()):
            packed = pack_padded_sequence(
                windows[part], lengths[part].cpu(), batch_first=True, enforce_sorted=False
            )
            out[part] = lstm(packed)[1][0][-1]
        return out


def make_pe_lstm_agent(
    env: gym.Env,
    seed: int = 0,
    planner: MPPIConfig | str = "cpu",
    device: str | torch.device = "cpu",
    progress: bool = False,
    metrics_csv: str | Path | None = None,
    **model_kw,
) -> ContextAgent:
    """PE+LSTM agent on the env's PETS input set (``ModelSpec.ground_pets`` / ``quadx_pets``).

    ``model_kw``: :class:`ModelSpec` fields (``hidden``, ``members``, ``max_epochs``,
    ``patience``, ``arch``, ...) and :class:`PELSTMModel` arguments (``window``,
    ``lstm_hidden``, ...); e.g. ``hidden=32, members=2, max_epochs=3, window=10`` for a smoke
    run.
    """
    return make_context_agent(
        PELSTMModel, env, seed, planner, device, progress, metrics_csv, **model_kw
    )
