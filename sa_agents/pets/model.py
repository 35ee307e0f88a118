"""The ensemble dynamics model ``(s, a, theta) -> s' - s`` behind SA-PETS, PETS and the ablations.

What it reads and predicts is data (:class:`~sa_agents.pets.spec.ModelSpec`); features and
normalization are :mod:`sa_agents.pets.inputs`; training is the shared
:class:`~sa_agents.pets.trainer.EnsembleTrainer` with the paper's situation weighting. This
module turns raw ``(state, action, symbol)`` rows into those pieces and exposes a fast torch
:meth:`DynamicsModel.step` for trajectory sampling inside MPPI, plus evaluation and
persistence.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor

from sa_agents.pets.ensemble import ProbabilisticEnsemble
from sa_agents.pets.inputs import InputFeatures, StateDeltas, as_rows, column_stats
from sa_agents.pets.spec import ModelSpec
from sa_agents.pets.trainer import EnsembleTrainer, Prediction, situation_weights
from sa_agents.util import single_thread
from sa_envs.core.state import StateLayout

FORMAT = "sa_agents.dynamics_model"
VERSION = 1


class DynamicsModel:
    """Ensemble dynamics model ``(s, a, theta) -> s' - s`` on the entries ``spec.targets``.

    Args:
        spec: inputs, targets, architecture and training settings.
        layout: the env's state layout (names, which entries are angles).
        action_dim: action size.
        symbol_dim: situation symbol size (ignored when the spec has no ``"symbol"``).
        seed: seeds weights, bootstrap and minibatch order.
        device: torch device for the network and for :meth:`step`.
    """

    def __init__(
        self,
        spec: ModelSpec,
        layout: StateLayout,
        action_dim: int,
        symbol_dim: int = 1,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ):
        self.spec, self.layout = spec, layout
        self.action_dim, self.symbol_dim, self.seed = int(action_dim), int(symbol_dim), int(seed)
        self.device = torch.device(device)
        self.features = InputFeatures(
            spec.inputs, layout, self.action_dim, self.symbol_dim, self.device
        )
        self.deltas = StateDeltas(layout, spec.targets, self.device)
        self._fits = 0
        self.net = self.new_net(self.seed)
        n_in, n_out = self.features.dim, len(spec.targets)
        self.in_mean = torch.zeros(n_in, device=self.device)
        self.in_std = torch.ones(n_in, device=self.device)
        self.out_mean = torch.zeros(n_out, device=self.device)
        self.out_std = torch.ones(n_out, device=self.device)
        self.fitted = False

    # ------------------------------------------------------------------ data plumbing
    def _tensor(self, x, cols: int | None, name: str) -> Tensor:
        return as_rows(x, cols, name, self.device)

    def _symbols(self, symbols, n: int) -> Tensor | None:
        if not self.spec.uses_symbol:
            return None
        if symbols is None:
            raise ValueError("this model reads the situation symbol: pass symbols")
        t = self._tensor(symbols, self.symbol_dim, "symbols")
        if t.shape[0] != n:
            raise ValueError(f"symbols has {t.shape[0]} rows, expected {n}")
        return t

    def _inputs(self, states, actions, symbols) -> Tensor:
        s = self._tensor(states, self.layout.size, "states")
        a = self._tensor(actions, self.action_dim, "actions")
        if a.shape[0] != s.shape[0]:
            raise ValueError("states and actions must have the same number of rows")
        return self.features(s, a, self._symbols(symbols, s.shape[0]))

    def target_deltas(self, states: np.ndarray, next_states: np.ndarray) -> Tensor:
        """``s'[targets] - s[targets]`` with angle deltas wrapped (float32, [N, n_targets])."""
        s = self._tensor(states, self.layout.size, "states")
        s2 = self._tensor(next_states, self.layout.size, "next_states")
        return self.deltas(s, s2)

    def _normalized_forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        xn = (x - self.in_mean) / self.in_std
        return self.net(xn.expand(self.spec.members, -1, -1))

    # ----------------------------------------------------------------------- training
    def new_net(self, seed: int) -> ProbabilisticEnsemble:
        """A freshly initialized ensemble for this spec, its weights fixed by ``seed``."""
        sp = self.spec
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            return ProbabilisticEnsemble(
                self.features.dim, len(sp.targets), sp.members, sp.arch, sp.hidden
            ).to(self.device)

    def fit(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        symbols: np.ndarray | None = None,
        situation_ids: np.ndarray | None = None,
        val_fraction: float = 0.1,
        progress: bool = False,
        episodes: np.ndarray | None = None,
        reinit: bool = True,
    ) -> dict:
        """Train on transitions; returns the training history.

        ``reinit=True`` (default) starts from freshly initialized weights, as the paper does
        at every episode of the MBRL loop (seeded by ``seed`` and the number of earlier fits,
        so runs reproduce); ``reinit=False`` continues from the current weights.

        A random ``val_fraction`` of the rows is held out for early stopping; with
        ``episodes`` (an episode id per row) whole random episodes are held out instead (rows
        of one episode are strongly correlated, so random rows overstate generalization to
        new episodes). Patience ``spec.patience`` epochs on the validation loss; the best
        epoch's weights are kept. Normalizers come from the training rows. Each member trains
        on its own bootstrap resample of the training rows. With ``spec.weight_by_situation``
        and situation labels (``situation_ids``, else the distinct symbol rows) the loss is
        weighted by :func:`~sa_agents.pets.trainer.situation_weights`, on the validation rows
        too (same objective). The loop is :meth:`EnsembleTrainer.fit`.

        Returns ``{"train_loss": [...], "val_loss": [...], "epochs": n, "best_epoch": i,
        "best_val_loss": v, "lr": [...]}``.
        """
        sp = self.spec
        x = self._inputs(states, actions, symbols)
        y = self.target_deltas(states, next_states)
        n = x.shape[0]
        if n < 2:
            raise ValueError("need at least 2 transitions")
        if reinit and self._fits > 0:
            self.net = self.new_net(self.seed + 1_000_003 * self._fits)
        self._fits += 1
        groups = None
        if sp.weight_by_situation:
            if situation_ids is not None:
                groups = np.asarray(situation_ids).reshape(-1)
                if groups.shape[0] != n:
                    raise ValueError(f"situation_ids has {groups.shape[0]} rows, expected {n}")
            elif symbols is not None:
                groups = np.asarray(symbols, dtype=np.float64).reshape(n, -1)
        w = None
        if groups is not None:
            w = torch.as_tensor(situation_weights(groups), dtype=torch.float32).to(self.device)
        trainer = EnsembleTrainer(sp.training, self.seed, self.device)
        rows = trainer.split(n, val_fraction, episodes)
        self.in_mean, self.in_std = column_stats(x[rows.train])
        self.out_mean, self.out_std = column_stats(y[rows.train])
        xn = (x - self.in_mean) / self.in_std
        yn = (y - self.out_mean) / self.out_std

        def forward(idx: Tensor) -> Prediction:
            xb = xn[idx] if idx.ndim == 2 else xn[idx].expand(sp.members, -1, -1)
            return Prediction(*self.net(xb))

        hist = trainer.fit(self.net, forward, yn, rows, w, progress=progress)
        self.fitted = True
        return hist

    # --------------------------------------------------------------------- prediction
    @torch.no_grad()
    def _predict_tensors(self, states, actions, symbols) -> tuple[Tensor, Tensor]:
        x = self._inputs(states, actions, symbols)
        self.net.eval()
        means, variances = [], []
        with single_thread():
            for start in range(0, x.shape[0], 8192):
                mean, logvar = self._normalized_forward(x[start : start + 8192])
                means.append(mean * self.out_std + self.out_mean)
                variances.append(torch.exp(logvar) * self.out_std**2)
        return torch.cat(means, dim=1), torch.cat(variances, dim=1)

    def predict(
        self, states: np.ndarray, actions: np.ndarray, symbols: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """De-normalized mean and variance of the target deltas, every member: ``[M, N, T]``."""
        mean, var = self._predict_tensors(states, actions, symbols)
        return mean.cpu().numpy(), var.cpu().numpy()

    @torch.no_grad()
    def step(
        self,
        states: Tensor,
        actions: Tensor,
        symbols: Tensor | None,
        members: Tensor,
        sample: bool = True,
        generator: torch.Generator | None = None,
    ) -> Tensor:
        """One trajectory-sampling step: candidate ``b`` is propagated by member ``members[b]``.

        ``states`` ``[B, 12]``, ``actions`` ``[B, a]``, ``symbols`` ``[B, k]`` (or None for a
        model without symbol), ``members`` long ``[B]`` in ``[0, M)``. Returns ``[B, 12]`` in
        the dtype of ``states``: the target entries advanced by the member's delta (a draw
        from its Gaussian when ``sample``, else its mean), angles wrapped to ``[-pi, pi)``,
        other entries held. Candidates are grouped by member into one padded
        ``[M, max_count, in]`` batch, so the cost is one ensemble forward of ~B rows. Runs on
        one torch thread (like :meth:`fit` and :meth:`predict`; entering the context costs
        ~10 us, two threads were measured 10-30x slower on these matmuls).
        """
        with single_thread():
            return self._step(states, actions, symbols, members, sample, generator)

    def _step(self, states, actions, symbols, members, sample, generator) -> Tensor:
        s32 = states.to(self.device, torch.float32)
        a32 = actions.to(self.device, torch.float32)
        sym = None
        if self.spec.uses_symbol:
            if symbols is None:
                raise ValueError("this model reads the situation symbol: pass symbols")
            sym = symbols.to(self.device, torch.float32)
            if sym.ndim == 1:  # one symbol for every candidate (held over the horizon)
                sym = sym.reshape(1, self.symbol_dim).expand(s32.shape[0], -1)
        x = (self.features(s32, a32, sym) - self.in_mean) / self.in_std
        B, M = x.shape[0], self.spec.members
        members = members.to(self.device, torch.long)
        perm = torch.argsort(members, stable=True)
        sorted_m = members[perm]
        counts = torch.bincount(members, minlength=M)
        offsets = torch.cumsum(counts, 0) - counts
        pos = torch.arange(B, device=self.device) - offsets[sorted_m]
        C = int(counts.max())
        xp = x.new_zeros(M, C, x.shape[1])
        xp[sorted_m, pos] = x[perm]
        self.net.eval()
        mean, logvar = self.net(xp)
        mean, logvar = mean[sorted_m, pos], logvar[sorted_m, pos]
        if sample:
            noise = torch.randn(mean.shape, generator=generator, device=self.device)
            mean = mean + torch.exp(0.5 * logvar) * noise
        delta_sorted = mean * self.out_std + self.out_mean
        delta = torch.empty_like(delta_sorted)
        delta[perm] = delta_sorted
        out = states.clone()
        out[:, self.deltas.index] = self.deltas.advance(s32, delta).to(out.dtype)
        return out

    # --------------------------------------------------------------------- evaluation
    def evaluate(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        symbols: np.ndarray | None = None,
    ) -> dict:
        """Held-out one-step scores, in the targets' physical units, averaged per target dim.

        - ``nll``: Gaussian NLL (with its ``0.5 log 2 pi`` constant) of the uniform mixture
          of the members (the ensemble's predictive density, joint over the target dims),
          divided by the number of target dims.
        - ``nll_members``: the same for each member alone, averaged over members.
        - ``mse``: squared error of the ensemble mean (members averaged), mean over dims.
        - ``mse_normalized``: the same with each dim divided by its training-target
          variance (dims with different units then weigh alike).
        - ``nll_per_dim`` / ``mse_per_dim``: mixture NLL (marginal per dim) and MSE per target.
        """
        mean, var = self._predict_tensors(states, actions, symbols)
        y = self.target_deltas(states, next_states)
        logp = -0.5 * (math.log(2 * math.pi) + torch.log(var) + (y - mean) ** 2 / var)  # [M,N,T]
        M, _, T = mean.shape
        joint = logp.sum(-1)
        mix = torch.logsumexp(joint, 0) - math.log(M)
        mix_dim = torch.logsumexp(logp, 0) - math.log(M)
        err = (mean.mean(0) - y) ** 2
        return {
            "nll": float(-mix.mean() / T),
            "nll_members": float(-joint.mean() / T),
            "mse": float(err.mean()),
            "mse_normalized": float((err / self.out_std**2).mean()),
            "nll_per_dim": dict(zip(self.spec.targets, (-mix_dim.mean(0)).tolist(), strict=True)),
            "mse_per_dim": dict(zip(self.spec.targets, err.mean(0).tolist(), strict=True)),
            "n": int(y.shape[0]),
        }

    # -------------------------------------------------------------------- persistence
    def state_dict(self) -> dict:
        """Spec, sizes, layout, weights and normalizers as plain tensors / lists / numbers."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "spec": self.spec.to_dict(),
            "layout": {
                "names": list(self.layout.names),
                "position": list(self.layout.position),
                "angles": list(self.layout.angles),
            },
            "action_dim": self.action_dim,
            "symbol_dim": self.symbol_dim,
            "seed": self.seed,
            "fits": self._fits,
            "fitted": self.fitted,
            "weights": {k: v.detach().cpu().clone() for k, v in self.net.state_dict().items()},
            "normalizers": {
                k: getattr(self, k).detach().cpu().clone()
                for k in ("in_mean", "in_std", "out_mean", "out_std")
            },
        }

    @classmethod
    def from_state_dict(
        cls, d: dict, layout: StateLayout, device: str | torch.device = "cpu"
    ) -> DynamicsModel:
        """Rebuild a model saved by :meth:`state_dict`; ``layout`` must match the saved one."""
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise ValueError(f"not a {FORMAT} state dict")
        if not isinstance(d.get("version"), int) or d["version"] > VERSION:
            raise ValueError(f"{FORMAT} version {d.get('version')}; this code reads <= {VERSION}")
        saved = d["layout"]
        if (
            list(layout.names) != list(saved["names"])
            or list(layout.angles) != list(saved["angles"])
            or list(layout.position) != list(saved["position"])
        ):
            raise ValueError(f"layout {layout.names} does not match the saved {saved['names']}")
        model = cls(
            ModelSpec.from_dict(d["spec"]),
            layout,
            d["action_dim"],
            d["symbol_dim"],
            d["seed"],
            device=device,
        )
        model._fits = int(d.get("fits", 0))
        try:
            model.net.load_state_dict(d["weights"])
        except RuntimeError as e:
            raise ValueError(f"saved weights do not fit the saved spec: {e}") from e
        for k, v in d["normalizers"].items():
            setattr(model, k, torch.as_tensor(v, dtype=torch.float32).to(model.device))
        model.fitted = bool(d.get("fitted", True))
        model.net.eval()
        return model
