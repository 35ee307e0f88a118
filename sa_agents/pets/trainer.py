"""One trainer for every probabilistic ensemble (SA-PETS, PETS, PE+LSTM, CaDM).

The paper's protocol in one place: a validation split (random rows or whole episodes), a
bootstrap resample of the training rows per member, Adam on minibatches of the weighted
Gaussian NLL ``||mu - y||^2 / sigma^2 + log sigma^2`` plus the ensemble's log-variance
bound penalty, optional ReduceLROnPlateau, and early stopping that keeps the best epoch's
weights. What differs between models is only how a minibatch of rows becomes a prediction
(the ``forward`` callable) and any auxiliary losses (:class:`AuxLoss`, e.g. CaDM's
backward model), so the loop itself is never copied.

One ``torch.Generator`` seeded once drives, in this order, the split, the bootstrap and
every epoch's minibatch order: the same seed gives the same fit.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import Tensor, nn

from sa_agents.pets.ensemble import ProbabilisticEnsemble
from sa_agents.pets.spec import TrainSettings
from sa_agents.util import single_thread

#: Rows per forward pass when scoring the validation set (memory, not arithmetic).
VAL_CHUNK = 4096
#: Bootstrap schemes of :meth:`EnsembleTrainer.fit`.
BOOTSTRAPS = ("resample", "counts")


def gaussian_nll(
    mean: Tensor, logvar: Tensor, target: Tensor, weights: Tensor | None = None
) -> Tensor:
    """Training loss ``||mu - y||^2 / sigma^2 + log sigma^2``, averaged over everything.

    The paper's printed formula (``log sigma^2 ||mu - y||^2 + log sigma^2``) is garbled; this
    is twice the Gaussian NLL without its constant. Per sample the term is the mean over the
    output dims; samples are combined as ``mean(w * term)`` over the batch (and members), so
    with ``weights`` normalized to average 1 over the dataset a minibatch is an unbiased
    estimate of the weighted dataset loss.

    Args:
        mean, logvar, target: same shape ``[..., B, out]`` (``target`` may omit leading dims
            and is broadcast).
        weights: per-sample weights broadcastable to ``[..., B]``, or None.
    """
    term = ((mean - target) ** 2 * torch.exp(-logvar) + logvar).mean(dim=-1)
    if weights is not None:
        term = term * weights
    return term.mean()


def situation_weights(groups: np.ndarray, normalize: bool = True) -> np.ndarray:
    """The paper's ``w(theta_i) = |R| / count(theta_i)`` for every sample.

    ``groups`` is a situation id per sample (or any label; rows of a 2-D array, e.g. symbol
    vectors, are labels). ``|R|`` is the number of labelled samples. A negative integer id
    means "no situation yet" (the identifier's warm-up, each episode's first step): those
    rows are not a situation and get weight 1 (after normalization), since treating them
    as one tiny, very heavy "situation" was measured to hurt (benchmarks/symbol_nll.py).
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


def validation_split(
    n: int, val_fraction: float, episodes: np.ndarray | None, gen: torch.Generator
) -> tuple[Tensor, Tensor]:
    """(validation, training) row indices: random rows, or whole random episodes.

    Rows of one episode are strongly correlated, so random rows overstate generalization to
    new episodes; with ``episodes`` (an id per row) whole episodes are held out until
    ``val_fraction`` of the rows is reached, always keeping one episode for training.
    """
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


class EarlyStopping:
    """Early stopping on a validation loss: keeps the best epoch's weights of ``modules``.

    An epoch improves when its loss is below the best by more than ``1e-4 |best|``;
    :meth:`update` says to stop after ``patience`` epochs without improvement (never before
    ``min_epochs``), :meth:`restore` loads the best weights back.
    """

    def __init__(self, modules: Sequence[nn.Module], patience: int, min_epochs: int = 1):
        self.modules, self.patience, self.min_epochs = list(modules), patience, min_epochs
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


class Prediction(NamedTuple):
    """What a model's ``forward(rows)`` returns: the ensemble's ``[M, B, T]`` mean and
    log-variance, and ``extra``: anything computed on the way that an auxiliary loss reuses
    (CaDM: the context), so it is not recomputed."""

    mean: Tensor
    logvar: Tensor
    extra: Any = None


@dataclass(frozen=True)
class AuxLoss:
    """An extra training term ``weight * fn(rows, prediction)`` added to every minibatch's
    loss (not to the validation loss). ``rows`` are the minibatch's row ids, ``prediction``
    the :class:`Prediction` of the forward pass."""

    name: str
    weight: float
    fn: Callable[[Tensor, Prediction], Tensor]


class RowSplit(NamedTuple):
    """Validation and training row ids (on the trainer's device)."""

    val: Tensor
    train: Tensor


class EnsembleTrainer:
    """Fits an ensemble (and any modules feeding it) with the protocol of the module doc.

    Args:
        settings: optimizer, minibatch and early-stopping settings.
        seed: seeds the split, the bootstrap and the minibatch orders.
        device: where row ids and weights live.

    Call :meth:`split` first (normalizers come from its training rows), then :meth:`fit`.
    """

    def __init__(self, settings: TrainSettings, seed: int, device: str | torch.device = "cpu"):
        self.settings, self.device = settings, torch.device(device)
        self.generator = torch.Generator().manual_seed(int(seed))

    def split(self, n: int, val_fraction: float, episodes: np.ndarray | None = None) -> RowSplit:
        """Hold out ``val_fraction`` of ``n`` rows (whole episodes when ``episodes``)."""
        val, train = validation_split(n, val_fraction, episodes, self.generator)
        return RowSplit(val.to(self.device), train.to(self.device))

    def fit(
        self,
        ensemble: ProbabilisticEnsemble,
        forward: Callable[[Tensor], Prediction],
        targets: Tensor,
        rows: RowSplit,
        weights: Tensor | None = None,
        bootstrap: str = "resample",
        modules: Sequence[nn.Module] = (),
        aux_losses: Sequence[AuxLoss] = (),
        progress: bool = False,
        desc: str = "fit",
    ) -> dict:
        """Train ``ensemble`` (and ``modules``, e.g. a context encoder) on normalized targets.

        Args:
            ensemble: the ensemble whose bound penalty is added to the loss.
            forward: row ids -> :class:`Prediction`. Row ids are ``[B]`` (every member the
                same rows) or, with ``bootstrap="resample"`` in training, ``[M, B]``.
            targets: ``[N, T]`` normalized targets of all rows.
            rows: from :meth:`split`.
            weights: ``[N]`` per-row loss weights (training and validation), or None.
            bootstrap: ``"resample"``: each member's minibatches are drawn from its own
                bootstrap resample of the training rows (``forward`` gets ``[M, B]``);
                ``"counts"``: all members share each minibatch's rows and a member weights
                a row by how often its resample drew it (a shared encoder then runs once
                per row instead of once per member).
            modules: trained with the ensemble (same optimizer and early stopping).
            aux_losses: extra training terms, each added as ``weight * fn(rows, pred)``.

        Returns ``{"train_loss": [...], "val_loss": [...], "lr": [...], "epochs": n,
        "best_epoch": i, "best_val_loss": v}`` plus ``"<name>_loss": [...]`` per auxiliary
        loss (epoch means, unweighted). Losses exclude the penalty and the auxiliary terms;
        without validation rows the validation loss is the training loss. The best epoch's
        weights are restored and every module is left in eval mode.
        """
        if bootstrap not in BOOTSTRAPS:
            raise ValueError(f"bootstrap must be one of {BOOTSTRAPS}, got {bootstrap!r}")
        st = self.settings
        trained = [ensemble, *modules]
        boot, row_weights = self._bootstrap(rows.train, targets.shape[0], ensemble.members,
                                            weights, bootstrap)  # fmt: skip
        step = _Step(ensemble, forward, targets, row_weights, bootstrap == "resample",
                     tuple(aux_losses), self._optimizer(trained), st.bound_coef)  # fmt: skip
        sched = None
        if st.lr_plateau:
            sched = torch.optim.lr_scheduler.ReduceLROnPlateau(step.opt, factor=0.1, patience=10)
        hist: dict = {"train_loss": [], "val_loss": [], "lr": []}
        hist.update({f"{a.name}_loss": [] for a in aux_losses})
        stopper = EarlyStopping(trained, st.patience, st.min_epochs)
        bar = _progress_bar(progress, st.max_epochs, desc)
        with single_thread():
            for epoch in range(st.max_epochs):
                v = self._epoch(step, trained, self._epoch_rows(boot, rows.train, bootstrap),
                                rows.val, weights, hist)  # fmt: skip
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
        for m in trained:
            m.eval()
        hist.update(epochs=len(hist["val_loss"]), best_epoch=stopper.best_epoch,
                    best_val_loss=stopper.best)  # fmt: skip
        return hist

    def _epoch(
        self,
        step: _Step,
        trained: Sequence[nn.Module],
        epoch_rows: Tensor,
        val: Tensor,
        weights: Tensor | None,
        hist: dict,
    ) -> float:
        """One training epoch, its losses and learning rate appended to ``hist``; the
        validation loss (the training loss without validation rows)."""
        for m in trained:
            m.train()
        train_loss, aux_means = step.epoch(epoch_rows, self.settings.batch_size)
        hist["train_loss"].append(train_loss)
        for aux, t in zip(step.aux_losses, aux_means, strict=True):
            hist[f"{aux.name}_loss"].append(t)
        v = train_loss
        if val.shape[0]:
            v = self.loss(trained, step.forward, step.targets, val, weights)
        hist["val_loss"].append(v)
        hist["lr"].append(step.opt.param_groups[0]["lr"])
        return v

    def _bootstrap(
        self, train: Tensor, n: int, members: int, weights: Tensor | None, bootstrap: str
    ) -> tuple[Tensor, Tensor | None]:
        """Each member's resample ``[M, n_tr]`` of the training rows, and the row weights
        the minibatches read: ``weights``, times each member's draw counts ``[M, n]`` with
        ``bootstrap="counts"``."""
        dev, n_tr = self.device, train.shape[0]
        boot = train[torch.randint(0, n_tr, (members, n_tr), generator=self.generator).to(dev)]
        if bootstrap != "counts":
            return boot, weights
        counts = torch.zeros(members, n, device=dev)
        counts.scatter_add_(1, boot, torch.ones(members, n_tr, device=dev))
        return boot, counts if weights is None else counts * weights

    def _epoch_rows(self, boot: Tensor, train: Tensor, bootstrap: str) -> Tensor:
        """One epoch's row order: each member's resample shuffled (``[M, n_tr]``), or the
        training rows shuffled once for all members (``[n_tr]``)."""
        gen, dev = self.generator, self.device
        if bootstrap == "resample":
            order = torch.argsort(torch.rand(*boot.shape, generator=gen), dim=1).to(dev)
            return torch.gather(boot, 1, order)
        return train[torch.randperm(train.shape[0], generator=gen).to(dev)]

    def _optimizer(self, trained: Sequence[nn.Module]) -> torch.optim.Adam:
        st = self.settings
        params = [p for m in trained for p in m.parameters()]
        return torch.optim.Adam(params, lr=st.lr, weight_decay=st.weight_decay)

    @staticmethod
    @torch.no_grad()
    def loss(
        modules: Sequence[nn.Module],
        forward: Callable[[Tensor], Prediction],
        targets: Tensor,
        rows: Tensor,
        weights: Tensor | None = None,
    ) -> float:
        """Weighted NLL of ``rows`` (every member on every row), modules in eval mode."""
        for m in modules:
            m.eval()
        tot = 0.0
        for start in range(0, rows.shape[0], VAL_CHUNK):
            r = rows[start : start + VAL_CHUNK]
            pred = forward(r)
            w = None if weights is None else weights[r]
            tot += float(gaussian_nll(pred.mean, pred.logvar, targets[r], w)) * r.shape[0]
        return tot / rows.shape[0]


def _progress_bar(progress: bool, total: int, desc: str) -> Any:
    """A tqdm bar over the epochs when ``progress`` (tqdm is imported only then)."""
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, leave=False)


@dataclass(frozen=True)
class _Step:
    """What every minibatch of one fit needs: the forward pass, the targets and weights,
    the auxiliary terms and the optimizer."""

    ensemble: ProbabilisticEnsemble
    forward: Callable[[Tensor], Prediction]
    targets: Tensor
    row_weights: Tensor | None
    resample: bool  # row weights indexed per row (resample) or per member and row (counts)
    aux_losses: tuple[AuxLoss, ...]
    opt: torch.optim.Optimizer
    bound_coef: float

    def epoch(self, epoch_rows: Tensor, batch_size: int) -> tuple[float, list[float]]:
        """One pass over ``epoch_rows`` in minibatches; the mean training loss (without the
        penalty and auxiliary terms) and each auxiliary term's mean."""
        tot, cnt = 0.0, 0
        aux_tot = [0.0] * len(self.aux_losses)
        for start in range(0, epoch_rows.shape[-1], batch_size):
            batch = epoch_rows[..., start : start + batch_size]
            loss, terms = self.minibatch(batch)
            tot += loss * batch.shape[-1]
            cnt += batch.shape[-1]
            for i, term in enumerate(terms):
                aux_tot[i] += term * batch.shape[-1]
        return tot / cnt, [t / cnt for t in aux_tot]

    def minibatch(self, batch: Tensor) -> tuple[float, list[float]]:
        """One optimizer step on ``batch``; its NLL and auxiliary terms (detached)."""
        pred = self.forward(batch)
        w = None
        if self.row_weights is not None:
            w = self.row_weights[batch] if self.resample else self.row_weights[:, batch]
        loss = gaussian_nll(pred.mean, pred.logvar, self.targets[batch], w)
        full = loss + self.bound_coef * self.ensemble.bound_penalty()
        terms = []
        for aux in self.aux_losses:
            term = aux.fn(batch, pred)
            full = full + aux.weight * term
            terms.append(float(term.detach()))
        self.opt.zero_grad(set_to_none=True)
        full.backward()
        self.opt.step()
        return float(loss.detach()), terms
