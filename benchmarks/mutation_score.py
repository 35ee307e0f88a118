"""Mutation score of the situation core, MPPI, the wrapper and the harness metrics (issue 14).

Not run in CI: it takes tens of minutes. Needs ``mutmut`` (3.x) in the environment, which
is deliberately *not* in the ``dev`` extra::

    pip install "mutmut>=3.10,<4"
    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 python benchmarks/mutation_score.py

What it does, per group (``--groups``, default all four):

1. exports the committed tree at ``--commit`` (default ``HEAD``) with ``git archive`` into
   ``--workdir/<group>``, so the working tree (and anyone editing it) is never touched and
   the score belongs to one commit;
2. writes a ``[tool.mutmut]`` section into that copy's ``pyproject.toml``: the three
   packages are copied (the tests import all of them), only the group's files are
   mutated, and only the group's test files run (mutmut then runs, for each mutant, only
   the tests that called the mutated function);
3. generates the mutants, picks the deterministic subset ``--max-mutants GROUP=N`` asks for
   (every k-th mutant name in sorted order, spread evenly over the group's files), and
   runs ``mutmut run --max-children 1`` on it;
4. writes ``results/mutation/report.json`` and ``report.md`` (module, mutants, killed,
   survived, timeout, score) and ``survivors.txt`` (each survivor's diff), for the groups
   run; groups not run keep their earlier entry in ``report.json``.

A group ``situation:MODULE`` (e.g. ``situation:hmm``) mutates only
``sa_agents/situation/MODULE.py`` against the tests that exercise it directly
(:data:`MODULE_TESTS`, plus its own ``tests/situation/test_MODULE*mutation_kills*.py``):
the package's 8,758 mutants take most of a day here, so it is covered exhaustively one module
at a time, each module's row kept in ``report.json`` under its own group (and the
package-wide sample beside them).

score = killed / (killed + survived + timeout), timeouts counted as not killed; "no tests"
(no selected test calls the function) is reported but left out of the score.

The committed report (``results/mutation/``) was made in two runs at one source commit::

    python benchmarks/mutation_score.py --commit 40e5e29      # before/: about an hour here
    python benchmarks/mutation_score.py --commit 40e5e29 --rerun-survivors \
        --kill-tests-from d44764b                             # report.*: the kill tests added

The second keeps the first run's mutants and kills and runs only its survivors again,
against the same source plus the ``test_*mutation_kills.py`` files written for them.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import fnmatch
import functools
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# group -> (files mutated, test files run). Test files missing at the commit are skipped.
GROUPS: dict[str, tuple[list[str], list[str]]] = {
    "situation": (["sa_agents/situation/*.py"], ["tests/situation"]),
    "mppi": (
        ["sa_agents/pets/mppi.py"],
        [
            "tests/pets/test_mppi.py",
            "tests/pets/test_exact_values.py",
            "tests/pets/test_mppi_mutation_kills.py",
        ],
    ),
    "wrappers": (
        ["sa_agents/wrappers.py"],
        [
            "tests/situation/test_features_and_wrapper.py",
            "tests/situation/test_exact_values.py",
            "tests/situation/test_tracker.py",
            "tests/situation/test_wrapped_env_checks.py",
            "tests/situation/test_wrapper_mutation_kills.py",
        ],
    ),
    "metrics": (
        ["baselines/metrics.py"],
        [
            "tests/baselines/test_metrics.py",
            "tests/baselines/test_exact_values.py",
            "tests/baselines/test_metrics_mutation_kills.py",
        ],
    ),
}


def group_spec(group: str) -> tuple[list[str], list[str]]:
    """(files mutated, test files run) of ``group``: a name of :data:`GROUPS`, or
    ``situation:MODULE`` for one module of the situation package."""
    if group in GROUPS:
        return GROUPS[group]
    base, _, module = group.partition(":")
    path = REPO / "sa_agents" / "situation" / f"{module}.py"
    if base != "situation" or not module.isidentifier() or not path.exists():
        raise ValueError(
            f"unknown group {group!r}: choose from {sorted(GROUPS)} or situation:MODULE "
            "(a module of sa_agents/situation)"
        )
    tests = list(MODULE_TESTS.get(module, FAST_SITUATION_TESTS))
    # the module's own kill tests (tests/situation/test_MODULE*mutation_kills*.py) always run
    own = (REPO / "tests" / "situation").glob(f"test_{module}*mutation_kills*.py")
    tests += [t for t in sorted(str(p.relative_to(REPO)) for p in own) if t not in tests]
    return [f"sa_agents/situation/{module}.py"], tests


#: situation:MODULE groups scored against the tests that exercise the module directly (the
#: whole situation suite per mutant would take hours: an EM refit calls forward-backward);
#: a mutant only those miss counts as a survivor, so the score is a lower bound.
MODULE_TESTS: dict[str, list[str]] = {
    "hmm": [
        "tests/situation/test_hmm_and_oracle.py",
        "tests/situation/test_hmm_by_episode.py",
        "tests/situation/test_filter_changepoints.py",
        "tests/situation/test_refit_start.py",
        "tests/situation/test_situation_mutation_kills2.py",
        "tests/situation/test_hmm_mutation_kills.py",
    ],
    "bocd": [
        "tests/situation/test_bocd.py",
        "tests/situation/test_bocd_live_runs.py",
        "tests/situation/test_bocd_robust_segment.py",
        "tests/situation/test_segment_series.py",
        "tests/situation/test_regression.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "normal_wishart": [
        "tests/situation/test_normal_wishart.py",
        "tests/situation/test_regression.py",
        "tests/situation/test_bocd.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "regression": [
        "tests/situation/test_regression.py",
        "tests/situation/test_bocd_live_runs.py",
        "tests/situation/test_bocd_robust_segment.py",
        "tests/situation/test_hmm_and_oracle.py",
        "tests/situation/test_detector_copies.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "identifier": [
        "tests/situation/test_identifier.py",
        "tests/situation/test_stream.py",
        "tests/situation/test_filter_changepoints.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_features_and_wrapper.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "library": [
        "tests/situation/test_library_entry_checks.py",
        "tests/situation/test_identifier.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_features_and_wrapper.py",
        "tests/situation/test_tracker.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "dynamics_library": [
        "tests/situation/test_hmm_and_oracle.py",
        "tests/situation/test_dynamics_identifier_filter.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "oracle": [
        "tests/situation/test_hmm_and_oracle.py",
        "tests/baselines/test_predict_oracle.py",
        "tests/envs/test_ugv_regressors.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "synthetic": [
        "tests/situation/test_hmm_and_oracle.py",
        "tests/situation/test_bocd.py",
        "tests/situation/test_identifier.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_stream.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "regressor_features": [
        "tests/situation/test_fast_featurizer.py",
        "tests/situation/test_wrapper_mutation_kills.py",
        "tests/envs/test_ugv_regressors.py",
        "tests/pets/test_agent_regressors.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "switching_em": [
        "tests/situation/test_dynamics_identifier_filter.py",
        "tests/situation/test_refit_start.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "dynamics_identifier": [
        "tests/situation/test_dynamics_identifier_defects.py",
        "tests/situation/test_dynamics_identifier.py",
        "tests/situation/test_dynamics_identifier_filter.py",
        "tests/situation/test_detector_copies.py",
        "tests/situation/test_refit_start.py",
        "tests/situation/test_filter_changepoints.py",
        "tests/situation/test_vec_dynamics.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "symbol": [
        "tests/situation/test_identifier.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_features_and_wrapper.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "stats": [
        "tests/situation/test_normal_wishart.py",
        "tests/situation/test_regression.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "metrics": [
        "tests/situation/test_bocd.py",
        "tests/situation/test_segment_series.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_evaluation.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "features": [
        "tests/situation/test_vec_dynamics.py",
        "tests/situation/test_features_and_wrapper.py",
        "tests/situation/test_fast_featurizer.py",
        "tests/envs/test_ugv_regressors.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "evaluation": [
        "tests/situation/test_evaluation.py",
        "tests/situation/test_exact_values.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "factory": [
        "tests/situation/test_identifier.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "stream": [
        "tests/situation/test_stream.py",
        "tests/situation/test_filter_changepoints.py",
        "tests/situation/test_hmm_and_oracle.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "validation": [
        "tests/situation/test_normal_wishart.py",
        "tests/situation/test_regression.py",
        "tests/situation/test_stream.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
    "tracker": [
        "tests/situation/test_tracker.py",
        "tests/situation/test_fast_featurizer.py",
        "tests/situation/test_situation_mutation_kills.py",
        "tests/situation/test_situation_mutation_kills2.py",
    ],
}

#: a situation:MODULE group without its own list runs the situation suite less its two
#: env-level wrapper files (70 of its 165 s here), which test the wrapper, not the core.
FAST_SITUATION_TESTS: list[str] = [
    str(p.relative_to(REPO))
    for p in sorted((REPO / "tests" / "situation").glob("test_*.py"))
    if p.name not in {"test_wrapped_env_checks.py", "test_vec_wrapper.py"}
]


STATUS = {
    1: "killed",
    3: "killed",
    0: "survived",
    5: "no tests",
    33: "no tests",
    None: "not checked",
}
TIMEOUT_CODES = {36, -24, 24, 152, 255}


def status_of(code: int | None) -> str:
    if code in TIMEOUT_CODES:
        return "timeout"
    return STATUS.get(code, "suspicious")


def git(*args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=REPO, check=True, capture_output=True, text=True
    ).stdout


def export_tree(commit: str, dest: Path) -> None:
    dest.mkdir(parents=True)
    with tempfile.TemporaryFile() as tar:
        subprocess.run(["git", "archive", commit], cwd=REPO, check=True, stdout=tar)
        tar.seek(0)
        with tarfile.open(fileobj=tar) as tf:
            tf.extractall(dest, filter="data")


def configure(dest: Path, mutate: list[str], tests: list[str]) -> list[str]:
    present = [t for t in tests if (dest / t).exists()]
    section = (
        "\n[tool.mutmut]\n"
        'source_paths = ["sa_agents", "sa_envs", "baselines"]\n'
        f"only_mutate = {json.dumps(mutate)}\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider"]\n'
        'also_copy = ["benchmarks"]\n'  # tests/situation/test_segment_series.py imports one
        f"pytest_add_cli_args_test_selection = {json.dumps(present)}\n"
    )
    with open(dest / "pyproject.toml", "a", encoding="utf-8") as f:
        f.write(section)
    return present


GENERATE = """
from mutmut.__main__ import copy_also_copy_files, copy_src_dir, create_mutants
from mutmut.configuration import config
from mutmut.utils.file_utils import setup_source_paths
config()
copy_src_dir(); copy_also_copy_files(); setup_source_paths(); create_mutants(1)
"""


def mutant_codes(dest: Path) -> dict[str, int | None]:
    codes: dict[str, int | None] = {}
    for meta in sorted((dest / "mutants").rglob("*.py.meta")):
        codes.update(json.loads(meta.read_text())["exit_code_by_key"])
    return codes


def pick(names: list[str], n: int | None) -> list[str]:
    names = sorted(names)
    if n is None or n >= len(names):
        return names
    return [names[(i * len(names)) // n] for i in range(n)]


def module_of(name: str) -> str:
    return name.split(".x_")[0].split(".xǁ")[0]


#: the kill-test files an overlay copies from a later commit (and finds in a workdir)
KILL_TESTS = "tests/*/test_*mutation_kills*.py"


def made_kill_files(dest: Path) -> list[str]:
    """The kill-test files present in a workdir (what an overlay copied there)."""
    return sorted(str(p.relative_to(dest)) for p in dest.glob(KILL_TESTS))


def overlay_kill_tests(commit: str, dest: Path) -> list[str]:
    """Copy the ``tests/**/test_*mutation_kills*.py`` files of ``commit`` into ``dest``."""
    names = git("ls-tree", "-r", "--name-only", commit, "--", "tests").split()
    kills = [n for n in names if fnmatch.fnmatch(n, KILL_TESTS)]
    for name in kills:
        (dest / name).write_text(git("show", f"{commit}:{name}"))
    return kills


def run_group(
    group: str,
    commit: str,
    workdir: Path,
    limit: int | None,
    carried: dict[str, str] | None,
    kill_tests_from: str | None = None,
    resume: str | None = None,
) -> dict:
    """``carried``: statuses kept from an earlier report (same mutated source); only the
    mutants not in it, or not killed in it, are run again. ``kill_tests_from``: a later
    commit whose ``*mutation_kills.py`` test files are added to ``commit``'s tree.

    ``resume="run"`` reuses the group's workdir left by a stopped run with the same commits
    (mutmut keeps every finished mutant's result there) and runs only the mutants without
    one; ``resume="collect"`` runs nothing and reports what the workdir holds, the mutants
    never reached as "not checked"."""
    mutate, tests = group_spec(group)
    dest = workdir / group.replace(":", "-")
    kill_commit = git("rev-parse", kill_tests_from).strip() if kill_tests_from else None
    key = {"group": group, "commit": commit, "kill_tests_from": kill_commit}
    marker = dest / ".mutation_score.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    if resume:
        made = json.loads(marker.read_text()) if marker.exists() else None
        if made != key:
            sys.exit(f"[{group}] no workdir made for {key} in {dest} to resume (found {made})")
        overlaid = made_kill_files(dest) if kill_commit else []
        present = [t for t in tests if (dest / t).exists()]
    else:
        if dest.exists():
            subprocess.run(["rm", "-rf", str(dest)], check=True)
        export_tree(commit, dest)
        overlaid = overlay_kill_tests(kill_tests_from, dest) if kill_tests_from else []
        present = configure(dest, mutate, tests)
        subprocess.run([sys.executable, "-c", GENERATE], cwd=dest, env=env, check=True)
        marker.write_text(json.dumps(key) + "\n")
    codes_before = mutant_codes(dest)
    all_names = sorted(codes_before)
    chosen = pick(all_names, limit)
    if carried is not None:
        chosen = sorted(carried)
        assert set(chosen) <= set(all_names), "the earlier report names mutants this tree lacks"
    # a re-run tries again what survived (or timed out, or had no test); what the first run
    # killed stays killed, and what it never reached (time budget) stays not checked
    retry = ("survived", "timeout", "suspicious", "no tests")
    again = [n for n in chosen if carried is None or carried[n] in retry]
    if resume == "collect":
        to_run = []
    elif resume == "run":
        to_run = [n for n in again if codes_before.get(n) is None]
    else:
        to_run = again
    start = time.time()
    cmd = [sys.executable, "-m", "mutmut", "run", "--max-children", "1"]
    if len(to_run) < len(all_names):
        cmd += to_run
    rc = 0
    if to_run:
        with open(dest / "mutmut-run.log", "w") as out:
            rc = subprocess.run(cmd, cwd=dest, env=env, stdout=out, stderr=subprocess.STDOUT)
            rc = rc.returncode
    elapsed = time.time() - start
    codes = mutant_codes(dest)
    status = {n: status_of(codes.get(n)) for n in again}
    status.update({n: carried[n] for n in chosen if n not in status})  # carried
    # never reached: by this run, or (carried) by the stopped run a re-run starts from
    unchecked = sum(status[n] == "not checked" for n in chosen)
    per_module: dict[str, dict[str, int]] = {}
    survivors: list[str] = []
    for name in chosen:
        st = status[name]
        row = per_module.setdefault(module_of(name), {})
        row[st] = row.get(st, 0) + 1
        if st == "survived":
            survivors.append(name)
    diffs = [f"=== {name}\n" + survivor_diff(dest, name, env) for name in survivors]
    return {
        "group": group,
        "mutated": mutate,
        "tests": present,
        "kill_tests_from": None
        if not kill_tests_from
        else {"commit": git("rev-parse", kill_tests_from).strip(), "files": overlaid},
        "mutants_generated": len(all_names),
        "mutants_run": len(chosen) - unchecked,
        "mutants_rerun": len(again),
        "kills_carried_from": None if carried is None else "an earlier report, same source",
        "subset": (
            None
            if len(chosen) == len(all_names)
            else f"every k-th of the {len(all_names)} sorted mutant names, {len(chosen)} in all"
        ),
        "stopped": (
            None
            if not unchecked
            else f"the run was stopped with {unchecked} of them not checked yet "
            "(mutmut runs the quickest first; --resume run goes on)"
        ),
        "mutmut_exit_code": rc,
        "seconds": None if resume == "collect" else round(elapsed),
        "modules": per_module,
        "survivors": survivors,
        "status": status,
        "survivor_diffs": diffs,
    }


@functools.cache
def _functions(path: Path) -> tuple[list[str], dict[str, ast.FunctionDef]]:
    """A mutated file's lines and its functions by name (read and parsed once per file)."""
    src = path.read_text()
    funcs = {n.name: n for n in ast.walk(ast.parse(src)) if isinstance(n, ast.FunctionDef)}
    return src.splitlines(), funcs


def survivor_diff(dest: Path, name: str, env: dict) -> str:
    """The changed lines of mutant ``name``: its function in mutmut's mutated copy against
    the ``__mutmut_orig`` one (seconds for a whole report, where ``mutmut show`` takes about
    ten a mutant here); ``mutmut show`` where the function is not found."""
    module, _, func = name.rpartition(".")
    path = dest / "mutants" / (module.replace(".", "/") + ".py")
    base = func.rsplit("__mutmut_", 1)[0]
    try:
        lines_of, nodes = _functions(path)
        # the bodies only (from the line after the def): the two names differ by construction
        orig, mutant = (
            lines_of[n.lineno : n.end_lineno] for n in (nodes[base + "__mutmut_orig"], nodes[func])
        )
    except (OSError, SyntaxError, KeyError):
        shown = subprocess.run(
            [sys.executable, "-m", "mutmut", "show", name],
            cwd=dest,
            env=env,
            capture_output=True,
            text=True,
        ).stdout
        lines = shown.splitlines()
    else:
        lines = difflib.unified_diff(orig, mutant, lineterm="", n=0)
    return "\n".join(ln for ln in lines if ln[:1] in "+-" and ln[:3] not in ("+++", "---"))


def score(row: dict[str, int]) -> tuple[int, int, int, int, float]:
    k, s, t = row.get("killed", 0), row.get("survived", 0), row.get("timeout", 0)
    n = sum(row.values())
    return n, k, s, t, (k / (k + s + t) if k + s + t else float("nan"))


def write_report(out: Path, groups: dict[str, dict]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    _write_atomic(out / "report.json", json.dumps(groups, indent=1) + "\n")
    lines = [
        "# Mutation score (mutmut)",
        "",
        "Written by `python benchmarks/mutation_score.py`; see that script for how it runs.",
        "score = killed / (killed + survived + timeout).",
        "",
    ]
    for g, r in groups.items():
        lines.append(
            f"- **{g}** at commit `{r['commit']}` ({r['measured']}): "
            f"tests {', '.join(r['tests'])}"
            + (
                f" (kill tests from `{r['kill_tests_from']['commit'][:10]}`)"
                if r.get("kill_tests_from")
                else ""
            )
            + "; "
            f"{r['mutants_run']} of {r['mutants_generated']} mutants run"
            + (f" ({r['subset']})" if r["subset"] else "")
            + (f" ({r['stopped']})" if r.get("stopped") else "")
            + (
                f", {r['seconds']} s"
                if r["seconds"] is not None
                else ", collected from its run's workdir"
            )
            + (
                f" ({r['mutants_rerun']} re-run; kills carried from the earlier report)."
                if r.get("kills_carried_from")
                else "."
            )
        )
    lines += [
        "",
        "| group | module | mutants | killed | survived | timeout | other | score |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for g, r in groups.items():
        total = {}
        for mod, row in sorted(r["modules"].items()):
            n, k, s, t, sc = score(row)
            lines.append(f"| {g} | `{mod}` | {n} | {k} | {s} | {t} | {n - k - s - t} | {sc:.1%} |")
            for key, v in row.items():
                total[key] = total.get(key, 0) + v
        if len(r["modules"]) > 1:
            n, k, s, t, sc = score(total)
            lines.append(
                f"| **{g}** | **all** | {n} | {k} | {s} | {t} | {n - k - s - t} | {sc:.1%} |"
            )
    _write_atomic(out / "report.md", "\n".join(lines) + "\n")
    _write_atomic(
        out / "survivors.txt",
        "\n\n".join(d for r in groups.values() for d in r.get("survivor_diffs", [])) + "\n",
    )


def _write_atomic(path: Path, text: str) -> None:
    """A report interrupted mid-write must not replace the last good one."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--groups",
        nargs="+",
        default=list(GROUPS),
        help=f"of {', '.join(GROUPS)}, or situation:MODULE (default: the four)",
    )
    ap.add_argument("--commit", default="HEAD")
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "sa_mutation")
    ap.add_argument("--out", type=Path, default=REPO / "results" / "mutation")
    ap.add_argument(
        "--rerun-survivors",
        action="store_true",
        help="keep the mutants and kills of the earlier report.json and run only its "
        "survivors (and timeouts) again (refused where a mutated file changed since its commit)",
    )
    ap.add_argument(
        "--kill-tests-from",
        metavar="COMMIT",
        help="measure --commit's source and suite plus the tests/*/test_*mutation_kills.py "
        "files of this later commit (how a re-run keeps the mutants of the first one)",
    )
    ap.add_argument(
        "--max-mutants",
        nargs="*",
        default=["situation=100", "wrappers=150"],
        metavar="GROUP=N",
        help="a deterministic subset of N mutants for GROUP (default: situation=100 wrappers=150)",
    )
    ap.add_argument(
        "--resume",
        choices=("run", "collect"),
        help="reuse each group's workdir left by a stopped run of the same commits: 'run' "
        "goes on with the mutants not run yet, 'collect' only writes the report of what it "
        "holds (the rest counted as not checked)",
    )
    args = ap.parse_args(argv)
    for g in args.groups:
        try:
            group_spec(g)
        except ValueError as e:
            ap.error(str(e))
    limits = {k: int(v) for k, v in (s.split("=") for s in args.max_mutants)}
    commit = git("rev-parse", args.commit).strip()
    previous = {}
    if (args.out / "report.json").exists():
        previous = json.loads((args.out / "report.json").read_text())
    for g in args.groups:
        print(f"[{g}] at {commit[:10]} ...", flush=True)
        carried = None
        if args.rerun_survivors and g in previous:
            before = previous[g]["commit"]
            paths = [p.split("*")[0] for p in group_spec(g)[0]]
            changed = git("diff", "--name-only", before, commit, "--", *paths).strip()
            if changed:
                sys.exit(f"[{g}] mutated files changed since {before[:10]}: {changed}")
            carried = previous[g]["status"]
        r = run_group(
            g, commit, args.workdir, limits.get(g), carried, args.kill_tests_from, args.resume
        )
        r["commit"] = commit
        r["measured"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        print(f"[{g}] {r['mutants_run']} mutants in {r['seconds']} s: {r['modules']}", flush=True)
        write_report(args.out, merged_with_saved(args.out, {g: r}))


def merged_with_saved(out: Path, new: dict[str, dict]) -> dict[str, dict]:
    """``report.json`` as it is on disk now, with ``new``'s groups replaced: two runs of other
    groups at once (one a group's hour) each keep the other's finished rows."""
    saved = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
    saved.update(new)
    return {k: saved[k] for k in sorted(saved, key=_report_order)}


def _report_order(group: str) -> tuple[int, str]:
    """The four groups first, in their order, then the per-module situation groups."""
    names = list(GROUPS)
    return (names.index(group), "") if group in names else (len(names), group)


if __name__ == "__main__":
    main()
