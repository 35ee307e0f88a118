"""The "Adding an environment" walk-through (docs/adding-an-environment.md), run as written.

The env module is the walk-through's first code block, written to a temporary module:
adding one descriptor must give it the contract check, the situation wrapper (both env
checkers) and the ``sa-compare detect`` and ``predict`` tables.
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

WALKTHROUGH = Path(__file__).resolve().parents[2] / "docs" / "adding-an-environment.md"
ENV_ID = "my/WindyHovercraft-v0"


def _section_blocks() -> list[str]:
    text = WALKTHROUGH.read_text()
    start = text.index("# Adding an environment")
    end = text.find("\n# ", start + 1)
    section = text[start : end if end > 0 else None]
    return re.findall(r"```python\n(.*?)```", section, re.S)


@pytest.fixture(scope="module")
def my_env(tmp_path_factory):
    folder = tmp_path_factory.mktemp("user_env")
    (folder / "my_env.py").write_text(_section_blocks()[0])
    sys.path.insert(0, str(folder))
    try:
        import my_env

        yield my_env
    finally:
        sys.path.remove(str(folder))
        sys.modules.pop("my_env", None)
        gym.registry.pop(ENV_ID, None)


def test_the_walkthrough_env_keeps_the_contract(my_env):
    env = gym.make(ENV_ID)
    sa_envs.check_env(env, steps=50)
    assert sa_envs.platform_for(ENV_ID) is my_env.HOVERCRAFT
    _, info = env.reset(seed=3)
    for _ in range(40):
        _, _, _, _, info = env.step(np.array([0.5, 0.0], np.float32))
    assert info["latent_name"] in ("calm", "crosswind")


def test_the_walkthrough_env_gets_a_situation_wrapper(my_env):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    from sa_agents import make_situation_env

    ns: dict = {}
    exec(_section_blocks()[1], ns)  # the walk-through's wrapper line
    env = ns["env"]
    assert env.identifier.symbol_dim == 2  # residual means of vx, vy (dynamics preset)
    obs, info = env.reset(seed=0)
    assert obs.shape == (16,) and info["situation"]["id"] == -1
    # the default (the platform's filter preset) and the paper's, through both checkers
    for kw in ({}, {"preset": "paper", "warmup": 5}):
        gym_check(make_situation_env(ENV_ID, **kw), skip_render_check=True)
        sb3_check(make_situation_env(ENV_ID, **kw))


@pytest.mark.parametrize("experiment", ["detect", "predict"])
def test_the_walkthrough_env_gets_detect_and_predict_tables(my_env, tmp_path, experiment):
    from baselines.compare.cli import main

    out = tmp_path / experiment
    args = [experiment, "--import", "my_env", "--env", ENV_ID, "--preset", "smoke",
            "--seeds", "1", "--out", str(out), "--no-progress"]  # fmt: skip
    if experiment == "predict":
        args += ["--methods", "SA-PETS,PETS"]
    assert main(args) == 0
    res = json.loads((out / "results.json").read_text())
    envs = {r["env"] for r in res["rows"]}
    assert envs == {ENV_ID}
    table = (out / "table.md").read_text()
    assert "WindyHovercraft" in table
    metric = "nmi" if experiment == "detect" else "mse"
    values = [r["value"] for r in res["rows"] if r["metric"] == metric]
    assert values and all(np.isfinite(values))


def test_sa_compare_names_what_it_cannot_import_or_run(tmp_path, capsys):
    from baselines.compare.cli import main

    args = ["detect", "--preset", "smoke", "--seeds", "1", "--out", str(tmp_path)]
    assert main([*args, "--import", "no_such_module_here", "--env", ENV_ID]) == 2
    assert "--import no_such_module_here: cannot import it" in capsys.readouterr().err
    assert main([*args, "--env", "my/NotRegistered-v0"]) == 2
    assert "register your own in a module and name it with --import" in capsys.readouterr().err
    assert main([*args, "--env", "CartPole-v1"]) == 2  # registered, but no descriptor
    assert "CartPole-v1: CartPoleEnv has no platform descriptor" in capsys.readouterr().err
