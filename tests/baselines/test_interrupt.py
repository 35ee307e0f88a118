"""Ctrl-C on a running ``sa-compare``, in real subprocesses, on every backend: the first
SIGINT stops it with exit 130, one line on stderr, ``results.json`` of the finished jobs and
no traceback; a second SIGINT (or the grace period running out) stops it at once; and no
worker process outlives the run, even when the run itself is killed."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
D1 = "sa_envs/UGV-Terrain-D1-v0"
LINE = re.compile(r"interrupted: (\d+) of (\d+) jobs done; rerun the same command to resume\n")
BACKENDS = {
    "serial": [],
    "pool": ["--workers", "2"],
    "ray": ["--backend", "ray", "--workers", "2"],
}


def _backend(name: str) -> list[str]:
    if name == "ray":
        pytest.importorskip("ray")
    return BACKENDS[name]


def _tagged(tag: str) -> list[int]:
    """The pids of live processes started with ``SA_COMPARE_TEST_TAG=tag`` (the run and
    everything it started: pool workers, Ray's processes)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes()
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if f"SA_COMPARE_TEST_TAG={tag}".encode() in env.split(b"\0") and state != "Z":
            pids.append(int(d.name))
    return pids


class Run:
    """``sa-compare detect`` (smoke preset) in its own process group, like a terminal's;
    its stderr is read as it comes (``progress``: with the progress bar)."""

    def __init__(self, out: Path, steps: int, seeds: int, *extra: str, progress: bool = False):
        self.out, self.tag = out, uuid.uuid4().hex
        cmd = [sys.executable, "-m", "baselines.compare.cli", "detect", "--env", D1,
               "--methods", "joint,filter", "--seeds", str(seeds), "--preset", "smoke",
               "--set", f"detect_steps={steps}", "--out", str(out), *extra,
               *([] if progress else ["--no-progress"])]  # fmt: skip
        env = {**os.environ, "SA_COMPARE_TEST_TAG": self.tag, "PYTHONPATH": str(ROOT)}
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            start_new_session=True,
        )  # fmt: skip
        self._err: list[bytes] = []
        self._reader = threading.Thread(target=self._read_err, daemon=True)
        self._reader.start()

    def _read_err(self) -> None:
        while chunk := self.proc.stderr.read1(4096):
            self._err.append(chunk)

    @property
    def err(self) -> str:
        return b"".join(self._err).decode()

    def jobs_done(self) -> int:
        return len(list((self.out / "jobs").glob("*.json")))

    def _wait(self, ready, what: str, timeout: float = 180) -> None:
        t0 = time.monotonic()
        while not ready():
            assert self.proc.poll() is None, self.err
            assert time.monotonic() - t0 < timeout, f"no {what} in {timeout} s"
            time.sleep(0.05)

    def wait_for_jobs(self, n: int) -> None:
        """Until ``n`` jobs have finished."""
        self._wait(lambda: self.jobs_done() >= n, f"{n} finished jobs")

    def wait_for_start(self) -> None:
        """Until the jobs start (the progress bar is drawn)."""
        self._wait(lambda: "jobs:" in self.err, "progress bar")

    def ctrl_c(self) -> None:
        """SIGINT to the whole process group, as a terminal sends it."""
        os.killpg(self.proc.pid, signal.SIGINT)

    def finish(self, timeout: float = 90) -> tuple[int, str, str]:
        try:
            out = self.proc.stdout.read() if self.proc.wait(timeout) is not None else b""
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
        self._reader.join(timeout=10)
        return self.proc.returncode, out.decode(), self.err

    def no_survivors(self, timeout: float = 15) -> None:
        t0 = time.monotonic()
        while (left := _tagged(self.tag)) and time.monotonic() - t0 < timeout:
            time.sleep(0.1)
        for pid in left:  # clean up before failing
            os.kill(pid, signal.SIGKILL)
        assert not left, f"processes outlived the run: {left}"


def _own(err: str) -> str:
    """stderr without the line pybullet's C library prints when it is imported."""
    return "".join(x for x in err.splitlines(True) if not x.startswith("pybullet build time"))


def _check_stopped(run: Run, code: int, err: str, total: int) -> int:
    """Exit 130, the one line (no traceback), and results.json of what finished."""
    assert code == 130, err
    assert "Traceback" not in err, err
    last = err.splitlines(keepends=True)[-1]
    match = LINE.fullmatch(last)
    assert match, err
    done, of = int(match[1]), int(match[2])
    assert of == total and done < total
    res = json.loads((run.out / "results.json").read_text())
    assert res["interrupted"] is True and res["partial"] is True and res["jobs"] == total
    finished = {(r["method"], r["seed"]) for r in res["rows"]}
    assert len(finished) == done == run.jobs_done()
    assert (run.out / "table.md").exists()
    return done


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_first_ctrl_c_lets_running_jobs_finish_and_writes_what_finished(tmp_path, backend):
    run = Run(tmp_path / "out", 150, 8, *_backend(backend))  # 16 jobs of about a second
    run.wait_for_jobs(1)
    run.ctrl_c()
    code, out, err = run.finish()
    done = _check_stopped(run, code, err, 16)
    assert done >= 1
    if backend != "ray":  # Ray prints its own start-up lines
        assert LINE.fullmatch(_own(err)) and out == ""  # the one line, nothing else
    run.no_survivors()


@pytest.mark.parametrize("backend", list(BACKENDS))
def test_second_ctrl_c_stops_at_once(tmp_path, backend):
    # long jobs and a long grace: only the second Ctrl-C can end the run soon
    run = Run(tmp_path / "out", 50_000, 4, "--grace", "600", *_backend(backend), progress=True)
    run.wait_for_start()
    time.sleep(3)  # the jobs are running
    run.ctrl_c()
    time.sleep(2)
    assert run.proc.poll() is None  # still waiting for the running jobs
    run.ctrl_c()
    t0 = time.monotonic()
    code, _, err = run.finish()
    assert time.monotonic() - t0 < 60
    assert _check_stopped(run, code, err, 8) == 0
    run.no_survivors()


def test_grace_period_ends_running_jobs(tmp_path):
    run = Run(tmp_path / "out", 50_000, 2, "--grace", "1", "--workers", "2", progress=True)
    run.wait_for_start()
    time.sleep(3)
    run.ctrl_c()
    t0 = time.monotonic()
    code, _, err = run.finish()
    assert time.monotonic() - t0 < 60
    assert _check_stopped(run, code, err, 4) == 0
    run.no_survivors()


def test_ctrl_c_while_starting_up_is_a_clean_stop(tmp_path):
    run = Run(tmp_path / "out", 150, 2)
    time.sleep(3)  # still importing torch and the envs
    run.ctrl_c()
    code, out, err = run.finish()
    assert _check_stopped(run, code, err, 4) == 0
    assert LINE.fullmatch(_own(err)) and out == ""


def test_a_killed_run_leaves_no_worker_behind(tmp_path):
    run = Run(tmp_path / "out", 150, 8, "--workers", "2")
    run.wait_for_jobs(1)
    run.proc.kill()  # SIGKILL to the run alone: its workers must notice and exit
    run.proc.wait()
    run.no_survivors(timeout=10)
    done = run.jobs_done()
    time.sleep(2)
    assert run.jobs_done() == done  # nothing writes job files after the run is gone
