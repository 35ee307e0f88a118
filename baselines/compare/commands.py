"""The ``sa-compare`` subcommands behind :func:`baselines.compare.cli.main` (which installs
the Ctrl-C handling before this module's heavy imports; its docstring has the usage):
argument parsing, validation before any job, the run, the report.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

from baselines.compare.ceilings import decomposition, decomposition_table
from baselines.compare.experiments import EXPERIMENTS, Job, JobContext
from baselines.compare.interrupt import DEFAULT_GRACE_S, StopRequest
from baselines.compare.presets import PRESETS, Preset, get_preset
from baselines.compare.report import (
    curve_summary,
    curve_table,
    make_figures,
    markdown_table,
    paired,
    paired_table,
)
from baselines.compare.report import summarize as summarize_rows
from baselines.compare.runner import (
    JobCall,
    RunStatus,
    collect_rows,
    finished_jobs,
    import_modules,
    run_jobs,
)
from baselines.compare.validation import check_run
from sa_agents.pets.mppi import MATMUL_DTYPES
from sa_agents.util import write_json_atomic

RESULTS_FORMAT = "sa-compare.results"


def _split(s: str) -> list[str]:
    return [x.strip() for x in s.split(",") if x.strip()]


def _apply_overrides(preset: Preset, sets: list[str], pairs: int | None) -> Preset:
    fields = {f.name: f for f in dataclasses.fields(Preset)}
    changes: dict = {}
    for item in sets:
        key, sep, value = item.partition("=")
        if not sep or key not in fields or key == "name":
            known = sorted(k for k in fields if k != "name")
            raise ValueError(f"--set takes key=value with key one of {known}; got {item!r}")
        current = getattr(preset, key)
        try:
            changes[key] = json.loads(value) if not isinstance(current, str) else value
        except ValueError:
            raise ValueError(f"--set {key}: {value!r} is not valid JSON") from None
        if isinstance(current, int) and not isinstance(changes[key], int):
            raise ValueError(f"--set {key} needs an integer, got {value!r}")
    if pairs is not None:
        if pairs < 1:
            raise ValueError("--pairs must be >= 1")
        changes["pairs"] = pairs
    if not changes:
        return preset
    try:  # the preset checks every value (counts >= 1, override keys)
        return dataclasses.replace(preset, **changes)
    except (TypeError, ValueError) as e:
        raise ValueError(f"--set: {e}") from None


#: Methods that plan with a context model, rolled step by step in float32 (no bf16).
_FLOAT32_ONLY = ("PE+LSTM", "CaDM")


def _planner_dtype(preset: Preset, dtype: str | None, methods: list[str]) -> Preset:
    """``--planner-dtype``: the learned models' matmul precision while planning
    (``MPPIConfig.matmul_dtype``), added to the preset's ``planner_overrides``; left as it
    is without the flag or with the default float32, so that earlier runs still resume."""
    if dtype is None or (dtype == "float32" and "matmul_dtype" not in preset.planner_overrides):
        return preset
    if dtype != "float32" and (refused := [m for m in methods if m in _FLOAT32_ONLY]):
        raise ValueError(f"--planner-dtype {dtype} is for SA-PETS / PETS; "
                         f"{', '.join(refused)} plan(s) in float32 only")  # fmt: skip
    overrides = {**preset.planner_overrides, "matmul_dtype": dtype}
    return dataclasses.replace(preset, planner_overrides=overrides)


def _check_counts(args: argparse.Namespace, n_seeds: int) -> None:
    """``ValueError`` for counts that would run nothing or fail deep inside a job."""
    if n_seeds < 1:
        raise ValueError(f"--seeds must be >= 1 (the number of seeds to run), got {n_seeds}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0 (seeds are numpy seeds), got {args.seed}")
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")


def _versions() -> dict:
    import gymnasium
    import numpy
    import torch

    return {"python": platform.python_version(), "numpy": numpy.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__}  # fmt: skip


def _write_outputs(out: Path, experiment: str, methods: list[str], rows: list[dict],
                   meta: dict, figures: bool = True) -> str:  # fmt: skip
    """Write ``results.json``, ``table.md`` and (with ``figures``) ``figures/``; the table."""
    exp = EXPERIMENTS[experiment]
    summary = summarize_rows(rows)
    curves = curve_summary(rows)
    table = markdown_table(summary, exp.metrics, methods)
    if experiment == "curves":
        waypoint_times = sorted({k[2] for k in curves if k[2].startswith("time_to_waypoint")})
        for metric in ("waypoints", *waypoint_times):
            table += "\n" + curve_table(curves, metric, methods)
    comparisons = paired(rows, methods)
    if comparisons:
        table += "\n" + paired_table(comparisons)
    ceilings = decomposition(rows)
    gaps = decomposition_table(ceilings)
    if gaps:
        table += "\n" + gaps
    write_json_atomic(out / "results.json", {
        "format": RESULTS_FORMAT, "version": 1, "experiment": experiment, "methods": methods,
        **meta, "summary": summary, "paired": comparisons, "decomposition": ceilings,
        "rows": rows,
    })  # fmt: skip
    (out / "table.md").write_text(table)
    if figures:
        make_figures(summary, curves, exp.metrics, methods, out / "figures")
    return table


def _run(args: argparse.Namespace, stop: StopRequest) -> int:
    """Check everything, then run the jobs until done or ``stop`` says (Ctrl-C: see
    :mod:`baselines.compare.interrupt`) and write the outputs of the finished ones."""
    exp = EXPERIMENTS[args.experiment]
    preset = _apply_overrides(get_preset(args.preset), args.set or [], args.pairs)
    envs = _split(args.env) if args.env else list(exp.envs)
    methods = _split(args.methods) if args.methods else list(exp.methods)
    preset = _planner_dtype(preset, args.planner_dtype, methods)
    n_seeds = args.seeds if args.seeds is not None else preset.seeds
    imports = tuple(args.imports)
    import_modules(imports)
    _check_counts(args, n_seeds)
    stop.set_grace(args.grace)
    check_run(args.experiment, envs, methods)
    seeds = [args.seed + i for i in range(n_seeds)]
    out = Path(args.out or f"results/{args.experiment}")
    jobs = [Job(args.experiment, m, e, s) for e in envs for m in methods for s in seeds]
    t0 = time.perf_counter()
    cache = _data_cache(args.data_cache, out)
    ctx = JobContext(not args.no_progress, None if cache is None else str(cache))
    call = JobCall(preset, str(out), ctx, imports)
    status = run_jobs(jobs, call, args.workers, args.backend, not args.no_progress, stop)
    rows = collect_rows(out, jobs)
    meta = {
        "preset": preset.name, "preset_config": preset.to_dict(), "envs": envs,
        "seeds": seeds, "command": " ".join(["sa-compare", *sys.argv[1:]]),
        "wall_s": time.perf_counter() - t0, "machine": {"platform": platform.platform(),
        "cpus": _cpus()}, "versions": _versions(), "jobs": len(jobs),
        "skipped": len(status.skipped), "failed": status.failed,
    }  # fmt: skip
    if status.interrupted:  # figures of a stopped run: sa-compare report --out OUT
        meta.update(partial=True, interrupted=True)
    table = _write_outputs(out, args.experiment, methods, rows, meta, not status.interrupted)
    return _finish(status, out, table, stop)


def _finish(status: RunStatus, out: Path, table: str, stop: StopRequest) -> int:
    """Print the table and what ran (or, stopped, the one line saying so); the exit code."""
    if status.interrupted:
        print(f"interrupted: {status.finished} of {status.total} jobs done; rerun the same "
              "command to resume", file=sys.stderr)  # fmt: skip
        return stop.exit_code
    print(table)
    print(f"wrote {out}/results.json, table.md, figures/ "
          f"({len(status.done)} run, {len(status.skipped)} resumed, "
          f"{len(status.failed)} failed)")  # fmt: skip
    return 1 if status.failed else 0


def _data_cache(arg: str | None, out: Path) -> Path | None:
    """``--data-cache``: a folder, ``none`` (off), or by default ``<out>/data``."""
    if arg is None:
        return out / "data"
    return None if arg.strip().lower() == "none" else Path(arg)


def _cpus() -> int:
    import os

    return os.cpu_count() or 1


def _report(args: argparse.Namespace, stop: StopRequest) -> int:
    """Re-make table, figures and ``results.json`` from an ``--out`` folder: from its
    ``results.json``, or, for a run that was stopped before writing one, from its finished
    ``jobs/`` alone (a partial report: ``"partial": true`` in the JSON)."""
    out = Path(args.out)
    order = _split(args.methods) if args.methods else None
    payloads = finished_jobs(out)
    try:
        res = json.loads((out / "results.json").read_text())
    except (OSError, ValueError) as e:
        res = _results_from_jobs(out, payloads, order)
        if res is None:
            raise ValueError(
                f"{out}/results.json is missing or not JSON ({e}), and {out}/jobs/ holds no "
                "finished job"
            ) from e
    if res.get("format") != RESULTS_FORMAT:
        raise ValueError(f"{out}/results.json is not an sa-compare results file")
    meta = {
        k: v
        for k, v in res.items()
        if k
        not in (
            "format",
            "version",
            "experiment",
            "methods",
            "summary",
            "paired",
            "decomposition",
            "rows",
        )
    }
    rows = [row for p in payloads for row in p["rows"]] or res["rows"]
    methods = res["methods"]
    for other in args.merge or []:  # another run's rows, for methods this one lacks
        extra = _merge_rows(Path(other), res["experiment"], {r["method"] for r in rows})
        rows += extra
        methods = [*methods, *sorted({r["method"] for r in extra} - set(methods))]
    if order is not None:
        unknown = sorted(set(order) - {r["method"] for r in rows})
        if unknown:
            raise ValueError(f"--methods {unknown}: no rows of them in {out}")
        methods = order
    print(_write_outputs(out, res["experiment"], methods, rows, meta))
    return 0


def _merge_rows(folder: Path, experiment: str, have: set[str]) -> list[dict]:
    """``--merge``: the rows of ``folder``'s results.json whose method ``have`` lacks (the
    same experiment only)."""
    try:
        res = json.loads((folder / "results.json").read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"--merge {folder}: no readable results.json ({e})") from e
    if res.get("format") != RESULTS_FORMAT or res.get("experiment") != experiment:
        raise ValueError(f"--merge {folder}: not an sa-compare {experiment} results file")
    return [r for r in res["rows"] if r["method"] not in have]


def _results_from_jobs(out: Path, payloads: list[dict], order: list[str] | None) -> dict | None:
    """What ``results.json`` would say of the finished jobs of ``out`` (``None`` when there
    are none): their experiment (one), methods (``order``, else by name), preset."""
    if not payloads:
        return None
    experiments = sorted({p["job"]["experiment"] for p in payloads})
    if len(experiments) > 1:
        raise ValueError(f"{out}/jobs holds jobs of several experiments: {experiments}")
    presets = sorted({p.get("preset", "?") for p in payloads})
    methods = order or sorted({p["job"]["method"] for p in payloads})
    return {
        "format": RESULTS_FORMAT, "version": 1, "experiment": experiments[0],
        "methods": methods, "partial": True, "preset": presets[0] if len(presets) == 1
        else presets, "jobs": len(payloads), "rows": [],
    }  # fmt: skip


def _list(args: argparse.Namespace, stop: StopRequest) -> int:
    from baselines.methods import METHODS

    print("methods:")
    for m in METHODS.values():
        where = "any platform" if m.platforms is None else ", ".join(sorted(m.platforms))
        print(f"  {m.name:10s} {m.family:12s} {m.description} [serves "
              f"{', '.join(sorted(m.experiments))}; {where}]")  # fmt: skip
    print("experiments:")
    for e in EXPERIMENTS.values():
        print(f"  {e.name:9s} {e.help}; default envs {', '.join(e.envs)}; "
              f"default methods {', '.join(e.methods)}")  # fmt: skip
    print("presets: " + ", ".join(PRESETS))
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sa-compare", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for name, exp in EXPERIMENTS.items():
        p = sub.add_parser(name, help=exp.help)
        p.set_defaults(func=_run, experiment=name)
        p.add_argument("--env", help=f"comma-separated env IDs (default: {','.join(exp.envs)})")
        p.add_argument("--import", dest="imports", action="append", default=[],
                       metavar="MODULE", help="import MODULE first (it registers your own env "
                       "IDs; repeatable)")  # fmt: skip
        p.add_argument("--methods", help=f"comma-separated (default: {','.join(exp.methods)})")
        p.add_argument("--preset", default="cpu", choices=sorted(PRESETS))
        p.add_argument("--seed", type=int, default=0, help="first seed")
        p.add_argument("--seeds", type=int, help="number of seeds (default: the preset's)")
        p.add_argument("--out", help=f"output folder (default: results/{name})")
        p.add_argument("--workers", type=int, default=1, help="processes (default 1)")
        p.add_argument("--backend", default="process", choices=["process", "ray"],
                       help="where jobs run: local processes (default) or Ray; either "
                       "way at most --workers at a time")  # fmt: skip
        p.add_argument("--grace", type=float, default=DEFAULT_GRACE_S, metavar="SECONDS",
                       help="after a first Ctrl-C, how long running jobs may go on before "
                       f"they are terminated (default {DEFAULT_GRACE_S:g}); a second Ctrl-C "
                       "stops at once")  # fmt: skip
        p.add_argument("--pairs", type=int, help="start/goal pairs per world (navigate)")
        p.add_argument(
            "--set",
            action="append",
            metavar="KEY=VALUE",
            help="override a preset field, e.g. --set train_episodes=8",
        )
        p.add_argument("--planner-dtype", choices=sorted(MATMUL_DTYPES),
                       help="precision of the learned models' matmuls while planning "
                            "(default float32; bfloat16: 1.5-2x faster plans on a CPU with "
                            "bf16 units or a GPU, 1.3-18x slower on a CPU without them; "
                            "SA-PETS / PETS only)")  # fmt: skip
        p.add_argument("--data-cache", metavar="DIR", help="where the jobs of a seed share "
                       "their passive training data (default: OUT/data; 'none': every job "
                       "simulates its own)")  # fmt: skip
        p.add_argument("--no-progress", action="store_true")
    p = sub.add_parser("report", help="re-make table and figures from an --out folder")
    p.add_argument("--out", required=True)
    p.add_argument("--methods", help="comma-separated: the methods' order in the table (the "
                   "first is the paired comparison's reference); needed to order a partial "
                   "report, made from jobs/ when results.json is not there")  # fmt: skip
    p.add_argument("--merge", action="append", metavar="DIR", help="add the rows of another "
                   "run of the same experiment (its results.json) for methods this one lacks, "
                   "e.g. learned methods beside a run of the ceilings; repeatable")  # fmt: skip
    p.set_defaults(func=_report)
    sub.add_parser("list", help="methods, experiments, presets").set_defaults(func=_list)
    return ap


def run_command(argv: list[str] | None, stop: StopRequest) -> int:
    """Parse ``argv`` and run its command under ``stop`` (its handlers installed); a bad
    argument is one line on stderr and exit 2."""
    args = build_parser().parse_args(argv)
    if stop.requested and args.func is not _run:  # Ctrl-C while this module was imported
        return stop.exit_code
    try:
        return args.func(args, stop)
    except (ValueError, RuntimeError) as e:
        print(f"sa-compare: error: {e}", file=sys.stderr)
        return 2
