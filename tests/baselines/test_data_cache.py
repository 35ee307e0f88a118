"""The passive-dataset cache of ``sa-compare``: one simulation per seed, identical data whether
made or read, corrupt or foreign entries regenerated, concurrent workers waiting."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from baselines.compare.cli import main
from baselines.compare.data_cache import cached_dataset, entry_path
from sa_agents.pets.buffer import FIELDS, TransitionDataset

SPEC = {"source": "gates", "env_id": "sa_envs/QuadX-GatesWind-E2-v0", "steps": 7, "seed": 3}


def _dataset(seed: int = 0) -> TransitionDataset:
    rng = np.random.default_rng(seed)
    ds = TransitionDataset(3, 2, 0, {"made_by": "test"})
    for t in range(7):
        ds.add(rng.normal(size=3), rng.normal(size=2), rng.normal(size=3), latent=t % 2,
               episode=t // 4)  # fmt: skip
    return ds


class Maker:
    """A ``make`` that counts its calls and can be slow (to overlap two workers)."""

    def __init__(self, delay: float = 0.0):
        self.calls, self.delay = 0, delay

    def __call__(self) -> TransitionDataset:
        self.calls += 1
        time.sleep(self.delay)
        return _dataset()


def _same(a: TransitionDataset, b: TransitionDataset) -> None:
    for k in FIELDS:
        np.testing.assert_array_equal(a.arrays()[k], b.arrays()[k], err_msg=k)
    assert a.meta == b.meta


def test_the_second_job_reads_what_the_first_made(tmp_path):
    make = Maker()
    first = cached_dataset(tmp_path, SPEC, make)
    second = cached_dataset(tmp_path, SPEC, make)
    assert make.calls == 1
    _same(first, second)
    _same(first, TransitionDataset.load(entry_path(tmp_path, SPEC)))
    assert first.meta == {"made_by": "test", "cache_spec": SPEC}
    np.testing.assert_array_equal(first.states, _dataset().states)  # the data make() gave


def test_no_cache_dir_simulates_every_time(tmp_path):
    make = Maker()
    cached_dataset(None, SPEC, make)
    cached_dataset(None, SPEC, make)
    assert make.calls == 2 and not list(tmp_path.iterdir())


def test_the_entry_name_says_what_it_holds_and_hashes_the_rest(tmp_path):
    p = entry_path(tmp_path, SPEC)
    assert p.parent == tmp_path
    assert p.name.startswith("gates-QuadX-GatesWind-E2-v0-n7-s3-") and p.suffix == ".npz"
    assert entry_path(tmp_path, {**SPEC, "config": {"noise": 0.1}}) != p
    assert entry_path(tmp_path, dict(reversed(list(SPEC.items())))) == p  # key order is moot
    with pytest.raises(ValueError, match="lacks"):
        entry_path(tmp_path, {"source": "gates", "env_id": "x", "steps": 1})


def test_a_corrupt_entry_is_regenerated_with_a_warning(tmp_path, capsys):
    path = entry_path(tmp_path, SPEC)
    path.write_bytes(b"PK\x03\x04 truncated")
    make = Maker()
    ds = cached_dataset(tmp_path, SPEC, make)
    assert make.calls == 1 and "unreadable" in capsys.readouterr().err
    _same(ds, TransitionDataset.load(path))  # replaced by a good entry


def test_an_entry_of_another_spec_is_not_used(tmp_path, capsys):
    other = {**SPEC, "seed": 4}
    cached_dataset(tmp_path, other, Maker())
    entry_path(tmp_path, other).rename(entry_path(tmp_path, SPEC))  # a foreign file
    make = Maker()
    ds = cached_dataset(tmp_path, SPEC, make)
    assert make.calls == 1 and "another spec" in capsys.readouterr().err
    assert ds.meta["cache_spec"] == SPEC


def test_make_must_return_a_dataset(tmp_path):
    with pytest.raises(TypeError, match="TransitionDataset"):
        cached_dataset(tmp_path, SPEC, lambda: {"states": []})
    assert not entry_path(tmp_path, SPEC).exists()


def test_concurrent_workers_simulate_once(tmp_path):
    make = Maker(delay=0.3)
    out = []
    threads = [threading.Thread(target=lambda: out.append(cached_dataset(tmp_path, SPEC, make)))
               for _ in range(2)]  # fmt: skip
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert make.calls == 1 and len(out) == 2
    _same(out[0], out[1])


def test_sa_compare_quadx_shares_one_dataset_per_seed_and_matches_no_cache(tmp_path):
    args = ["quadx", "--env", "sa_envs/QuadX-GatesWind-E1-v0", "--methods", "PETS,SA-PETS",
            "--seeds", "2", "--preset", "smoke", "--set", "quad_data=gates",
            "--no-progress"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    entries = sorted(p.name for p in (tmp_path / "a" / "data").glob("*.npz"))
    assert [e.split("-")[-2] for e in entries] == ["s1", "s1001"]  # the data seeds 1000 k + 1
    assert main([*args, "--out", str(tmp_path / "b"), "--data-cache", "none"]) == 0
    assert not (tmp_path / "b" / "data").exists()
    rows = [json.loads((tmp_path / d / "results.json").read_text())["rows"] for d in "ab"]
    key = lambda r: (r["method"], r["seed"], r["metric"])  # noqa: E731
    timing = {"plan_ms"}
    a, b = ([r for r in sorted(x, key=key) if r["metric"] not in timing] for x in rows)
    assert a == b  # read from the cache or simulated, the same numbers
