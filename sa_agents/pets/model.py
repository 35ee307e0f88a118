"""A dynamics model whose input set is data: one class for SA-PETS, PETS and every ablation.

:class:`ModelSpec` names the inputs (state entries of the env's
:class:`~sa_envs.core.state.StateLayout`, plus ``"symbol"`` and ``"action"``) and the targets
(state entries whose *change* is predicted). Angles enter as ``(sin, cos)`` so the network
never sees the +-pi jump, and angle deltas are wrapped to ``[-pi, pi]`` for the same reason.
:class:`DynamicsModel` turns raw ``(state, action, symbol)`` into normalized features, trains a
:class:`~sa_agents.pets.ensemble.ProbabilisticEnsemble` on bootstrapped data with the paper's
situation-weighted NLL and early stopping, and exposes a fast torch :meth:`DynamicsModel.step`
for trajectory sampling inside MPPI.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch
from torch import Tensor

from sa_agents.pets.ensemble import ProbabilisticEnsemble, gaussian_nll
from sa_agents.util import single_thread
from sa_envs.core.state import StateLayout

FORMAT = "sa_agents.dynamics_model"
VERSION = 1

_ORIENTATION = ("roll", "pitch", "yaw")
_LIN_VEL = ("vx", "vy", "vz")
_ANG_VEL = ("wx", "wy", "wz")
_POSITION = ("x", "y", "z")
_ALL = (*_POSITION, *_ORIENTATION, *_LIN_VEL, *_ANG_VEL)
_POSE = (*_POSITION, *_ORIENTATION)


@dataclass(frozen=True)
class ModelSpec:
    """What the model reads and predicts, and how it is trained.

    ``inputs``: state names, ``"symbol"``, ``"action"`` in the order they are concatenated.
    ``targets``: state names whose change ``s' - s`` is predicted (angles wrapped). Training
    defaults are the paper's (Adam 1e-3, batch 256, early-stopping patience 16, at most 256
    epochs); ``lr_plateau`` adds ReduceLROnPlateau (factor 0.1, patience 10) on the
    validation loss, as the paper does for its quadrotor model. ``weight_by_situation``:
    the loss weighting of :func:`situation_weights` (when situation labels are given).
    ``bound_coef``: weight of the log-variance bound penalty (PETS: 0.01). ``hidden``:
    width (the paper's quadrotor "resmlp" uses 1024, the preset's default).
    """

    inputs: tuple[str, ...]
    targets: tuple[str, ...]
    arch: str = "mlp"
    members: int = 5
    hidden: int = 200
    lr: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 256
    max_epochs: int = 256
    patience: int = 16
    lr_plateau: bool = False
    weight_by_situation: bool = True
    bound_coef: float = 0.01
    min_epochs: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "targets", tuple(self.targets))
        if not self.inputs or not self.targets:
            raise ValueError("a model needs at least one input and one target")
        for group in (self.inputs, self.targets):
            if len(set(group)) != len(group):
                raise ValueError(f"duplicate names in {group}")
        if "symbol" in self.targets or "action" in self.targets:
            raise ValueError("targets must be state entries")

    @property
    def uses_symbol(self) -> bool:
        return "symbol" in self.inputs

    def without_symbol(self) -> ModelSpec:
        return replace(self, inputs=tuple(n for n in self.inputs if n != "symbol"))

    def with_symbol(self) -> ModelSpec:
        return self if self.uses_symbol else replace(self, inputs=("symbol", *self.inputs))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["inputs"], d["targets"] = list(self.inputs), list(self.targets)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ModelSpec:
        d = dict(d)
        return cls(**{**d, "inputs": tuple(d["inputs"]), "targets": tuple(d["targets"])})

    # ---- presets: the paper's models and the baselines' input sets --------------------
    @classmethod
    def ground_sa(cls, **kw) -> ModelSpec:
        """Paper's ground robot SA-PETS: symbol + roll, pitch, yaw + (v, omega) -> pose change."""
        return cls(("symbol", *_ORIENTATION, "action"), _POSE, **kw)

    @classmethod
    def ground_pets(cls, **kw) -> ModelSpec:
        """PETS / PE-RPY: the ground SA model without the symbol."""
        return cls((*_ORIENTATION, "action"), _POSE, **kw)

    @classmethod
    def pe_y(cls, **kw) -> ModelSpec:
        """PE-Y: heading + action -> pose change."""
        return cls(("yaw", "action"), _POSE, **kw)

    @classmethod
    def pe_rpy_vw(cls, **kw) -> ModelSpec:
        """PE-RPY-VW: orientation + linear velocities + action -> pose change."""
        return cls((*_ORIENTATION, *_LIN_VEL, "action"), _POSE, **kw)

    @classmethod
    def full(cls, **kw) -> ModelSpec:
        """Full: position too (can it learn the map?) -> pose change."""
        return cls((*_POSE, *_LIN_VEL, "action"), _POSE, **kw)

    @classmethod
    def quadx_sa(cls, **kw) -> ModelSpec:
        """Paper's quadrotor SA model: full state + action + symbol -> full state change."""
        kw = {"arch": "resmlp", "hidden": 1024, "lr_plateau": True, **kw}
        return cls(("symbol", *_ALL, "action"), _ALL, **kw)

    @classmethod
    def quadx_pets(cls, **kw) -> ModelSpec:
        """Quadrotor PETS: the quadrotor SA model without the symbol."""
        return cls.quadx_sa(**kw).without_symbol()

    @classmethod
    def preset(cls, name: str, **kw) -> ModelSpec:
        """The preset ``name`` (a key of :data:`PRESETS`, as platform descriptors name them)."""
        if name not in PRESETS:
            raise ValueError(f"unknown model preset {name!r}; have {sorted(PRESETS)}")
        return PRESETS[name](**kw)


PRESETS = {
    "ground_sa": ModelSpec.ground_sa,
    "ground_pets": ModelSpec.ground_pets,
    "pe_rpy": ModelSpec.ground_pets,
    "pe_y": ModelSpec.pe_y,
    "pe_rpy_vw": ModelSpec.pe_rpy_vw,
    "full": ModelSpec.full,
    "quadx_sa": ModelSpec.quadx_sa,
    "quadx_pets": ModelSpec.quadx_pets,
}


def wrap_angle(a: Tensor) -> Tensor:
    """Wrap to ``[-pi, pi)``."""
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


def situation_weights(groups: np.ndarray, normalize: bool = True) -> np.ndarray:
    """The paper's ``w(theta_i) = |R| / count(theta_i)`` for every sample.

    ``groups`` is a situation id per sample (or any label; rows of a 2-D array, e.g. symbol
    vectors, are labels). ``|R|`` is the number of labelled samples. A negative integer id
    means "no situation yet" (the identifier's warm-up, each episode's first step): those
    rows are not a situation and get weight 1 (after normalization), since treating them
    as one tiny, very heavy "situation" was measured to hurt (examples/symbol_nll.py).
    With ``normalize`` the labelled weights are divided by their mean (the number of
    distinct situations K), so every weight averages 1, every situation carries the same
    total weight, and the learning rate means the same with and without weighting.
    """
    g = np.asarray(groups)
    labelled = np.ones(len(g), dtype=bool)
    if g.ndim == 1 and np.issubdtype(g.dtype, np.integer):
        labelled = g >= 0
    w = np.ones(len(g), dtype=np.float64)
    gl = g[labelled]
    if len(gl) == 0:
        return w
    axis = 0 if gl.ndim == 2 else None
    _, inv, counts = np.unique(gl, axis=axis, return_inverse=True, return_counts=True)
    wl = len(gl) / counts[inv.reshape(-1)].astype(np.float64)
    w[labelled] = wl / wl.mean() if normalize else wl
    return w


class _Features:
    """Column plan of the input vector: state entries (angles as sin, cos), symbol, action."""

    def __init__(self, spec: ModelSpec, layout: StateLayout, action_dim: int, symbol_dim: int):
        self.parts: list[tuple[str, object]] = []
        angles = set(layout.angles)
        raw: list[int] = []
        dim = 0

        def flush() -> None:
            nonlocal raw
            if raw:
                self.parts.append(("raw", torch.tensor(raw, dtype=torch.long)))
                raw = []

        for name in spec.inputs:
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


class EarlyStopping:
    """Early stopping on a validation loss: keeps the best epoch's weights of ``modules``.

    An epoch improves when its loss is below the best by more than ``1e-4 |best|``;
    :meth:`update` says to stop after ``patience`` epochs without improvement (never before
    ``min_epochs``), :meth:`restore` loads the best weights back.
    """

    def __init__(self, modules: list[torch.nn.Module], patience: int, min_epochs: int = 1):
        self.modules, self.patience, self.min_epochs = modules, patience, min_epochs
        self.best, self.best_epoch, self.bad = math.inf, -1, 0
        self.state: list[dict] | None = None

    def update(self, epoch: int, loss: float) -> bool:
        """Record epoch ``epoch``'s validation loss; ``True`` when training should stop."""
        if not math.isfinite(self.best) or loss < self.best - 1e-4 * abs(self.best):
            self.best, self.best_epoch, self.bad = loss, epoch, 0
            self.state = [copy.deepcopy(m.state_dict()) for m in self.modules]
        else:
            self.bad += 1
        return self.bad >= self.patience and epoch + 1 >= self.min_epochs

    def restore(self) -> None:
        if self.state is not None:
            for m, st in zip(self.modules, self.state, strict=True):
                m.load_state_dict(st)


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
        self.features = _Features(spec, layout, self.action_dim, self.symbol_dim)
        self.target_idx = torch.tensor(layout.indices(*spec.targets), dtype=torch.long)
        angles = set(layout.angles)
        self.target_is_angle = torch.tensor([i in angles for i in self.target_idx.tolist()])
        self._angle_targets = self.target_idx[self.target_is_angle]
        self._fits = 0
        self.net = self._new_net(self.seed)
        n_in, n_out = self.features.dim, len(spec.targets)
        self.in_mean = torch.zeros(n_in, device=self.device)
        self.in_std = torch.ones(n_in, device=self.device)
        self.out_mean = torch.zeros(n_out, device=self.device)
        self.out_std = torch.ones(n_out, device=self.device)
        self.fitted = False
        self._to_device()

    # ------------------------------------------------------------------ data plumbing
    def _to_device(self) -> None:
        d = self.device
        self.target_idx = self.target_idx.to(d)
        self._angle_targets = self._angle_targets.to(d)
        self.target_is_angle = self.target_is_angle.to(d)
        self.features.parts = [
            (k, v.to(d) if isinstance(v, Tensor) else v) for k, v in self.features.parts
        ]

    def _tensor(self, x, cols: int | None, name: str) -> Tensor:
        t = torch.as_tensor(np.asarray(x, dtype=np.float32), device=self.device)
        if t.ndim == 1 and cols is not None and cols == 1:
            t = t[:, None]
        if t.ndim != 2 or (cols is not None and t.shape[1] != cols):
            raise ValueError(f"{name} must be [N, {cols}], got {tuple(t.shape)}")
        if not torch.isfinite(t).all():
            raise ValueError(f"{name} has non-finite entries")
        return t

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
        d = s2[:, self.target_idx] - s[:, self.target_idx]
        return torch.where(self.target_is_angle, wrap_angle(d), d)

    def _normalized_forward(self, x: Tensor) -> tuple[Tensor, Tensor]:
        xn = (x - self.in_mean) / self.in_std
        return self.net(xn.expand(self.spec.members, -1, -1))

    # ----------------------------------------------------------------------- training
    def _new_net(self, seed: int) -> ProbabilisticEnsemble:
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
        new episodes). Patience
        ``spec.patience`` epochs on the validation loss; the best epoch's weights are kept).
        Normalizers come from the training rows. Each member trains on its own bootstrap
        resample of the training rows. With ``spec.weight_by_situation`` and situation
        labels (``situation_ids``, else the distinct symbol rows) the loss is weighted by
        :func:`situation_weights`, on the validation rows too (same objective).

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
            self.net = self._new_net(self.seed + 1_000_003 * self._fits)
        self._fits += 1
        groups = None
        if sp.weight_by_situation:
            if situation_ids is not None:
                groups = np.asarray(situation_ids).reshape(-1)
                if groups.shape[0] != n:
                    raise ValueError(f"situation_ids has {groups.shape[0]} rows, expected {n}")
            elif symbols is not None:
                groups = np.asarray(symbols, dtype=np.float64).reshape(n, -1)
        w = torch.ones(n, device=self.device)
        if groups is not None:
            w = torch.as_tensor(situation_weights(groups), dtype=torch.float32).to(self.device)
        gen = torch.Generator().manual_seed(self.seed)
        val, train = _split(n, val_fraction, episodes, gen)
        val, train = val.to(self.device), train.to(self.device)
        n_val = val.shape[0]
        xt, yt = x[train], y[train]
        self.in_mean, self.in_std = xt.mean(0), _safe_std(xt)
        self.out_mean, self.out_std = yt.mean(0), _safe_std(yt)
        xn = (x - self.in_mean) / self.in_std
        yn = (y - self.out_mean) / self.out_std
        n_tr = train.shape[0]
        M = sp.members
        boot = train[torch.randint(0, n_tr, (M, n_tr), generator=gen).to(self.device)]

        opt = torch.optim.Adam(self.net.parameters(), lr=sp.lr, weight_decay=sp.weight_decay)
        sched = (
            torch.optim.lr_scheduler.ReduceLROnPlateau(opt, factor=0.1, patience=10)
            if sp.lr_plateau
            else None
        )
        hist: dict = {"train_loss": [], "val_loss": [], "lr": []}
        stopper = EarlyStopping([self.net], sp.patience, sp.min_epochs)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=sp.max_epochs, desc="fit", leave=False)
        with single_thread():
            for epoch in range(sp.max_epochs):
                self.net.train()
                order = torch.argsort(torch.rand(M, n_tr, generator=gen), dim=1).to(self.device)
                idx_all = torch.gather(boot, 1, order)
                tot, cnt = 0.0, 0
                for start in range(0, n_tr, sp.batch_size):
                    idx = idx_all[:, start : start + sp.batch_size]
                    mean, logvar = self.net(xn[idx])
                    loss = gaussian_nll(mean, logvar, yn[idx], w[idx])
                    full = loss + sp.bound_coef * self.net.bound_penalty()
                    opt.zero_grad(set_to_none=True)
                    full.backward()
                    opt.step()
                    tot += float(loss.detach()) * idx.shape[1]
                    cnt += idx.shape[1]
                hist["train_loss"].append(tot / cnt)
                v = self._val_loss(xn[val], yn[val], w[val]) if n_val else hist["train_loss"][-1]
                hist["val_loss"].append(v)
                hist["lr"].append(opt.param_groups[0]["lr"])
                if sched is not None:
                    sched.step(v)
                stop = stopper.update(epoch, v)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(train=f"{hist['train_loss'][-1]:.3f}", val=f"{v:.3f}")
                if stop:
                    break
        if bar is not None:
            bar.close()
        stopper.restore()
        self.net.eval()
        self.fitted = True
        hist.update(epochs=len(hist["val_loss"]), best_epoch=stopper.best_epoch,
                    best_val_loss=stopper.best)  # fmt: skip
        return hist

    @torch.no_grad()
    def _val_loss(self, xv: Tensor, yv: Tensor, wv: Tensor) -> float:
        self.net.eval()
        tot = 0.0
        for start in range(0, xv.shape[0], 4096):
            sl = slice(start, start + 4096)
            mean, logvar = self.net(xv[sl].expand(self.spec.members, -1, -1))
            tot += float(gaussian_nll(mean, logvar, yv[sl], wv[sl])) * (xv[sl].shape[0])
        return tot / xv.shape[0]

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
        new = s32[:, self.target_idx] + delta
        new = torch.where(self.target_is_angle, wrap_angle(new), new)
        out[:, self.target_idx] = new.to(out.dtype)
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


def _split(
    n: int, val_fraction: float, episodes: np.ndarray | None, gen: torch.Generator
) -> tuple[Tensor, Tensor]:
    """(validation, training) row indices: random rows, or whole random episodes."""
    if val_fraction <= 0:
        return torch.zeros(0, dtype=torch.long), torch.randperm(n, generator=gen)
    if episodes is None:
        perm = torch.randperm(n, generator=gen)
        n_val = min(max(int(round(val_fraction * n)), 1), n - 1)
        return perm[:n_val], perm[n_val:]
    ep = np.asarray(episodes).reshape(-1)
    if ep.shape[0] != n:
        raise ValueError(f"episodes has {ep.shape[0]} rows, expected {n}")
    uniq = np.unique(ep)
    if len(uniq) < 2:
        raise ValueError("holding out whole episodes needs at least 2 episodes")
    order = uniq[torch.randperm(len(uniq), generator=gen).numpy()]
    held, count = [], 0
    for e in order[:-1]:  # always keep at least one episode for training
        if count >= val_fraction * n:
            break
        held.append(e)
        count += int(np.sum(ep == e))
    mask = np.isin(ep, held)
    return torch.as_tensor(np.flatnonzero(mask)), torch.as_tensor(np.flatnonzero(~mask))


def _safe_std(x: Tensor, floor: float = 1e-6) -> Tensor:
    """Per-column std; constant columns (e.g. a symbol that never changed) get 1."""
    s = x.std(0, unbiased=False) if x.shape[0] > 1 else torch.ones_like(x[0])
    return torch.where(s < floor, torch.ones_like(s), s)
