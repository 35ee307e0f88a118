"""The shared ensemble trainer: its loss against scipy, minibatching and bootstrap, the
auxiliary-loss hook, early stopping, the plateau schedule, and the situation weights."""

import math

import numpy as np
import pytest
import torch
from scipy.stats import norm
from torch import nn

from sa_agents.pets.ensemble import ProbabilisticEnsemble
from sa_agents.pets.spec import TrainSettings
from sa_agents.pets.trainer import (
    AuxLoss,
    EarlyStopping,
    EnsembleTrainer,
    Prediction,
    gaussian_nll,
    situation_weights,
)

M, N, IN, OUT = 3, 50, 2, 2


def identical_members(seed: int = 0) -> ProbabilisticEnsemble:
    """An ensemble whose members all carry member 0's weights (so they predict alike)."""
    torch.manual_seed(seed)
    net = ProbabilisticEnsemble(IN, OUT, members=M, hidden=8)
    with torch.no_grad():
        for p in net.parameters():
            if p.shape[0] == M:
                p.copy_(p[:1].expand_as(p))
    return net


def toy(seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(N, IN, generator=g) * 2 - 1
    y = torch.stack([x[:, 0] * 2, x[:, 1] ** 2], 1) + 0.1 * torch.randn(N, OUT, generator=g)
    w = torch.rand(N, generator=g) + 0.5
    return x, y, w


def recording_forward(net: ProbabilisticEnsemble, x: torch.Tensor, log: list):
    """``forward`` for the trainer that records every training minibatch's row ids."""

    def forward(rows: torch.Tensor) -> Prediction:
        if net.training:
            log.append(rows.clone())
        xb = x[rows] if rows.ndim == 2 else x[rows].expand(M, -1, -1)
        return Prediction(*net(xb), extra=rows)

    return forward


def scipy_terms(net: ProbabilisticEnsemble, x: torch.Tensor, y: torch.Tensor) -> np.ndarray:
    """Per-row ``mean_j ||mu - y||^2 / sigma^2 + log sigma^2`` from scipy's normal log-density:
    ``-2 log N(y; mu, sigma) - log 2 pi`` (member 0; every member is the same)."""
    with torch.no_grad():
        mean, logvar = net(x.expand(M, -1, -1))
    mu, sd = mean[0].double().numpy(), np.exp(0.5 * logvar[0].double().numpy())
    return (-2 * norm.logpdf(y.double().numpy(), mu, sd) - math.log(2 * math.pi)).mean(1)


def frozen(**kw) -> TrainSettings:
    """lr 0: Adam leaves the weights exactly as they are, so every loss is the initial one."""
    return TrainSettings(**{"lr": 0.0, "batch_size": 16, "max_epochs": 2, "patience": 5, **kw})


def test_gaussian_nll_matches_hand_formula():
    torch.manual_seed(1)
    mean, logvar, y = torch.randn(2, 6, 3), torch.randn(2, 6, 3), torch.randn(6, 3)
    w = torch.rand(6)
    hand = 0.0
    for m in range(2):
        for i in range(6):
            per = sum(
                (mean[m, i, j] - y[i, j]) ** 2 / math.exp(logvar[m, i, j]) + logvar[m, i, j]
                for j in range(3)
            )
            hand += w[i] * per / 3
    hand /= 2 * 6
    torch.testing.assert_close(gaussian_nll(mean, logvar, y, w), torch.as_tensor(hand).float())
    unweighted = gaussian_nll(mean, logvar, y)
    torch.testing.assert_close(unweighted, gaussian_nll(mean, logvar, y, torch.ones(6)))


def test_losses_match_scipy_with_identical_members():
    """Validation loss = weighted mean of scipy's per-row term over the validation rows;
    training loss = the same over the rows each member drew, minibatch by minibatch."""
    x, y, w = toy()
    net = identical_members()
    trainer = EnsembleTrainer(frozen(), seed=3)
    rows = trainer.split(N, 0.2)
    log: list = []
    hist = trainer.fit(net, recording_forward(net, x, log), y, rows, w)
    term = scipy_terms(net, x, y) * w.double().numpy()
    val = rows.val.numpy()
    assert len(val) == 10 and not set(val) & set(rows.train.numpy())
    assert hist["val_loss"] == pytest.approx([term[val].mean()] * 2, rel=1e-6)
    n_tr, per_epoch = len(rows.train), math.ceil(len(rows.train) / 16)
    assert len(log) == 2 * per_epoch and all(b.shape[0] == M for b in log)
    for epoch in range(2):
        batches = log[epoch * per_epoch : (epoch + 1) * per_epoch]
        expect = sum(term[b.numpy()].mean() * b.shape[1] for b in batches) / n_tr
        assert hist["train_loss"][epoch] == pytest.approx(expect, rel=1e-6)
    assert hist["lr"] == [0.0, 0.0] and hist["epochs"] == 2 and hist["best_epoch"] == 0


def test_resample_bootstrap_is_fixed_per_member_and_reshuffled_per_epoch():
    x, y, _ = toy()
    net = identical_members()
    trainer = EnsembleTrainer(frozen(max_epochs=3), seed=0)
    rows = trainer.split(N, 0.2)
    log: list = []
    trainer.fit(net, recording_forward(net, x, log), y, rows)
    epochs = [torch.cat(log[i * 3 : (i + 1) * 3], dim=1) for i in range(3)]  # [M, n_tr] each
    train = set(rows.train.tolist())
    for e in epochs:
        assert e.shape == (M, 40) and set(e.flatten().tolist()) <= train
        for m in range(M):  # the same multiset of rows (member m's resample) every epoch
            assert sorted(e[m].tolist()) == sorted(epochs[0][m].tolist())
    assert not torch.equal(epochs[0], epochs[1])  # in a new order
    assert len({tuple(sorted(e.tolist())) for e in epochs[0]}) == M  # members differ


def test_counts_bootstrap_shares_rows_and_visits_each_training_row_once():
    x, y, w = toy()
    net = identical_members()
    trainer = EnsembleTrainer(frozen(), seed=1)
    rows = trainer.split(N, 0.2)
    log: list = []
    hist = trainer.fit(net, recording_forward(net, x, log), y, rows, w, bootstrap="counts")
    assert all(b.ndim == 1 for b in log)
    for e in (torch.cat(log[:3]), torch.cat(log[3:])):
        assert sorted(e.tolist()) == sorted(rows.train.tolist())
    term = scipy_terms(net, x, y) * w.double().numpy()
    assert hist["val_loss"][0] == pytest.approx(term[rows.val.numpy()].mean(), rel=1e-6)
    with pytest.raises(ValueError, match="bootstrap"):
        trainer.fit(net, recording_forward(net, x, []), y, rows, bootstrap="jackknife")


def test_aux_loss_hook_gets_the_batch_and_enters_with_its_weight():
    """The hook sees each minibatch's rows and its Prediction (``extra`` included); its term
    reaches the optimized loss times ``weight`` (the gradient on a parameter only the hook
    uses is exactly the weight) and never the reported training or validation loss."""
    x, y, _ = toy()
    probe = nn.Linear(1, 1, bias=False)
    with torch.no_grad():
        probe.weight.fill_(2.0)
    grads: list = []
    probe.weight.register_hook(lambda g: grads.append(g.clone()))
    calls: list = []

    def probe_term(rows: torch.Tensor, pred: Prediction) -> torch.Tensor:
        calls.append((rows, pred))
        return probe.weight.sum()

    def run(aux: list) -> tuple[dict, list]:
        net, log = identical_members(), []
        trainer = EnsembleTrainer(frozen(), seed=2)
        rows = trainer.split(N, 0.2)
        fwd = recording_forward(net, x, log)
        hist = trainer.fit(net, fwd, y, rows, bootstrap="counts", modules=[probe],
                           aux_losses=aux)  # fmt: skip
        return hist, log

    with_aux, log = run([AuxLoss("probe", 0.37, probe_term)])
    without, _ = run([])
    assert len(calls) == len(log) == len(grads) == 6
    for (rows, pred), batch in zip(calls, log, strict=True):
        assert torch.equal(rows, batch) and torch.equal(pred.extra, batch)
        assert pred.mean.shape == (M, len(batch), OUT)
    assert all(torch.equal(g, torch.full((1, 1), 0.37)) for g in grads)
    assert with_aux["probe_loss"] == [2.0, 2.0]  # epoch means of the unweighted term
    assert with_aux["train_loss"] == without["train_loss"]
    assert with_aux["val_loss"] == without["val_loss"]
    assert "probe_loss" not in without


def test_early_stopping_keeps_the_best_epoch_and_its_weights():
    """Stops ``patience`` epochs after the best (improvement = more than 1e-4 relative,
    never before ``min_epochs``) and restores that epoch's weights."""
    p = nn.Parameter(torch.zeros(1))
    holder = nn.Module()
    holder.p = p
    losses = [5.0, 4.0, 4.5, 3.9996, 4.2]  # 3.9996 is not below 4 - 4e-4: not better
    stopper = EarlyStopping([holder], patience=2)
    stops = []
    for epoch, loss in enumerate(losses):
        with torch.no_grad():
            p.fill_(epoch)
        stops.append(stopper.update(epoch, loss))
        if stops[-1]:
            break
    assert stops == [False, False, False, True]
    assert (stopper.best, stopper.best_epoch) == (4.0, 1)
    stopper.restore()
    assert float(p) == 1.0
    patient = EarlyStopping([holder], patience=2, min_epochs=6)
    assert not any(patient.update(e, v) for e, v in enumerate(losses))


def test_fit_restores_the_best_epoch():
    x, y, w = toy()
    net = ProbabilisticEnsemble(IN, OUT, members=M, hidden=8)
    settings = TrainSettings(lr=0.3, batch_size=8, max_epochs=60, patience=3)
    trainer = EnsembleTrainer(settings, seed=0)
    rows = trainer.split(N, 0.3)
    fwd = recording_forward(net, x, [])
    hist = trainer.fit(net, fwd, y, rows, w)
    assert hist["epochs"] < 60 and hist["epochs"] - 1 - hist["best_epoch"] == 3
    assert hist["best_val_loss"] == min(hist["val_loss"]) < hist["val_loss"][-1]
    assert EnsembleTrainer.loss([net], fwd, y, rows.val, w) == hist["best_val_loss"]
    assert not net.training


def test_plateau_schedule_cuts_the_learning_rate():
    """A constant validation loss: ReduceLROnPlateau (factor 0.1, patience 10) cuts the rate
    after the 11th epoch without improvement; without ``lr_plateau`` it stays."""
    net = ProbabilisticEnsemble(IN, OUT, members=M, hidden=8)
    y = torch.zeros(N, OUT)

    def constant(rows: torch.Tensor) -> Prediction:
        zeros = torch.zeros(M, rows.shape[-1], OUT)
        return Prediction(zeros, zeros)

    for plateau, tail in ((True, 1e-3), (False, 1e-2)):
        trainer = EnsembleTrainer(
            TrainSettings(lr=1e-2, max_epochs=14, patience=20, lr_plateau=plateau), seed=0
        )
        hist = trainer.fit(net, constant, y, trainer.split(N, 0.2))
        assert hist["lr"][:12] == [1e-2] * 12
        assert hist["lr"][12:] == pytest.approx([tail] * 2, rel=1e-12)


def test_situation_weights_formula():
    ids = np.array([0] * 8 + [1] * 2)
    raw = situation_weights(ids, normalize=False)
    assert np.allclose(raw[:8], 10 / 8) and np.allclose(raw[8:], 10 / 2)
    w = situation_weights(ids)
    assert w.mean() == pytest.approx(1.0)
    assert w[:8].sum() == pytest.approx(w[8:].sum())  # every situation weighs the same in total
    with_unknown = situation_weights(np.array([-1, -1, 0, 0, 0, 1]))
    assert np.allclose(with_unknown, [1, 1, 2 / 3, 2 / 3, 2 / 3, 2])  # -1: not a situation
    rows = np.array([[0.1, 2.0]] * 3 + [[0.5, 1.0]])
    assert np.allclose(situation_weights(rows, normalize=False), [4 / 3] * 3 + [4])
