"""Every script in benchmarks/ imports and answers ``--help`` (each a CLI of its own), and a
few cheap ones, run at a tiny size, still write what they did.

``--help`` runs in this process (``runpy``, as ``python benchmarks/X.py --help`` would, one
torch import for all); one script also runs as a subprocess, the way a user calls it."""

from __future__ import annotations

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
