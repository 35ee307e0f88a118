"""Each script in examples/ (the ones a user copies) runs, at a tiny size, and does what its
docstring says. The RL-client examples (cleanrl_ppo.py, skrl_ppo.py) have their own tests
(tests/clients/)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import gymnasium as gym
import pytest
from PIL import Image

import sa_envs  # noqa: F401  (registers the IDs)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quickstart_finds_every_change_of_a_short_stream(capsys):
    scores = load("quickstart").main(["--segments", "4", "--filter-steps", "400"])
    out = capsys.readouterr().out
    assert "false alarms: none" in out and "situations discovered: 3" in out
    assert scores["bocd"]["train_f1"] == 1.0 and scores["bocd"]["test_f1"] == 1.0
    assert scores["bocd"]["test_nmi"] == pytest.approx(0.902, abs=1e-3)
    assert scores["filter"]["test, frozen"] == pytest.approx(1.0)


def test_sapets_active_trains_tests_and_saves_an_agent(tmp_path, capsys):
    path = tmp_path / "agent.npz"
    args = ["--episodes", "1", "--max-steps", "4", "--save", str(path)]
    rows = load("sapets_active").main(args)
    assert [(r["phase"], r["steps"]) for r in rows] == [("train", 4), ("test", 4)]
    assert f"saved {path}" in capsys.readouterr().out
    from sa_agents.pets.agent import SAPETSAgent

    env = gym.make("sa_envs/UGV-Terrain-D1-v0")
    try:
        agent = SAPETSAgent.load(path, env)
        assert len(agent.buffer) == 4  # the training episode's transitions, saved
    finally:
        env.close()


def test_sb3_example_trains_saves_and_tests_with_the_frozen_library(tmp_path, capsys):
    args = ["--steps", "320", "--episodes", "1", "--max-steps", "5", "--out", str(tmp_path)]
    returns = load("sb3_situation").main(args)
    assert len(returns) == 1
    assert (tmp_path / "policy.zip").is_file() and (tmp_path / "library.npz").is_file()
    assert "test episode 0: return" in capsys.readouterr().out


def test_render_episode_writes_a_gif(tmp_path):
    out = tmp_path / "asv.gif"
    assert load("render_episode").main(["--env", "sa_envs/ASV-LakeWaves-v0", "--steps", "2",
                                        "--out", str(out)]) == 0  # fmt: skip
    with Image.open(out) as gif:
        assert gif.n_frames == 3
