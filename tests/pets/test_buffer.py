"""Transition datasets: growth, file round trip, corrupt files, annotation, collection."""

import numpy as np
import pytest

from sa_agents.pets.buffer import (
    TransitionDataset,
    annotate_situations,
    collect,
    read_dataset,
    write_dataset,
)
from sa_agents.situation import SituationIdentifier, TransitionFeaturizer
from sa_agents.util import save_npz_atomic
from sa_envs.core.state import GROUND_STATE_LAYOUT


def random_dataset(n=50, k=2, seed=0) -> TransitionDataset:
    rng = np.random.default_rng(seed)
    ds = TransitionDataset(12, 2, k, meta={"env_id": "toy"})
    for t in range(n):
        ds.add(
            rng.normal(size=12),
            rng.normal(size=2),
            rng.normal(size=12),
            rng.normal(size=k) if k else None,
            situation_id=t % 3 - 1,
            latent=t % 4,
            episode=t // 20,
        )
    return ds


def test_add_grows_and_views_are_consistent():
    ds = random_dataset(50)
    assert len(ds) == 50
    assert ds.states.shape == ds.next_states.shape == (50, 12)
    assert ds.actions.shape == (50, 2) and ds.symbols.shape == (50, 2)
    assert ds.episodes.tolist() == [t // 20 for t in range(50)]
    other = random_dataset(7, seed=1)
    ds.extend(other)
    assert len(ds) == 57
    np.testing.assert_array_equal(ds.states[50:], other.states)
    sub = ds.subset(ds.episodes == 1)
    assert len(sub) == 20 and np.all(sub.episodes == 1)
    with pytest.raises(ValueError):
        ds.extend(random_dataset(3, k=0))
    with pytest.raises(ValueError, match="symbol"):
        ds.add(np.zeros(12), np.zeros(2), np.zeros(12))


@pytest.mark.parametrize("k", [0, 2])
def test_save_load_round_trip(tmp_path, k):
    ds = random_dataset(33, k=k)
    path = write_dataset(tmp_path / "d.npz", ds)
    back = read_dataset(path)
    assert back.meta == ds.meta and len(back) == 33
    for key, v in ds.arrays().items():
        np.testing.assert_array_equal(getattr(back, key), v)
        assert getattr(back, key).dtype == v.dtype
    assert not list(tmp_path.glob("*.tmp"))  # atomic write leaves no temp file
    assert len(TransitionDataset.load(ds.save(tmp_path / "e.npz"))) == 33


def test_corrupt_or_foreign_files_raise_clear_errors(tmp_path):
    path = write_dataset(tmp_path / "d.npz", random_dataset(10))
    raw = path.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="corrupt"):
        read_dataset(tmp_path / "trunc.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="corrupt"):
        read_dataset(tmp_path / "junk.npz")
    np.savez(tmp_path / "plain.npz", states=np.zeros((2, 12)))
    with pytest.raises(ValueError):
        read_dataset(tmp_path / "plain.npz")
    save_npz_atomic(
        tmp_path / "lib.npz", {"format": "sa_agents.situation_library", "version": 1}, {}
    )
    with pytest.raises(ValueError, match="expected"):
        read_dataset(tmp_path / "lib.npz")
    header = {"format": "sa_agents.transition_dataset", "version": 99}
    save_npz_atomic(tmp_path / "new.npz", header, random_dataset(3).arrays())
    with pytest.raises(ValueError, match="version"):
        read_dataset(tmp_path / "new.npz")
    arrays = dict(random_dataset(5).arrays())
    arrays["actions"] = arrays["actions"][:3]
    header = {"format": "sa_agents.transition_dataset", "version": 1}
    save_npz_atomic(tmp_path / "bad.npz", header, arrays)
    with pytest.raises(ValueError, match="inconsistent"):
        read_dataset(tmp_path / "bad.npz")
    with pytest.raises(FileNotFoundError):
        read_dataset(tmp_path / "missing.npz")


def test_annotation_is_causal_and_matches_a_manual_run():
    rng = np.random.default_rng(0)
    n = 160
    s = rng.normal(size=(n, 12))
    s2 = s + np.where(np.arange(n)[:, None] < 80, 0.1, 2.0) * rng.normal(size=(n, 12))
    arrays = {"states": s, "actions": rng.normal(size=(n, 2)), "next_states": s2}
    arrays["episodes"] = (np.arange(n) >= 120).astype(np.int64)
    ds = TransitionDataset.from_arrays(arrays)
    kw = {"tau": 1.0, "min_support": 20, "warmup": 60}
    out, ident = annotate_situations(ds, GROUND_STATE_LAYOUT, **kw)
    assert out.symbols.shape == (n, ident.symbol_dim) and len(ident.library) >= 1
    assert out.situation_ids[0] == -1 and np.all(out.symbols[0] == 0)
    assert out.situation_ids[120] == -1  # new episode: nothing known before its first step
    feat = TransitionFeaturizer(GROUND_STATE_LAYOUT, 2)
    ref = SituationIdentifier(feat.dim, **kw)
    for t in range(119):  # row t+1 holds what the identifier said after transition t
        r = ref.step(feat(s[t], arrays["actions"][t], s2[t]))
        assert out.situation_ids[t + 1] == r.id
        np.testing.assert_array_equal(out.symbols[t + 1], r.symbol)


def test_collect_records_latents_and_symbols():
    ds = collect("sa_envs/UGV-Terrain-D1-v0", 25, seed=3, max_episode_steps=10)
    assert len(ds) == 25 and ds.symbol_dim == 0
    assert ds.episodes.tolist() == [t // 10 for t in range(25)]
    assert np.all(ds.latents >= 0)
    np.testing.assert_array_equal(
        ds.next_states[:9], ds.states[1:10]
    )  # contiguous within an episode
    assert np.all(np.abs(ds.actions) <= np.array([1.0, np.pi / 2]) + 1e-6)

    calls = []

    class Hold:
        def reset(self):
            calls.append("reset")

        def __call__(self, obs, info, rng):
            return np.array([0.5, 0.0])

    ds = collect(
        "sa_envs/UGV-Terrain-D1-v0", 12, policy=Hold(), situation=True, seed=0,
        identifier_kwargs={"preset": "paper"},
    )  # fmt: skip
    assert ds.symbol_dim == 1 and np.all(ds.actions == [0.5, 0.0]) and calls == ["reset"]
    assert np.all(ds.situation_ids == -1)  # 12 steps: still in the identifier's warm-up
