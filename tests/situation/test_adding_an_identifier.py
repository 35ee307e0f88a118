"""docs/identifiers.md's "Adding an identifier", run as written.

The identifier module is the page's first code block, written to a temporary module and
imported (that registers the kind); the second block uses it. One file plus a registry line
must give the new kind the wrapper (both env checkers), the registry's load dispatch,
SA-PETS, and the ``sa-compare detect`` and ``predict`` tables.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sa_envs
from sa_agents.situation import identifier_kinds, load_identifier, make_identifier
from sa_agents.situation.presets import identifier_presets, remove_identifier_preset
from sa_agents.situation.registry import unregister_identifier

DOC = Path(__file__).resolve().parents[2] / "docs" / "identifiers.md"
ENV_ID = "sa_envs/QuadX-GatesWind-E3-v0"


def _blocks() -> list[str]:
    text = DOC.read_text()
    start = text.index("## Adding an identifier")
    return re.findall(r"```python\n(.*?)```", text[start:], re.S)


@pytest.fixture(scope="module")
def leader(tmp_path_factory):
    folder = tmp_path_factory.mktemp("user_identifier")
    (folder / "my_leader.py").write_text(_blocks()[0])
    sys.path.insert(0, str(folder))
    platform = sa_envs.platform_for(ENV_ID)
    try:
        import my_leader

        yield my_leader
    finally:
        sys.path.remove(str(folder))
        sys.modules.pop("my_leader", None)
        if "leader" in identifier_kinds():
            unregister_identifier("leader")
        if "leader" in identifier_presets(platform):
            remove_identifier_preset(platform, "leader")


def test_the_kind_is_registered_and_builds_its_class_with_exact_behaviour(leader):
    assert "leader" in identifier_kinds()
    ident = make_identifier(1, leader.LeaderConfig(radius=1.0, max_situations=3))
    assert type(ident) is leader.LeaderIdentifier
    steps = [ident.step(np.array([v])) for v in (0.0, 0.5, 3.0, 3.2, 10.0, 20.0)]
    assert [s.id for s in steps] == [0, 0, 1, 1, 2, 2]  # full at 3: the nearest after
    assert [s.created for s in steps] == [0, None, 1, None, 2, None]
    np.testing.assert_array_equal(steps[3].symbol, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(ident.centres.ravel(), [0.25, 3.1, 15.0])
    with pytest.raises(ValueError, match="radius must be finite > 0.0, got -1"):
        leader.LeaderConfig(radius=-1)
    with pytest.raises(ValueError, match=r"unknown 'leader' identifier settings \['tau'\]"):
        leader.LeaderConfig().replace(tau=3.0)


def test_the_walkthrough_wraps_saves_loads_and_adds_a_preset(leader, tmp_path, monkeypatch):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    from sa_agents import make_situation_env

    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(_blocks()[1], ns)
    env, frozen = ns["env"], ns["frozen"]
    raw_dim = gym.make(ENV_ID).observation_space.shape[0]
    assert env.observation_space.shape == (raw_dim + 4,)
    ident = env.identifier
    assert type(ident) is leader.LeaderIdentifier
    assert ident.config.radius == 0.5 and len(ident.columns) == 3  # vx, vy, vz
    assert 1 <= len(ident.centres) <= 4
    assert ident.metadata["platform"] == "quadx"
    # the registry loads the file as the user's class, frozen, with the same library
    assert type(frozen) is leader.LeaderIdentifier and frozen.training is False
    np.testing.assert_array_equal(frozen.centres, ident.centres)
    with pytest.raises(ValueError, match="platform"):
        load_identifier(tmp_path / "leader.npz", platform="ugv")
    # a frozen library gives the same ids on the same vectors, and learns nothing
    x = np.random.default_rng(0).normal(size=(30, frozen.dim))
    twin = load_identifier(tmp_path / "leader.npz")
    assert [frozen.step(v).id for v in x] == [twin.step(v).id for v in x]
    np.testing.assert_array_equal(frozen.centres, ident.centres)
    # through both checkers: learning (Gymnasium's replays a seed and wants the same
    # infos, which a library that grew in between cannot give) and on the frozen library
    assert "leader" in identifier_presets(sa_envs.platform_for(ENV_ID))
    sb3_check(make_situation_env(ENV_ID, preset="leader"))
    on_file = make_situation_env(ENV_ID, library=tmp_path / "leader.npz")
    assert type(on_file.identifier) is leader.LeaderIdentifier
    gym_check(on_file, skip_render_check=True)
    sb3_check(make_situation_env(ENV_ID, library=tmp_path / "leader.npz"))


def test_sa_pets_takes_the_new_kind(leader, tmp_path):
    from sa_agents.pets.agent import AgentConfig, SAPETSAgent
    from sa_agents.wrappers import identifier_defaults

    env = gym.make(ENV_ID)
    agent = SAPETSAgent(env, AgentConfig(identifier=identifier_defaults(env, "leader")))
    assert type(agent.identifier) is leader.LeaderIdentifier
    assert agent.model.symbol_dim == 4
    path = agent.save(tmp_path / "agent.npz")
    again = SAPETSAgent.load(path, gym.make(ENV_ID))
    assert type(again.identifier) is leader.LeaderIdentifier


@pytest.mark.parametrize("experiment", ["detect", "predict"])
def test_sa_compare_runs_the_new_kind(leader, tmp_path, experiment):
    from baselines.compare.cli import main

    out = tmp_path / experiment
    method = "leader" if experiment == "detect" else "SA-PETS:leader"
    args = [experiment, "--import", "my_leader", "--env", ENV_ID, "--preset", "smoke",
            "--seeds", "1", "--methods", method, "--out", str(out), "--no-progress"]  # fmt: skip
    assert main(args) == 0
    res = json.loads((out / "results.json").read_text())
    assert {r["method"] for r in res["rows"]} == {method}
    metric = "nmi" if experiment == "detect" else "mse"
    values = [r["value"] for r in res["rows"] if r["metric"] == metric]
    assert values and all(np.isfinite(values))


def test_importing_the_module_again_keeps_one_kind_and_one_preset(leader):
    """A re-run module (a notebook cell, a test re-import) defines new class objects of the
    same names: the registry takes them in place of the old ones, and the identical preset
    is no change; another class under a taken kind is still refused."""
    import importlib.util

    from sa_agents.situation import register_identifier
    from sa_agents.situation.registry import identifier_class

    spec = importlib.util.spec_from_file_location("my_leader", leader.__file__)
    again = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(again)
    assert identifier_kinds().count("leader") == 1
    assert identifier_class("leader") is again.LeaderIdentifier
    assert identifier_presets(sa_envs.platform_for(ENV_ID))["leader"] == again.LeaderConfig(
        targets=("vx", "vy", "vz"), radius=0.5
    )

    class Impostor(again.LeaderIdentifier):
        FORMAT = "impostor.identifier"

    with pytest.raises(ValueError, match="kind 'leader' / format 'impostor.identifier' is already"):
        register_identifier(again.LeaderConfig, Impostor)
