"""DynamicsModel: features, situation weighting, training, step(), evaluate(), persistence."""

import math

import numpy as np
import pytest
import torch

from sa_agents.pets.inputs import wrap_angle
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.spec import ModelSpec
from sa_agents.pets.trainer import validation_split
from sa_agents.util import single_thread
from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT

SMALL = {"members": 3, "hidden": 32, "batch_size": 32}


def toy_data(n=600, seed=0, rare=0.1):
    """Unicycle-like transitions; situation 1 (a fraction ``rare``) halves the speed."""
    rng = np.random.default_rng(seed)
    s = rng.normal(size=(n, 12))
    s[:, 5] = rng.uniform(-math.pi, math.pi, n)
    a = rng.uniform(-1, 1, size=(n, 2))
    sid = (rng.random(n) < rare).astype(np.int64)
    gain = np.where(sid == 1, -0.5, 1.0)
    s2 = s.copy()
    s2[:, 0] += gain * a[:, 0] * np.cos(s[:, 5]) * 0.5
    s2[:, 1] += gain * a[:, 0] * np.sin(s[:, 5]) * 0.5
    s2[:, 5] = np.asarray(wrap_angle(torch.tensor(s[:, 5] + a[:, 1] * 0.5)))
    s2[:, :6] += 0.01 * rng.normal(size=(n, 6))
    return s, a, s2, sid[:, None].astype(np.float64), sid


def test_presets_and_spec_helpers():
    sa = ModelSpec.ground_sa()
    assert sa.inputs == ("symbol", "roll", "pitch", "yaw", "action")
    assert sa.targets == ("x", "y", "z", "roll", "pitch", "yaw")
    assert sa.without_symbol() == ModelSpec.ground_pets()
    assert ModelSpec.ground_pets().with_symbol() == sa
    q = ModelSpec.quadx_sa()
    assert q.arch == "resmlp" and q.lr_plateau and len(q.targets) == 12
    assert not ModelSpec.quadx_pets().uses_symbol
    assert ModelSpec.from_dict(q.to_dict()) == q
    for spec, dim in [
        (ModelSpec.pe_y(), 2 + 2),
        (ModelSpec.ground_pets(), 6 + 2),
        (ModelSpec.pe_rpy_vw(), 6 + 3 + 2),
        (ModelSpec.full(), 3 + 6 + 3 + 2),
        (ModelSpec.ground_sa(), 1 + 6 + 2),
    ]:
        assert DynamicsModel(spec, GROUND_STATE_LAYOUT, 2).features.dim == dim
    assert DynamicsModel(q, QUADX_STATE_LAYOUT, 4, symbol_dim=3).features.dim == 3 + 15 + 4


def test_fit_reduces_loss_and_history():
    s, a, s2, sym, sid = toy_data()
    m = DynamicsModel(
        ModelSpec.ground_sa(max_epochs=40, patience=40, **SMALL), GROUND_STATE_LAYOUT, 2
    )
    h = m.fit(s, a, s2, sym, sid)
    assert h["epochs"] == len(h["train_loss"]) == len(h["val_loss"]) == 40
    assert h["best_val_loss"] == min(h["val_loss"]) < 0.5 * h["val_loss"][0]
    mean, var = m.predict(s[:50], a[:50], sym[:50])
    assert mean.shape == var.shape == (3, 50, 6) and np.all(var > 0)
    with pytest.raises(ValueError, match="symbol"):
        m.predict(s[:5], a[:5])


def test_fit_reproduces_the_numbers_of_the_old_fit_loop():
    """Pinned from ``DynamicsModel.fit``'s own loop before the shared trainer (issue 10): the
    move changed no arithmetic, and a later change to it must be deliberate."""
    s, a, s2, sym, sid = toy_data(200)
    m = DynamicsModel(ModelSpec.ground_sa(max_epochs=3, **SMALL), GROUND_STATE_LAYOUT, 2)
    h = m.fit(s, a, s2, sym, sid)
    assert h["train_loss"] == pytest.approx([0.8497281, 0.8115768, 0.7792489], abs=1e-6)
    assert h["val_loss"] == pytest.approx([0.7791147, 0.7670139, 0.7574324], abs=1e-6)
    assert m.predict(s[:1], a[:1], sym[:1])[0][0, 0, 0] == pytest.approx(-0.0141236, abs=1e-6)


def test_each_fit_starts_from_fresh_weights():
    """The MBRL loop retrains from scratch every episode: a second fit must not depend on
    what the first one saw (and reinit=False continues instead)."""
    s, a, s2, sym, sid = toy_data()
    spec = ModelSpec.ground_sa(max_epochs=3, patience=3, **SMALL)
    one, two = (DynamicsModel(spec, GROUND_STATE_LAYOUT, 2) for _ in range(2))
    one.fit(s[:200], a[:200], s2[:200], sym[:200], sid[:200])
    two.fit(s[200:], a[200:], s2[200:], sym[200:], sid[200:])
    for m in (one, two):
        m.fit(s, a, s2, sym, sid)
    np.testing.assert_array_equal(
        one.predict(s[:20], a[:20], sym[:20])[0], two.predict(s[:20], a[:20], sym[:20])[0]
    )
    warm = DynamicsModel(spec, GROUND_STATE_LAYOUT, 2)
    warm.fit(s[:200], a[:200], s2[:200], sym[:200], sid[:200])
    warm.fit(s, a, s2, sym, sid, reinit=False)
    assert not np.array_equal(
        warm.predict(s[:20], a[:20], sym[:20])[0], one.predict(s[:20], a[:20], sym[:20])[0]
    )


def test_validation_by_episode_holds_out_whole_episodes():
    ep = np.repeat(np.arange(10), 30)
    val, train = validation_split(len(ep), 0.2, ep, torch.Generator().manual_seed(0))
    assert len(val) + len(train) == len(ep) and len(val) >= 0.2 * len(ep)
    assert not set(ep[val.numpy()]) & set(ep[train.numpy()])
    s, a, s2, sym, sid = toy_data(300)
    m = DynamicsModel(ModelSpec.ground_sa(max_epochs=3, **SMALL), GROUND_STATE_LAYOUT, 2)
    assert m.fit(s, a, s2, sym, sid, episodes=ep)["epochs"] == 3
    with pytest.raises(ValueError, match="2 episodes"):
        m.fit(s, a, s2, sym, sid, episodes=np.zeros(300, dtype=int))


def test_early_stopping_and_plateau_schedule():
    s, a, s2, sym, sid = toy_data(400)
    spec = ModelSpec.quadx_sa(hidden=32, members=2, max_epochs=200, patience=3, lr=0.05)
    m = DynamicsModel(spec, GROUND_STATE_LAYOUT, 2)
    h = m.fit(s, a, s2, sym, sid)
    assert h["epochs"] < 200 and h["epochs"] - 1 - h["best_epoch"] == 3


def test_weighting_fits_rare_situation_better():
    """Without the symbol the model must compromise; weighting pulls it toward the rare one."""
    s, a, s2, _, sid = toy_data(1000, rare=0.05)
    scores = {}
    for weighted in (False, True):
        spec = ModelSpec.ground_pets(weight_by_situation=weighted, max_epochs=30, **SMALL)
        m = DynamicsModel(spec, GROUND_STATE_LAYOUT, 2, seed=1)
        m.fit(s, a, s2, situation_ids=sid)
        scores[weighted] = m.evaluate(s[sid == 1], a[sid == 1], s2[sid == 1])["mse"]
    assert scores[True] < 0.5 * scores[False]


def test_symbol_helps_on_toy_data():
    s, a, s2, sym, sid = toy_data(1000, rare=0.3)
    te = toy_data(400, seed=1, rare=0.3)
    res = {}
    for spec in (
        ModelSpec.ground_sa(max_epochs=40, **SMALL),
        ModelSpec.ground_pets(max_epochs=40, **SMALL),
    ):
        m = DynamicsModel(spec, GROUND_STATE_LAYOUT, 2)
        m.fit(s, a, s2, sym, sid)
        res[spec.uses_symbol] = m.evaluate(te[0], te[1], te[2], te[3])
    assert res[True]["nll"] < res[False]["nll"] and res[True]["mse"] < res[False]["mse"]
    assert res[True]["nll"] <= res[True]["nll_members"] + 1e-6  # mixture >= mean of members
    assert set(res[True]["nll_per_dim"]) == set(ModelSpec.ground_sa().targets)


@pytest.fixture(scope="module")
def fitted():
    s, a, s2, sym, sid = toy_data(400)
    m = DynamicsModel(ModelSpec.ground_sa(max_epochs=10, **SMALL), GROUND_STATE_LAYOUT, 2)
    m.fit(s, a, s2, sym, sid)
    return m, (s, a, s2, sym)


def test_step_uses_the_chosen_member_and_wraps_angles(fitted):
    m, (s, a, _, sym) = fitted
    B = 60
    st, at, sy = torch.tensor(s[:B]), torch.tensor(a[:B]), torch.tensor(sym[:B])
    st[:, 5] = math.pi - 1e-3  # any positive yaw change must wrap
    members = torch.tensor(np.random.default_rng(0).integers(0, 3, B))
    with single_thread():
        out = m.step(st, at, sy, members, sample=False)
    assert out.shape == (B, 12) and out.dtype == st.dtype
    mean, _ = m.predict(st.numpy(), a[:B], sym[:B])
    chosen = mean[members.numpy(), np.arange(B)]  # [B, 6] deltas of x, y, z, roll, pitch, yaw
    tgt = [0, 1, 2, 3, 4, 5]
    expect = st.numpy()[:, tgt] + chosen
    expect[:, 3:] = (expect[:, 3:] + math.pi) % (2 * math.pi) - math.pi
    np.testing.assert_allclose(out.numpy()[:, tgt], expect, atol=1e-4)
    np.testing.assert_array_equal(out.numpy()[:, 6:], st.numpy()[:, 6:])  # held
    assert torch.all(out[:, 3:6].abs() <= math.pi)
    # a different member choice changes the result; sampling is reproducible with a generator
    assert not torch.allclose(out, m.step(st, at, sy, (members + 1) % 3, sample=False))
    g1, g2 = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    s1 = m.step(st, at, sy, members, generator=g1)
    torch.testing.assert_close(s1, m.step(st, at, sy, members, generator=g2))
    assert not torch.allclose(s1, out)
    # one symbol for all candidates
    one = m.step(st, at, sy[0], members, sample=False)
    torch.testing.assert_close(one, m.step(st, at, sy[:1].expand(B, -1), members, sample=False))


def test_state_dict_round_trip(fitted, tmp_path):
    m, (s, a, s2, sym) = fitted
    path = tmp_path / "model.pt"
    torch.save(m.state_dict(), path)
    m2 = DynamicsModel.from_state_dict(torch.load(path, weights_only=True), GROUND_STATE_LAYOUT)
    for x, y in zip(m.predict(s, a, sym), m2.predict(s, a, sym), strict=True):
        np.testing.assert_array_equal(x, y)
    assert m2.spec == m.spec
    assert m.evaluate(s, a, s2, sym) == m2.evaluate(s, a, s2, sym)
    with pytest.raises(ValueError, match="layout"):
        DynamicsModel.from_state_dict(m.state_dict(), QUADX_STATE_LAYOUT)
    with pytest.raises(ValueError):
        DynamicsModel.from_state_dict({"format": "something else"}, GROUND_STATE_LAYOUT)


def test_bad_inputs_are_rejected():
    m = DynamicsModel(ModelSpec.ground_pets(**SMALL), GROUND_STATE_LAYOUT, 2)
    with pytest.raises(ValueError):
        m.fit(np.zeros((10, 11)), np.zeros((10, 2)), np.zeros((10, 11)))
    with pytest.raises(ValueError):
        m.fit(np.full((10, 12), np.nan), np.zeros((10, 2)), np.zeros((10, 12)))
    with pytest.raises(KeyError):
        DynamicsModel(ModelSpec(("speed",), ("x",)), GROUND_STATE_LAYOUT, 2)
