"""``SA-PETS:<preset>`` and preset-named detectors: any identifier preset of the env's
platform (a user's kind too, docs/identifiers.md) runs in ``sa-compare``; a name the
platform does not have is refused before any job, naming what it has."""

from __future__ import annotations

import gymnasium as gym
import pytest

from baselines.compare.cli import main
from baselines.compare.presets import get_preset
from baselines.methods import build_method, method_info
from sa_agents.situation import FilterConfig, PaperConfig
from sa_agents.wrappers import identifier_defaults

D1 = "sa_envs/UGV-Terrain-D1-v0"


@pytest.mark.parametrize(
    "args, message",
    [
        (["detect", "--env", D1, "--methods", "bogus"],
         f"detect on {D1}: unknown detector or identifier preset 'bogus'; the ugv platform "
         "has joint, conditional, dynamics, filter, oracle, paper"),
        (["predict", "--env", D1, "--methods", "PETS,SA-PETS:bogus"],
         f"predict on {D1}: unknown identifier preset 'bogus'; the ugv platform has paper, "
         "filter, dynamics"),
        (["navigate", "--methods", "Bogus"], "navigate: unknown method(s) ['Bogus']"),
        (["navigate", "--methods", "SA-PETS:"], "navigate: unknown method(s) ['SA-PETS:']"),
    ],
)  # fmt: skip
def test_an_unknown_preset_or_method_is_refused_before_any_job(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main([*args, "--preset", "smoke", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err == f"sa-compare: error: {message}" + err[len(f"sa-compare: error: {message}") :]
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_sa_pets_on_a_preset_is_sa_pets_with_that_identifier():
    info = method_info("SA-PETS:paper")
    assert (info.name, info.family) == ("SA-PETS:paper", "model-based")
    with pytest.raises(ValueError, match="unknown method 'PETZ'"):
        method_info("PETZ")
    env = gym.make(D1)
    try:
        agent = build_method("SA-PETS:paper", env, D1, 0, get_preset("smoke")).agent
        assert isinstance(agent.identifier.config, PaperConfig)
        sym = {"t_scale": 0.1, "n_directions": 4, "max_situations": 16, "seed": 0}  # effective
        want = identifier_defaults(env, "paper").replace(warmup=52, symbol_kwargs=sym)  # 2 x 26
        assert agent.identifier.config == want
        default = build_method("SA-PETS", env, D1, 0, get_preset("smoke")).agent
        assert isinstance(default.identifier.config, FilterConfig)
    finally:
        env.close()
