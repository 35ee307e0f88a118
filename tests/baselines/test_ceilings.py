"""The decomposition of a world's result into named gaps (baselines.compare.ceilings)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import binomtest

from baselines.compare.ceilings import decomposition, decomposition_table, sign_test
from baselines.compare.cli import main

ENV = "sa_envs/UGV-Terrain-D3-v0"


def _pairs(method: str, values: list[float], seed: int = 0) -> list[dict]:
    return [{"experiment": "navigate", "method": method, "env": ENV, "seed": seed,
             "metric": "pair_success", "value": v, "pair": p}
            for p, v in enumerate(values)]  # fmt: skip


def test_gaps_are_paired_differences_with_a_sign_test():
    rows = (
        _pairs("Sim-MPC", [1, 1, 1, 1, 0, 1])
        + _pairs("Sim-MPC-blind", [1, 0, 0, 1, 0, 0])
        + _pairs("SA-PETS-true", [1, 1, 0, 0, 0, 1])
        + _pairs("SA-PETS", [1, 0, 0, 0, 0, 1])
        + _pairs("SA-PETS", [0, 0, 0, 0, 1, 1], 1)
    )
    (d,) = decomposition(rows)
    assert d["kind"] == "pairs" and d["n"]["SA-PETS"] == 6
    assert d["scores"]["Sim-MPC"] == pytest.approx(5 / 6)
    assert d["scores"]["SA-PETS"] == pytest.approx(np.mean([0.5, 0, 0, 0, 0.5, 1]))
    gaps = {g["name"]: g for g in d["gaps"]}
    assert gaps["task"]["value"] == pytest.approx(1 / 6)
    assert gaps["condition"]["value"] == pytest.approx(3 / 6)
    assert gaps["condition"]["p"] == pytest.approx(binomtest(3, 3, 0.5).pvalue)  # 0.25
    assert gaps["model"]["value"] == pytest.approx(2 / 6)
    # true [1,1,0,0,0,1] - SA-PETS per-pair means [.5,0,0,0,.5,1]: +.5,+1,0,0,-.5,0
    assert gaps["identification"]["value"] == pytest.approx(1 / 6)
    assert gaps["identification"]["p"] == pytest.approx(binomtest(2, 3, 0.5).pvalue)
    table = decomposition_table([d])
    assert "| condition | Sim-MPC − Sim-MPC-blind | +0.5 | 0.25 |" in table


def test_methods_are_scored_on_their_common_pairs():
    rows = _pairs("Sim-MPC", [1, 0]) + _pairs("Dubins", [0, 0, 1, 1])
    (d,) = decomposition(rows)
    assert d["scores"] == {"Sim-MPC": 0.5, "Dubins": 0.0}
    assert d["n"] == {"Sim-MPC": 2, "Dubins": 2}


def test_without_pairs_the_gaps_are_in_the_reward():
    rows = [{"experiment": "quadx", "method": m, "env": "E", "seed": s, "metric": "reward",
             "value": v} for m, s, v in (("Sim-MPC", 0, 300.0), ("Sim-MPC-blind", 0, 200.0),
                                          ("Sim-MPC", 1, 100.0))]  # fmt: skip
    (d,) = decomposition(rows)
    assert d["metric"] == "reward" and d["scores"]["Sim-MPC"] == 200.0
    (g,) = d["gaps"]
    assert (g["name"], g["value"], g["p"]) == ("condition", 0.0, None)


def test_no_privileged_rows_no_table():
    assert decomposition_table(decomposition(_pairs("PETS", [1, 0]))) == ""
    assert sign_test(np.array([1.0, 1.0]), np.array([1.0, 1.0])) == 1.0


def test_report_merges_another_run(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    for folder, method in ((a, "Sim-MPC"), (b, "Dubins")):
        args = ["navigate", "--env", "sa_envs/UGV-Terrain-D1-v0", "--methods", method,
                "--preset", "smoke", "--out", str(folder), "--no-progress"]  # fmt: skip
        assert main(args) == 0
    assert main(["report", "--out", str(a), "--merge", str(b)]) == 0
    res = json.loads((a / "results.json").read_text())
    assert res["methods"] == ["Sim-MPC", "Dubins"]
    assert {m for d in res["decomposition"] for m in d["scores"]} == {"Sim-MPC", "Dubins"}
    assert "where the gap is" in (a / "table.md").read_text()
    assert main(["report", "--out", str(a), "--merge", str(tmp_path / "none")]) == 2
    assert "no readable results.json" in capsys.readouterr().err
