"""Run jobs in a local process pool (default) or on Ray, one result file per job.

Each finished job is written atomically to ``<out>/jobs/<key>.json``; a rerun with the same
``--out`` skips every job whose file exists, is valid and was run with the same preset
settings (a changed preset or ``--set`` reruns it), so an interrupted comparison resumes
without redoing finished work. A failed job is recorded in ``<out>/failed.json``
(with its traceback) and the others go on.
"""

from __future__ import annotations

import importlib
import json
import os
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from baselines.compare.experiments import EXPERIMENTS, Job
from baselines.compare.presets import Preset
from sa_agents.util import write_json_atomic

RESULT_FORMAT = "sa-compare.job"
RESULT_VERSION = 1


def job_path(out: Path, job: Job) -> Path:
    return Path(out) / "jobs" / f"{job.key}.json"


def load_job(path: Path) -> dict | None:
    """A finished job's payload, or ``None`` if the file is missing or not a valid result."""
    try:
        payload = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    ok = (
        isinstance(payload, dict)
        and payload.get("format") == RESULT_FORMAT
        and payload.get("version") == RESULT_VERSION
        and isinstance(payload.get("rows"), list)
    )
    return payload if ok else None


def import_modules(names: tuple[str, ...] | list[str]) -> None:
    """Import user modules that register their own env IDs (``sa-compare --import``);
    ``ValueError`` naming a module that cannot be imported."""
    for name in names:
        try:
            importlib.import_module(name)
        except ImportError as e:
            raise ValueError(f"--import {name}: cannot import it ({e})") from e


def _execute(
    job: Job,
    preset: Preset,
    out: str,
    verbose: bool = True,
    imports: tuple[str, ...] = (),
    data_cache: str | None = None,
) -> tuple[str, float]:
    """Run one job in a worker (after importing ``imports``, caching passive datasets in
    ``data_cache``) and write its file; returns (key, seconds)."""
    import torch

    from baselines.compare.experiments import set_data_cache, set_verbose

    import_modules(imports)

    torch.set_num_threads(1)
    set_verbose(verbose)
    set_data_cache(data_cache)
    t0 = time.perf_counter()
    rows = EXPERIMENTS[job.experiment].run(job, preset)
    wall = time.perf_counter() - t0
    write_json_atomic(
        job_path(Path(out), job),
        {"format": RESULT_FORMAT, "version": RESULT_VERSION, "job": job.to_dict(),
         "preset": preset.name, "preset_config": preset.to_dict(), "wall_s": wall,
         "rows": rows},
    )  # fmt: skip
    return job.key, wall


def run_jobs(
    jobs: list[Job],
    preset: Preset,
    out: Path,
    workers: int = 1,
    backend: str = "process",
    progress: bool = True,
    imports: tuple[str, ...] = (),
    data_cache: str | Path | None = None,
) -> dict[str, list]:
    """Run the unfinished ``jobs``; returns ``{"done", "skipped", "failed"}`` lists.

    ``imports``: modules every worker imports first (they register user env IDs).
    ``data_cache``: a folder where the jobs of a seed share their passive training data
    (:mod:`baselines.compare.data_cache`); ``None`` makes every job simulate its own."""
    out = Path(out)
    cache = None if data_cache is None else str(data_cache)
    config = json.loads(json.dumps(preset.to_dict()))  # as it reads back from a file

    def finished_before(job: Job) -> bool:
        payload = load_job(job_path(out, job))
        return payload is not None and payload.get("preset_config") == config

    todo = [j for j in jobs if not finished_before(j)]
    skipped = [j.key for j in jobs if j not in todo]
    done, failed = [], []
    from tqdm.auto import tqdm

    bar = tqdm(total=len(todo), desc="jobs", disable=not progress)
    if skipped and progress:
        tqdm.write(f"resuming: {len(skipped)} finished job(s) kept, {len(todo)} to run")

    def finished(job: Job, result=None, error: BaseException | None = None) -> None:
        if error is None:
            done.append(job.key)
            bar.set_postfix_str(f"{job.key} {result[1]:.0f}s")
        else:
            tb = "".join(traceback.format_exception(error))
            failed.append({"job": job.to_dict(), "error": repr(error), "traceback": tb})
            tqdm.write(f"FAILED {job.key}: {error!r}")
        bar.update(1)

    if backend == "ray":
        _run_ray(todo, preset, out, finished, progress, imports, cache)
    elif backend == "process":
        if workers <= 1:
            for job in todo:
                try:
                    finished(job, _execute(job, preset, str(out), progress, imports, cache))
                except Exception as e:  # noqa: BLE001  (recorded, the rest go on)
                    finished(job, error=e)
        else:
            ctx = get_context("spawn")  # torch + pybullet are not fork-safe
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futures = {
                    pool.submit(_execute, j, preset, str(out), progress, imports, cache): j
                    for j in todo
                }
                for fut in as_completed(futures):
                    job = futures[fut]
                    try:
                        finished(job, fut.result())
                    except Exception as e:  # noqa: BLE001
                        finished(job, error=e)
    else:
        raise ValueError(f"unknown backend {backend!r}; choose 'process' or 'ray'")
    bar.close()
    if failed:
        write_json_atomic(out / "failed.json", failed)
    elif (out / "failed.json").exists():
        (out / "failed.json").unlink()
    return {"done": done, "skipped": skipped, "failed": failed}


def _run_ray(
    todo: list[Job],
    preset: Preset,
    out: Path,
    finished,
    verbose: bool,
    imports: tuple = (),
    data_cache: str | None = None,
) -> None:
    """The same jobs as Ray tasks (``pip install situational-awareness[ray]``; a running
    cluster is used if ``RAY_ADDRESS`` is set, else a local one is started)."""
    try:
        import ray
    except ImportError as e:
        raise RuntimeError(
            "--backend ray needs ray: pip install 'situational-awareness[ray]'"
        ) from e
    if not ray.is_initialized():
        ray.init(address=os.environ.get("RAY_ADDRESS"))
    remote = ray.remote(num_cpus=1)(_execute)
    refs = {remote.remote(j, preset, str(out), verbose, imports, data_cache): j for j in todo}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        job = refs[ready[0]]
        try:
            finished(job, ray.get(ready[0]))
        except Exception as e:  # noqa: BLE001
            finished(job, error=e)


def finished_jobs(out: Path, jobs: list[Job] | None = None) -> list[dict]:
    """The payloads of the finished jobs under ``out`` (of ``jobs`` only, when given;
    else every valid file in ``out/jobs``, by name)."""
    paths = (
        [job_path(out, j) for j in jobs]
        if jobs is not None
        else sorted((Path(out) / "jobs").glob("*.json"))
    )
    return [p for p in map(load_job, paths) if p is not None]


def collect_rows(out: Path, jobs: list[Job] | None = None) -> list[dict]:
    """All rows of the finished jobs under ``out`` (of ``jobs`` only, when given)."""
    return [row for payload in finished_jobs(out, jobs) for row in payload["rows"]]
