"""Every script in benchmarks/ imports and answers ``--help`` (each a CLI of its own), and a
few cheap ones, run at a tiny size, still write what they did.

``--help`` runs in this process (``runpy``, as ``python benchmarks/X.py --help`` would, one
torch import for all); one script also runs as a subprocess, the way a user calls it."""

from __future__ import annotations

import json
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("*.py") if "__main__" in p.read_text())
LIBRARIES = ("gates_agent.py", "printed.py", "ugv_effects.py")
"""Modules the scripts and tests import, with no CLI of their own."""


def run_script(script: str, *args: str) -> None:
    """``python benchmarks/<script> *args`` in this process."""
    argv = sys.argv
    sys.argv = [str(BENCHMARKS / script), *args]
    try:
        runpy.run_path(str(BENCHMARKS / script), run_name="__main__")
    finally:
        sys.argv = argv


def test_every_module_is_a_script_or_a_listed_library():
    assert len(SCRIPTS) >= 30
    assert sorted({p.name for p in BENCHMARKS.glob("*.py")} - set(SCRIPTS)) == sorted(LIBRARIES)


@pytest.mark.parametrize("script", SCRIPTS)
def test_help(script, capsys):
    with pytest.raises(SystemExit) as done:
        run_script(script, "--help")
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: ") and "--help" in out, out[:300]


def test_a_script_importing_a_sibling_runs_from_the_command_line():
    done = subprocess.run(
        [sys.executable, "benchmarks/gates_sweep.py", "--help"],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "--variant" in done.stdout and "--out" in done.stdout


def test_gates_summary_reproduces_the_committed_table(tmp_path, capsys):
    """The part-2 table in results/quadx-wind/README.md, from the committed per-job JSON."""
    runs = [str(ROOT / "results" / "quadx-wind" / f"part2-{e}") for e in ("E1", "E2", "E3")]
    out = tmp_path / "table.md"
    run_script("gates_summary.py", *runs, "--out", str(out))
    table = out.read_text()
    assert table == capsys.readouterr().out.split("wrote")[0]
    readme = (ROOT / "results" / "quadx-wind" / "README.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| E")]
    assert len(rows) == 9 and all(r in readme for r in rows)
    assert "| E2 | SA-PETS | 3 | 86.5 ± 26.9 | 1.7 ± 0.1 | 0.03 | 301.9 ± 21.0 |" in table


def test_tracker_overhead_writes_seconds_per_step_per_platform(tmp_path):
    out = tmp_path / "overhead.json"
    run_script("tracker_overhead.py", "--steps", "30", "--repeats", "1", "--out", str(out))
    result = json.loads(out.read_text())
    assert sorted(result) == [
        "sa_envs/ASV-LakeWaves-v0",
        "sa_envs/QuadX-GatesWind-E3-v0",
        "sa_envs/UGV-Terrain-D1-v0",
    ]
    assert all(0 < s < 0.05 for s in result.values())  # per step: microseconds, not seconds


def test_printed_tables_go_to_out_as_text(tmp_path, capsys):
    out = tmp_path / "soak.txt"
    run_script("soak_bocd.py", "--steps", "20000", "--out", str(out))
    printed = capsys.readouterr().out
    assert out.read_text() == printed
    assert printed.startswith("20000 steps in ") and "posterior finite throughout" in printed
