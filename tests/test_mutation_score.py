"""``benchmarks/mutation_score.py``'s bookkeeping, without running mutmut: which tests a
situation module runs, how a report reads, and that a stopped run is only resumed from the
workdir made for the same commits."""

from __future__ import annotations

import json

import mutation_score as ms  # benchmarks/ (on pytest's pythonpath)
import pytest


def test_a_module_runs_its_listed_tests_and_its_own_kill_tests_once():
    mutated, tests = ms.group_spec("situation:normal_wishart")
    assert mutated == ["sa_agents/situation/normal_wishart.py"]
    assert tests[: len(ms.MODULE_TESTS["normal_wishart"])] == ms.MODULE_TESTS["normal_wishart"]
    assert tests.count("tests/situation/test_normal_wishart_mutation_kills.py") == 1
    # hmm lists its kill file already: not added twice
    _, hmm_tests = ms.group_spec("situation:hmm")
    assert hmm_tests.count("tests/situation/test_hmm_mutation_kills.py") == 1
    with pytest.raises(ValueError, match="unknown group 'situation:nope'"):
        ms.group_spec("situation:nope")


def _row(**kw) -> dict:
    base = {
        "commit": "c" * 40,
        "measured": "2026-12-21 23:00 UTC",
        "tests": ["tests/x.py"],
        "mutants_run": 7,
        "mutants_generated": 10,
        "subset": None,
        "stopped": "the run was stopped with 3 of them not checked yet",
        "seconds": None,
        "modules": {"m": {"killed": 5, "survived": 1, "timeout": 1, "not checked": 3}},
        "survivor_diffs": ["=== m.x_f__mutmut_1\n-a\n+b"],
    }
    return {**base, **kw}


def test_a_stopped_run_is_reported_with_its_unchecked_mutants_outside_the_score(tmp_path):
    ms.write_report(tmp_path, {"situation:m": _row()})
    md = (tmp_path / "report.md").read_text()
    assert "7 of 10 mutants run (the run was stopped with 3 of them not checked yet)" in md
    assert ", collected from its run's workdir." in md
    # 5 killed of 5 + 1 + 1 scored; the 3 unchecked are "other"
    assert "| situation:m | `m` | 10 | 5 | 1 | 1 | 3 | 71.4% |" in md
    assert json.loads((tmp_path / "report.json").read_text())["situation:m"]["mutants_run"] == 7
    assert (tmp_path / "survivors.txt").read_text() == "=== m.x_f__mutmut_1\n-a\n+b\n"
    assert not list(tmp_path.glob(".*.tmp"))  # written through a temporary, then renamed


def test_resume_refuses_a_workdir_made_for_other_commits(tmp_path, monkeypatch):
    head = ms.git("rev-parse", "HEAD").strip()
    dest = tmp_path / "situation-symbol"
    dest.mkdir()
    other = {"group": "situation:symbol", "commit": "0" * 40, "kill_tests_from": None}
    (dest / ".mutation_score.json").write_text(json.dumps(other))
    with pytest.raises(SystemExit, match="no workdir made for"):
        ms.run_group("situation:symbol", head, tmp_path, None, None, None, "collect")
    (dest / ".mutation_score.json").unlink()
    with pytest.raises(SystemExit, match=r"\(found None\)"):
        ms.run_group("situation:symbol", head, tmp_path, None, None, None, "run")


def test_a_finished_group_keeps_the_rows_another_run_wrote_meanwhile(tmp_path):
    """Two runs of different groups at once: each writes the file as it is on disk with its
    own group replaced, so neither drops the other's rows (or its own older ones)."""
    ms.write_report(tmp_path, {"mppi": _row(), "situation:a": _row(mutants_run=1)})
    ms.write_report(tmp_path, ms.merged_with_saved(tmp_path, {"situation:b": _row()}))
    ms.write_report(tmp_path, ms.merged_with_saved(tmp_path, {"situation:a": _row()}))
    saved = json.loads((tmp_path / "report.json").read_text())
    assert list(saved) == ["mppi", "situation:a", "situation:b"]  # the four groups first
    assert saved["situation:a"]["mutants_run"] == 7
    assert ms.merged_with_saved(tmp_path / "none", {"wrappers": _row()}) == {"wrappers": _row()}
