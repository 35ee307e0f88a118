"""``sa-compare`` rejects, before any job runs, arguments that would run nothing, fail deep
inside a job, or give meaningless numbers; each with one line naming the argument, exit 2,
and no file written."""

from __future__ import annotations

import pytest

from baselines.compare.cli import main
from baselines.compare.validation import task_type
from sa_envs.core.platform import GatesTarget, GoalTarget

D1 = "sa_envs/UGV-Terrain-D1-v0"
QUAD = "sa_envs/QuadX-GatesWind-E1-v0"


@pytest.mark.parametrize(
    "args, message",
    [
        (["navigate", "--seeds", "0"], "--seeds must be >= 1"),
        (["navigate", "--seed", "-5"], "--seed must be >= 0"),
        (["navigate", "--workers", "0"], "--workers must be >= 1"),
        (["navigate", "--set", "seeds=0"], "--set: seeds must be an integer >= 1, got 0"),
        (["detect", "--set", "detect_steps=-5"], "--set: detect_steps must be an integer >= 1"),
        (["navigate", "--set", 'model={"*": {"widht": 3}}'], "unknown key(s) ['widht']"),
        (["quadx", "--env", D1], "quadx needs envs whose platform task is a GatesTarget"),
        (["navigate", "--methods", "PID"], "PID (model-free) does not serve navigate"),
        (["quadx", "--methods", "Dubins"], "Dubins drives asv, ugv envs only, not a quadx env"),
        (["quadx", "--env", QUAD, "--methods", "PETS,Dubins"], f"quadx on {QUAD}: Dubins"),
        (["predict", "--methods", "Sim-MPC"], "Sim-MPC (privileged) does not serve predict"),
        (["navigate", "--grace", "-1"], "--grace must be >= 0"),
        (["navigate", "--methods", "PETS,Dubins,PETS"], "['PETS'] given more than once"),
        (["detect", "--methods", "joint,joint"], "['joint'] given more than once"),
        (["navigate", "--methods", ","], "no method given"),
        (["navigate", "--env", f"{D1},{D1}"], "given more than once"),
        (["navigate", "--env", QUAD], "GatesTarget task"),
        (["navigate", "--env", f"{D1},sa_envs/QuadX-GatesWind-E3-v0"], "GoalTarget"),
        (
            ["navigate", "--methods", "PETS,CaDM", "--planner-dtype", "bfloat16"],
            "CaDM plan(s) in float32 only",
        ),
    ],
)
def test_bad_arguments_are_rejected_before_any_job(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main([*args, "--preset", "smoke", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sa-compare: error: ") and message in err
    assert err.count("\n") == 1 and err.endswith("\n")  # one line
    assert not out.exists()  # nothing ran, nothing written


def test_task_type_is_read_from_the_platform_descriptor():
    assert task_type(D1) is GoalTarget
    assert task_type("sa_envs/ASV-LakeWaves-v0") is GoalTarget
    assert task_type(QUAD) is GatesTarget


def test_navigate_names_the_goal_reaching_envs(capsys):
    assert main(["navigate", "--env", QUAD, "--preset", "smoke", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert D1 in err and "ASV-LakeWaves" in err and "QuadX" not in err.split("Choose from")[1]


def test_task_type_without_an_annotation_asks_a_reset_env(monkeypatch):
    import sa_envs
    from sa_envs.core.platform import goal_task

    unannotated = sa_envs.platform_for(D1).with_(task=lambda env, info: goal_task(env, info))
    monkeypatch.setattr(sa_envs, "platform_for", lambda env_id: unannotated)
    assert task_type(D1) is GoalTarget


def test_planner_dtype_reaches_the_agents_planner_and_leaves_the_preset_alone_without_it():
    import gymnasium as gym
    import torch

    from baselines.compare.commands import _planner_dtype
    from baselines.compare.presets import get_preset
    from baselines.methods import build_method

    smoke = get_preset("smoke")
    assert _planner_dtype(smoke, None, ["PETS"]) is smoke  # earlier runs still resume
    assert _planner_dtype(smoke, "float32", ["PETS", "CaDM"]) is smoke  # the default
    preset = _planner_dtype(smoke, "bfloat16", ["SA-PETS", "PETS", "Dubins"])
    assert preset.planner_overrides == {**smoke.planner_overrides, "matmul_dtype": "bfloat16"}
    env = gym.make(D1)
    try:
        agent = build_method("PETS", env, D1, 0, preset).agent
        assert agent.config.planner.matmul_dtype == "bfloat16"
        assert agent.config.planner.population == smoke.planner_overrides["population"]
        assert agent.dynamics().matmul_dtype is torch.bfloat16
    finally:
        env.close()


def test_list_says_what_each_method_serves(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out.splitlines()
    lines = {ln.split()[0]: ln for ln in out if ln.startswith("  ")}
    assert lines["PID"].endswith("[serves quadx; quadx]")
    assert lines["Dubins"].endswith("[serves curves, navigate, predict, quadx; asv, ugv]")
    assert lines["Sim-MPC"].endswith("[serves curves, navigate, quadx; any platform]")
