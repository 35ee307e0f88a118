"""Gate-flight data: deterministic, in the dataset format, flies the course, and the quadx
experiment can train on it instead of the exploratory stream."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from baselines.compare import streams
from baselines.compare.presets import get_preset
from baselines.gate_flight import GENERATOR, GateFlightConfig, collect_gate_flight
from sa_agents.pets.buffer import read_dataset, write_dataset

E1 = "sa_envs/QuadX-GatesWind-E1-v0"


@pytest.fixture(scope="module")
def data():
    return collect_gate_flight(E1, 450, seed=1)


def test_format_and_meta(data, tmp_path):
    assert len(data) == 450 and (data.state_dim, data.action_dim, data.symbol_dim) == (12, 4, 0)
    assert data.meta["generator"] == GENERATOR and data.meta["env_id"] == E1
    assert len(data.meta["gates"]) == len(np.unique(data.episodes))
    back = read_dataset(write_dataset(tmp_path / "g.npz", data))
    np.testing.assert_array_equal(back.states, data.states)
    assert back.meta["config"] == GateFlightConfig().to_dict() | {
        "speed_range": [1.0, 2.5], "segment": [5, 20]
    }  # fmt: skip
    assert set(np.unique(data.latents)) <= {0, 1}


def test_flies_the_course_and_tilts(data):
    """It passes gates (the PID) and covers tilts the hover explorer rarely reaches."""
    assert max(data.meta["gates"]) >= 1
    tilt = np.hypot(data.states[:, 3], data.states[:, 4])
    assert np.percentile(tilt, 95) > 0.3
    assert np.all(data.actions[:, 3] >= 0) and np.all(data.actions[:, 3] <= 0.8)


def test_same_seed_same_data(data):
    again = collect_gate_flight(E1, 120, seed=1)
    np.testing.assert_array_equal(again.actions, data.actions[:120])
    other = collect_gate_flight(E1, 120, seed=2)
    assert not np.array_equal(other.actions, data.actions[:120])


def test_bad_config_and_steps():
    with pytest.raises(ValueError, match="speed_range"):
        GateFlightConfig(speed_range=(2.0, 1.0))
    with pytest.raises(ValueError, match="explore_prob"):
        GateFlightConfig(explore_prob=1.5)
    with pytest.raises(ValueError, match="steps"):
        collect_gate_flight(E1, 0)


def test_quadx_data_source(monkeypatch):
    # no dataset cache (cache_dir None): a cached entry would stand in for the stubs
    calls = []
    monkeypatch.setattr(streams, "exploratory_stream", lambda *a: calls.append("explore") or "E")
    import baselines.gate_flight as gf

    monkeypatch.setattr(gf, "collect_gate_flight", lambda *a, **k: calls.append("gates") or "G")
    smoke = get_preset("smoke")
    assert streams.quad_data(E1, 10, 1, smoke) == "E"
    assert streams.quad_data(E1, 10, 1, dataclasses.replace(smoke, quad_data="gates")) == "G"
    assert calls == ["explore", "gates"]
    with pytest.raises(ValueError, match="quad_data"):
        dataclasses.replace(smoke, quad_data="hover")
