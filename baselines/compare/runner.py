"""Run jobs in this process, a local process pool or on Ray, one result file per job.

Each finished job is written atomically to ``<out>/jobs/<key>.json``; a rerun with the same
``--out`` skips every job whose file exists, is valid and was run with the same preset
settings (a changed preset or ``--set`` reruns it), so an interrupted comparison resumes
without redoing finished work. A failed job is recorded in ``<out>/failed.json``
(with its traceback) and the others go on. Every backend keeps at most ``workers`` jobs
running and stops as a :class:`~baselines.compare.interrupt.StopRequest` says (Ctrl-C).
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import time
import traceback
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

from baselines.compare.experiments import EXPERIMENTS, Job, JobContext
from baselines.compare.interrupt import StopNow, StopRequest, sigint_blocked, worker_init
from baselines.compare.presets import Preset
from sa_agents.util import write_json_atomic

RESULT_FORMAT = "sa-compare.job"
RESULT_VERSION = 1
BACKENDS = ("process", "ray")
_POLL_S = 0.2  # how often a pool backend looks at the stop request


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


@dataclass(frozen=True)
class JobCall:
    """What every job of a run is called with (picklable: it travels to the workers)."""

    preset: Preset
    out: str
    ctx: JobContext = JobContext()
    imports: tuple[str, ...] = ()


def execute(job: Job, call: JobCall) -> tuple[str, float]:
    """Run one job (after importing ``call.imports``) and write its file; (key, seconds)."""
    import torch

    import_modules(call.imports)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    rows = EXPERIMENTS[job.experiment].run(job, call.preset, call.ctx)
    wall = time.perf_counter() - t0
    write_json_atomic(
        job_path(Path(call.out), job),
        {"format": RESULT_FORMAT, "version": RESULT_VERSION, "job": job.to_dict(),
         "preset": call.preset.name, "preset_config": call.preset.to_dict(), "wall_s": wall,
         "rows": rows},
    )  # fmt: skip
    return job.key, wall


@dataclass
class RunStatus:
    """What became of a run's jobs: ``done`` / ``skipped`` (finished before) keys,
    ``failed`` records, and whether a stop request cut it short."""

    total: int
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: list[dict] = field(default_factory=list)
    interrupted: bool = False

    @property
    def finished(self) -> int:
        return len(self.done) + len(self.skipped)


Finished = Callable[..., None]


def run_jobs(
    jobs: list[Job],
    call: JobCall,
    workers: int = 1,
    backend: str = "process",
    progress: bool = True,
    stop: StopRequest | None = None,
) -> RunStatus:
    """Run the unfinished ``jobs`` with at most ``workers`` at a time, until done or ``stop``
    asks (a fresh :class:`StopRequest` with no handlers installed when ``None``)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose from {BACKENDS}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    stop = stop or StopRequest()
    out = Path(call.out)
    config = json.loads(json.dumps(call.preset.to_dict()))  # as it reads back from a file

    def finished_before(job: Job) -> bool:
        payload = load_job(job_path(out, job))
        return payload is not None and payload.get("preset_config") == config

    todo = [j for j in jobs if not finished_before(j)]
    status = RunStatus(len(jobs), skipped=[j.key for j in jobs if j not in todo])
    from tqdm.auto import tqdm

    bar = tqdm(total=len(todo), desc="jobs", disable=not progress)
    if status.skipped and progress:
        tqdm.write(f"resuming: {len(status.skipped)} finished job(s) kept, {len(todo)} to run")

    def finished(job: Job, result=None, error: BaseException | None = None) -> None:
        if error is None:
            status.done.append(job.key)
            bar.set_postfix_str(f"{job.key} {result[1]:.0f}s")
        else:
            tb = "".join(traceback.format_exception(error))
            status.failed.append({"job": job.to_dict(), "error": repr(error), "traceback": tb})
            tqdm.write(f"FAILED {job.key}: {error!r}")
        bar.update(1)

    if backend == "ray":
        _run_ray(todo, call, finished, workers, stop)
    elif workers == 1:
        _run_serial(todo, call, finished, stop)
    else:
        _run_pool(todo, call, finished, workers, stop)
    bar.close()
    status.interrupted = stop.requested and status.finished < status.total
    if status.failed:
        write_json_atomic(out / "failed.json", status.failed)
    elif (out / "failed.json").exists():
        (out / "failed.json").unlink()
    return status


def _run_serial(todo: list[Job], call: JobCall, finished: Finished, stop: StopRequest) -> None:
    """Jobs in this process, one after another; a stop ends the running one with
    :class:`StopNow` (after the grace period, or at once on a second Ctrl-C)."""
    try:
        with stop.raising():
            for job in todo:
                if stop.requested:
                    return
                try:
                    result = execute(job, call)
                except Exception as e:  # noqa: BLE001  (recorded, the rest go on)
                    finished(job, error=e)
                else:
                    finished(job, result)
    except StopNow:
        return


def _run_pool(
    todo: list[Job], call: JobCall, finished: Finished, workers: int, stop: StopRequest
) -> None:
    """Jobs in ``workers`` spawned processes (torch and pybullet are not fork-safe), at most
    ``workers`` submitted at a time, so that a stop leaves nothing queued behind it."""
    pool = ProcessPoolExecutor(workers, get_context("spawn"), worker_init, (os.getpid(),))
    queue = list(reversed(todo))
    running: dict[Future, Job] = {}
    try:
        while queue or running:
            while queue and len(running) < workers and not stop.requested:
                job = queue.pop()
                with sigint_blocked():  # a worker may be spawned here
                    running[pool.submit(execute, job, call)] = job
            if stop.expired or (stop.requested and not running):
                break
            ready, _ = wait(running, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            for fut in ready:
                job = running.pop(fut)
                try:
                    finished(job, fut.result())
                except Exception as e:  # noqa: BLE001
                    finished(job, error=e)
    finally:
        if running:
            _terminate(pool)
        pool.shutdown(wait=True, cancel_futures=True)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool's workers now (``terminate_workers`` where Python has it, 3.14+)."""
    if hasattr(pool, "terminate_workers"):
        pool.terminate_workers()
        return
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()


def _run_ray(
    todo: list[Job], call: JobCall, finished: Finished, workers: int, stop: StopRequest
) -> None:
    """The same jobs as Ray tasks (``pip install situational-awareness[ray]``), at most
    ``workers`` at a time; a local Ray is started with ``workers`` CPUs (and shut down
    after), a running cluster is used if ``RAY_ADDRESS`` is set."""
    try:
        import ray
    except ImportError as e:
        raise RuntimeError(
            "--backend ray needs ray: pip install 'situational-awareness[ray]'"
        ) from e
    started = not ray.is_initialized()
    if started:
        address = os.environ.get("RAY_ADDRESS")
        kw = {} if address else {"num_cpus": workers}
        ray.init(address=address, include_dashboard=False, log_to_driver=call.ctx.verbose,
                 logging_level=logging.ERROR, **kw)  # fmt: skip
        stop.reinstall()
    remote = ray.remote(num_cpus=1, max_retries=0)(execute)
    queue = list(reversed(todo))
    running: dict = {}
    try:
        while queue or running:
            while queue and len(running) < workers and not stop.requested:
                job = queue.pop()
                running[remote.remote(job, call)] = job
            if stop.expired or (stop.requested and not running):
                break
            ready, _ = ray.wait(list(running), num_returns=1, timeout=_POLL_S)
            for ref in ready:
                job = running.pop(ref)
                try:
                    finished(job, ray.get(ref))
                except Exception as e:  # noqa: BLE001
                    finished(job, error=e)
    finally:
        for ref in running:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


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
