"""Learned-context baselines (PE+LSTM, CaDM): the shared model machinery and the agent.

Both baselines replace SA-PETS's situation symbol with a context vector that a network
infers from the current episode's recent transitions, and plan through the *same* MPPI and
agent loop as SA-PETS. So the comparison isolates the model: :class:`ContextModel` wraps a
:class:`~sa_agents.pets.model.DynamicsModel` whose spec is the PETS input set with the context
in the ``"symbol"`` slot (first input column), and reuses its features and normalizers
(:mod:`sa_agents.pets.inputs`), ensemble, trainer (:class:`~sa_agents.pets.trainer.
EnsembleTrainer`), batched :meth:`~sa_agents.pets.model.DynamicsModel.step` and ``evaluate``.
Subclasses only supply the context encoder (and, for CaDM, an auxiliary loss).

Context at time ``t`` is computed from the transitions ``t - W .. t - 1`` of the same episode
(never across episode boundaries, zero-padded and masked when fewer exist), both in training
and in the agent, and is held constant over the MPPI horizon.
"""

from __future__ import annotations

from collections import deque
from dataclasses import fields, replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor, nn

from sa_agents.pets.agent import AgentConfig, SAPETSAgent, mean_next_state
from sa_agents.pets.buffer import TransitionDataset
from sa_agents.pets.dynamics import EnsembleDynamics
from sa_agents.pets.inputs import InputFeatures, StateDeltas, as_rows, column_stats
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.mppi import MPPIConfig
from sa_agents.pets.spec import ModelSpec
from sa_agents.pets.trainer import AuxLoss, EnsembleTrainer, Prediction
from sa_agents.util import single_thread
from sa_envs.core.platform import platform_of
from sa_envs.core.state import StateLayout

FORMAT = "baselines.context_model"
VERSION = 1

_SPEC_FIELDS = {f.name for f in fields(ModelSpec)} - {"inputs", "targets"}


def window_index(
    episodes: np.ndarray, window: int, align: str = "right"
) -> tuple[np.ndarray, np.ndarray]:
    """Rows of each row's causal history window, never crossing an episode boundary.

    Row ``i``'s history is the up to ``window`` rows right before it in the same run of
    equal ``episodes`` values (rows of an episode are contiguous and in time order, as in
    the replay buffer). Returns ``(index [N, window], lengths [N])`` with ``-1`` padding;
    ``align="right"`` puts the most recent transition in the last slot (padding first),
    ``"left"`` puts the oldest in slot 0 (padding last, as packed RNNs want).
    """
    ep = np.asarray(episodes).reshape(-1)
    n = ep.shape[0]
    rows = np.arange(n)
    new_run = np.ones(n, dtype=bool)
    new_run[1:] = ep[1:] != ep[:-1]
    start = np.maximum.accumulate(np.where(new_run, rows, 0)) if n else rows
    lengths = np.minimum(rows - start, window)
    slots = np.arange(window)
    if align == "right":
        idx = rows[:, None] - window + slots[None, :]
        valid = slots[None, :] >= window - lengths[:, None]
    elif align == "left":
        idx = rows[:, None] - lengths[:, None] + slots[None, :]
        valid = slots[None, :] < lengths[:, None]
    else:
        raise ValueError(f"align must be 'right' or 'left', got {align!r}")
    return np.where(valid, idx, -1).astype(np.int64), lengths.astype(np.int64)


def split_spec_kwargs(kw: dict) -> tuple[dict, dict]:
    """``(ModelSpec keyword arguments, the rest)`` so factories take one flat ``**kw``."""
    spec_kw = {k: v for k, v in kw.items() if k in _SPEC_FIELDS}
    return spec_kw, {k: v for k, v in kw.items() if k not in _SPEC_FIELDS}


def spec_for_env(env: gym.Env, **spec_kw) -> ModelSpec:
    """The PETS input set of the env's platform (the context is added by the model)."""
    return ModelSpec.preset(platform_of(env).model("pets"), **spec_kw)


class ContextModel:
    """Probabilistic ensemble ``(s, a, c) -> s' - s`` with a learned context ``c``.

    Args:
        spec: the PETS spec (inputs, targets, ensemble and training settings); a ``"symbol"``
            input is replaced by the context, which goes first.
        layout: the env's state layout.
        action_dim: action size.
        window: how many past transitions the encoder reads.
        context_dim: context size.
        history_inputs: per-transition encoder features besides the (wrapped) state change
            of every state entry: state names (angles as sin, cos) and/or ``"action"``.
        seed: seeds weights, split, bootstrap and minibatch order.
        device: torch device.

    Subclasses set ``align`` and implement :meth:`_new_nets` (a ``ModuleDict`` with at least
    ``"encoder"``) and :meth:`_encode`; optionally :meth:`_aux_losses`.
    """

    align = "right"

    def __init__(
        self,
        spec: ModelSpec,
        layout: StateLayout,
        action_dim: int,
        window: int,
        context_dim: int,
        history_inputs: tuple[str, ...],
        seed: int = 0,
        device: str | torch.device = "cpu",
    ):
        if window < 1 or context_dim < 1:
            raise ValueError("window and context_dim must be >= 1")
        self.spec = spec.without_symbol()
        self.layout, self.action_dim = layout, int(action_dim)
        self.window, self.context_dim = int(window), int(context_dim)
        self.history_inputs = tuple(history_inputs)
        self.seed, self.device = int(seed), torch.device(device)
        self.base = DynamicsModel(
            self.spec.with_symbol(), layout, action_dim, context_dim, seed, self.device
        )
        self._hist = InputFeatures(self.history_inputs, layout, self.action_dim, 0, self.device)
        self._state_change = StateDeltas(layout, layout.names, self.device)
        self.history_dim = self._hist.dim + layout.size
        self.hist_mean = torch.zeros(self.history_dim, device=self.device)
        self.hist_std = torch.ones(self.history_dim, device=self.device)
        self._fits = 0
        self.nets = self._seeded_nets(self.seed)
        self.fitted = False

    # ---------------------------------------------------------------- subclass hooks
    def _new_nets(self) -> nn.ModuleDict:
        raise NotImplementedError

    def _encode(self, windows: Tensor, lengths: Tensor) -> Tensor:
        """``windows [R, W, F]`` (normalized, zero-padded per :attr:`align`) -> ``[R, c]``."""
        raise NotImplementedError

    def _aux_losses(self, data: dict[str, Tensor]) -> list[AuxLoss]:
        """Extra training losses; ``data`` holds the normalized ``"xn"`` (inputs of ``s``),
        ``"x2n"`` (the same of ``s'``) and ``"yn"`` (targets) of every row, and each loss's
        ``fn`` gets the minibatch rows and the :class:`Prediction` (``extra``: the contexts)."""
        return []

    def _config(self) -> dict:
        """Constructor keyword arguments of the subclass (saved by :meth:`state_dict`)."""
        return {}

    # ---------------------------------------------------------------------- basics
    @property
    def members(self) -> int:
        return self.spec.members

    def _seeded_nets(self, seed: int) -> nn.ModuleDict:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed + 7919)
            return self._new_nets().to(self.device)

    def _history(self, s: Tensor, a: Tensor, s2: Tensor) -> Tensor:
        """Per-transition encoder features: ``history_inputs`` of ``s`` and ``s' - s``."""
        d = self._state_change(s, s2)
        if not self.history_inputs:
            return d
        return torch.cat([self._hist(s, a, None), d], dim=1)

    def _windows(self, hpad: Tensor, idx: Tensor, lengths: Tensor) -> Tensor:
        """Gather normalized history rows (``hpad``'s last row is the zero pad)."""
        return hpad[idx]

    def _tensors(self, dataset: TransitionDataset) -> tuple[Tensor, Tensor, Tensor]:
        return self._rows(dataset.states, dataset.actions, dataset.next_states)

    def _rows(self, states, actions, next_states) -> tuple[Tensor, Tensor, Tensor]:
        S, A, dev = self.layout.size, self.action_dim, self.device
        return (
            as_rows(np.reshape(states, (-1, S)), S, "states", dev),
            as_rows(np.reshape(actions, (-1, A)), A, "actions", dev),
            as_rows(np.reshape(next_states, (-1, S)), S, "next_states", dev),
        )

    def _padded_history(self, s: Tensor, a: Tensor, s2: Tensor) -> Tensor:
        hn = (self._history(s, a, s2) - self.hist_mean) / self.hist_std
        return torch.cat([hn, hn.new_zeros(1, hn.shape[1])], dim=0)

    def _index(self, episodes: np.ndarray, n: int) -> tuple[Tensor, Tensor]:
        idx, lengths = window_index(episodes, self.window, self.align)
        idx = np.where(idx < 0, n, idx)
        return (
            torch.as_tensor(idx, device=self.device),
            torch.as_tensor(lengths, device=self.device),
        )

    def _contexts(self, hpad: Tensor, idx: Tensor, lengths: Tensor, rows: Tensor) -> Tensor:
        return self._encode(self._windows(hpad, idx[rows], lengths[rows]), lengths[rows])

    # ---------------------------------------------------------------------- training
    def fit(
        self, dataset: TransitionDataset, val_fraction: float = 0.1, progress: bool = False
    ) -> dict:
        """Train encoder and ensemble jointly on ``dataset`` (fresh seeded weights each call).

        :meth:`EnsembleTrainer.fit` on the Gaussian NLL of the normalized target deltas (plus
        the ensemble's log-variance bound penalty and the subclass's auxiliary losses), with
        the ``"counts"`` bootstrap: each member's loss weights the rows by its own bootstrap
        resample of the training rows while the shared encoder runs once per row; early
        stopping on the NLL of a random ``val_fraction`` of the rows. Normalizers come from
        the training rows. ``spec.lr_plateau`` is not applied (it never was for these
        models; kept so results stay comparable). Returns the trainer's history.
        """
        b, c = self.base, self.context_dim
        n = len(dataset)
        if n < 2:
            raise ValueError("need at least 2 transitions")
        if self._fits > 0:
            b.net = b.new_net(self.seed + 1_000_003 * self._fits)
            self.nets = self._seeded_nets(self.seed + 1_000_003 * self._fits)
        self._fits += 1
        s, a, s2 = self._tensors(dataset)
        zeros = torch.zeros(n, c, device=self.device)
        x = b.features(s, a, zeros)
        x2 = b.features(s2, a, zeros)
        y = b.deltas(s, s2)
        trainer = EnsembleTrainer(replace(self.spec.training, lr_plateau=False), self.seed,
                                  self.device)  # fmt: skip
        rows = trainer.split(n, val_fraction)
        b.in_mean, b.in_std = column_stats(x[rows.train])
        b.in_mean[:c], b.in_std[:c] = 0.0, 1.0  # the context enters as the encoder made it
        b.out_mean, b.out_std = column_stats(y[rows.train])
        self.hist_mean, self.hist_std = column_stats(self._history(s, a, s2)[rows.train])
        data = {
            "xn": (x - b.in_mean) / b.in_std,
            "x2n": (x2 - b.in_mean) / b.in_std,
            "yn": (y - b.out_mean) / b.out_std,
        }
        hpad = self._padded_history(s, a, s2)
        idx, lengths = self._index(dataset.episodes, n)

        def forward(batch: Tensor) -> Prediction:
            ctx = self._contexts(hpad, idx, lengths, batch)
            xin = torch.cat([ctx, data["xn"][batch, c:]], dim=1)
            return Prediction(*b.net(xin.expand(self.members, -1, -1)), extra=ctx)

        hist = trainer.fit(
            b.net, forward, data["yn"], rows, bootstrap="counts", modules=[self.nets],
            aux_losses=self._aux_losses(data), progress=progress,
            desc=f"fit {type(self).__name__}",
        )  # fmt: skip
        self.fitted = b.fitted = True
        return hist

    # -------------------------------------------------------------------- inference
    @torch.no_grad()
    def context(
        self, states: np.ndarray, actions: np.ndarray, next_states: np.ndarray
    ) -> np.ndarray:
        """Context from the current episode's most recent ``k`` transitions (``k`` may be 0;
        only the last :attr:`window` are read), in time order."""
        s, a, s2 = self._rows(states, actions, next_states)
        if not (s.shape[0] == a.shape[0] == s2.shape[0]):
            raise ValueError("states, actions and next_states must have the same length")
        k = min(s.shape[0], self.window)
        s, a, s2 = s[s.shape[0] - k :], a[a.shape[0] - k :], s2[s2.shape[0] - k :]
        self.nets.eval()
        with single_thread():
            hpad = self._padded_history(s, a, s2)
            slots = torch.arange(self.window, device=self.device)
            if self.align == "right":
                idx = torch.where(slots >= self.window - k, slots - (self.window - k), k)
            else:
                idx = torch.where(slots < k, slots, k)
            lengths = torch.tensor([k], device=self.device)
            ctx = self._encode(hpad[idx][None], lengths)
        return ctx[0].cpu().numpy().astype(np.float64)

    @torch.no_grad()
    def contexts(self, dataset: TransitionDataset) -> np.ndarray:
        """Every row's context, built causally from its own episode's earlier rows ``[N, c]``."""
        n = len(dataset)
        s, a, s2 = self._tensors(dataset)
        self.nets.eval()
        out = []
        with single_thread():
            hpad = self._padded_history(s, a, s2)
            idx, lengths = self._index(dataset.episodes, n)
            for start in range(0, n, 4096):
                rows = torch.arange(start, min(start + 4096, n), device=self.device)
                out.append(self._contexts(hpad, idx, lengths, rows))
        if not out:
            return np.zeros((0, self.context_dim))
        return torch.cat(out).cpu().numpy().astype(np.float64)

    def step(
        self,
        states: Tensor,
        actions: Tensor,
        context: Tensor | None,
        members: Tensor,
        sample: bool = True,
        generator: torch.Generator | None = None,
    ) -> Tensor:
        """One trajectory-sampling step with the context ``[B, c]`` (or ``[c]``) held fixed;
        same contract as :meth:`DynamicsModel.step`."""
        if context is None:
            raise ValueError("a context model needs the context: pass it as the symbol")
        return self.base.step(states, actions, context, members, sample, generator)

    def evaluate(self, dataset: TransitionDataset) -> dict:
        """Held-out one-step scores of :meth:`DynamicsModel.evaluate` (``nll``, ``mse``, ...),
        each row with the context from its own episode's history."""
        ctx = self.contexts(dataset)
        return self.base.evaluate(dataset.states, dataset.actions, dataset.next_states, ctx)

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict:
        """Everything to rebuild the model with :meth:`from_state_dict`."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "class": type(self).__name__,
            "config": {"seed": self.seed, "fits": self._fits, **self._config()},
            "spec": self.spec.to_dict(),
            "action_dim": self.action_dim,
            "fitted": self.fitted,
            "base": self.base.state_dict(),
            "nets": {k: v.detach().cpu().clone() for k, v in self.nets.state_dict().items()},
            "hist_norm": [self.hist_mean.cpu().clone(), self.hist_std.cpu().clone()],
        }

    @classmethod
    def from_state_dict(
        cls, d: dict, layout: StateLayout, device: str | torch.device = "cpu"
    ) -> ContextModel:
        """Rebuild a model saved by :meth:`state_dict` (call on the saving class)."""
        if not isinstance(d, dict) or d.get("format") != FORMAT or d.get("class") != cls.__name__:
            raise ValueError(f"not a {FORMAT} state dict of {cls.__name__}")
        cfg = dict(d["config"])
        fits = int(cfg.pop("fits", 0))
        model = cls(ModelSpec.from_dict(d["spec"]), layout, d["action_dim"], **cfg, device=device)
        model.base = DynamicsModel.from_state_dict(d["base"], layout, device=device)
        model.nets.load_state_dict(d["nets"])
        model.hist_mean, model.hist_std = (t.to(model.device) for t in d["hist_norm"])
        model._fits, model.fitted = fits, bool(d["fitted"])
        model.nets.eval()
        return model


class ContextAgent(SAPETSAgent):
    """SA-PETS's loop and MPPI planning with a :class:`ContextModel` instead of the symbol.

    The agent keeps the current episode's last ``model.window`` transitions, recomputes the
    context after every step, and plans with it held constant over the horizon. Everything
    else (random first episode, retraining on the whole buffer before each training episode,
    metrics) is SAPETSAgent's. The parent's situation identifier still runs (so the metrics'
    ``situations`` column and the buffer's symbols exist) but the model never reads it.
    ``save``/``load`` are not supported (save ``agent.model.state_dict()``).
    """

    def __init__(
        self,
        env: gym.Env,
        model: ContextModel,
        config: AgentConfig | None = None,
        device: str | torch.device = "cpu",
        metrics_csv: str | Path | None = None,
        progress: bool = False,
    ):
        cfg = replace(config) if config is not None else AgentConfig()
        # the parent builds a DynamicsModel from cfg.model that is replaced right away: make
        # it a 1-wide one (a quadrotor resmlp would allocate ~100 MB for nothing)
        cfg.model = replace(model.spec, arch="mlp", hidden=1, members=1)
        super().__init__(env, cfg, None, device, metrics_csv, progress)
        if self.config.planner.matmul_dtype != "float32":
            raise ValueError(
                "a context model is rolled step by step, in float32: planner matmul_dtype "
                f"{self.config.planner.matmul_dtype!r} is for SA-PETS / PETS"
            )
        self.config.model = model.spec
        self.model = model  # type: ignore[assignment]
        self._recent: deque = deque(maxlen=model.window)
        self._context: np.ndarray | None = None

    @property
    def current_context(self) -> np.ndarray:
        """Context from the current episode's recent transitions (cached until the next step)."""
        if self._context is None:
            S, A = self.layout.size, self.action_dim
            if self._recent:
                s, a, s2 = (np.stack(col) for col in zip(*self._recent, strict=True))
            else:
                s, a, s2 = np.zeros((0, S)), np.zeros((0, A)), np.zeros((0, S))
            self._context = self.model.context(s, a, s2)
        return self._context

    def start_episode(self, train: bool) -> None:
        super().start_episode(train)
        self._recent.clear()
        self._context = None

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        super().observe(s, a, s2, info)
        self._recent.append(
            (np.asarray(s, dtype=np.float64), np.asarray(a, dtype=np.float64).reshape(-1),
             np.asarray(s2, dtype=np.float64))
        )  # fmt: skip
        self._context = None

    def dynamics(self) -> EnsembleDynamics:
        return EnsembleDynamics(
            self.model,
            self.model.members,
            symbol=self.current_context,
            sample=self.config.sample,
            generator=self.planner.generator,
            device=self.device,
        )

    def predict_next(self, state: np.ndarray, action: np.ndarray) -> np.ndarray | None:
        if not self.model.fitted:
            return None
        return mean_next_state(
            self.model, state, action, self.current_context, self.model.members,
            self.layout, self.device,
        )  # fmt: skip

    def train_model(self) -> dict:
        hist = self.model.fit(
            self.buffer, val_fraction=self.config.val_fraction, progress=self.progress
        )
        self._fitted_on = self._fit_state()
        return hist

    def save(self, path: str | Path) -> Path:
        raise NotImplementedError("saving a context-model agent is not supported; save "
                                  "agent.model.state_dict() instead")  # fmt: skip

    @classmethod
    def load(cls, *args, **kwargs) -> SAPETSAgent:
        raise NotImplementedError("loading a context-model agent is not supported")


def make_context_agent(
    model_cls: type[ContextModel],
    env: gym.Env,
    seed: int = 0,
    planner: MPPIConfig | str = "cpu",
    device: str | torch.device = "cpu",
    progress: bool = False,
    metrics_csv: str | Path | None = None,
    **model_kw,
) -> ContextAgent:
    """A :class:`ContextAgent` with ``model_cls`` on the env's PETS input set; ``model_kw``
    mixes :class:`ModelSpec` fields (``hidden``, ``members``, ``max_epochs``, ...) and the
    model's own arguments (``window``, ``context_dim``, ...)."""
    spec_kw, own_kw = split_spec_kwargs(model_kw)
    spec = spec_for_env(env, **spec_kw)
    layout = env.unwrapped.state_layout
    model = model_cls(spec, layout, int(np.prod(env.action_space.shape)), seed=seed,
                      device=device, **own_kw)  # fmt: skip
    config = AgentConfig(planner=planner, seed=seed)
    return ContextAgent(env, model, config, device, metrics_csv, progress)
