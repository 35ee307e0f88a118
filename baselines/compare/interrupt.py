"""Ctrl-C for a running comparison: the first SIGINT stops it cleanly, a second at once.

The first SIGINT stops scheduling: jobs not started are dropped, running jobs get
``grace`` seconds to finish (those still running then are terminated, and rerun on resume),
and the run writes ``results.json`` and the table from the finished jobs. A second SIGINT
(or SIGTERM, or the grace period running out) terminates the running jobs at once. Either
way no worker outlives the run: pool workers ignore SIGINT (the run stops them) and exit
when their parent is gone (:func:`worker_init`).

The process-pool and Ray backends poll :attr:`StopRequest.requested` and
:attr:`StopRequest.expired`; the serial backend runs the job in this thread, so inside
:meth:`StopRequest.raising` the stop arrives as :class:`StopNow`, raised by the signal
handler (and by a ``SIGALRM`` timer at the end of the grace period).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Iterator

#: Seconds a running job may go on after the first Ctrl-C (``sa-compare --grace``).
DEFAULT_GRACE_S = 10.0


class StopNow(BaseException):
    """Abandon the job running in this thread (a ``BaseException``: no job catches it)."""


class StopRequest:
    """The state of SIGINT / SIGTERM during one run; a context manager that installs the
    handlers (main thread only) and restores the previous ones on exit."""

    def __init__(self, grace: float = DEFAULT_GRACE_S):
        self.signum: int | None = None  # the first signal received
        self.immediate = False  # a second signal, SIGTERM, or the grace period ran out
        self._signalled_at = self._deadline = float("inf")
        self._raise = False
        self._saved: dict[int, object] = {}
        self.set_grace(grace)

    def set_grace(self, grace: float) -> None:
        """Seconds running jobs may go on after the first Ctrl-C (also when it came before)."""
        if isinstance(grace, bool) or not isinstance(grace, int | float) or not grace >= 0:
            raise ValueError(f"--grace must be >= 0 seconds, got {grace!r}")
        self.grace = float(grace)
        if self.requested:
            self._deadline = self._signalled_at + self.grace

    @property
    def requested(self) -> bool:
        """A stop was asked for: start nothing more."""
        return self.signum is not None

    @property
    def expired(self) -> bool:
        """Running jobs must be terminated now."""
        return self.immediate or time.monotonic() >= self._deadline

    @property
    def exit_code(self) -> int:
        """The shell's code for the first signal (130 for SIGINT)."""
        return 128 + int(self.signum or signal.SIGINT)

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._saved[sig] = signal.signal(sig, self._on_signal)
            self._saved[signal.SIGALRM] = signal.signal(signal.SIGALRM, self._on_alarm)
        return self

    def __exit__(self, *exc) -> None:
        self._raise = False
        if self._saved:
            signal.setitimer(signal.ITIMER_REAL, 0)
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)
        self._saved.clear()

    def reinstall(self) -> None:
        """Take SIGINT / SIGTERM back from a library that set its own (Ray's ``init``)."""
        if self._saved:
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, self._on_signal)

    def _on_signal(self, signum: int, frame) -> None:
        if self.signum is None and signum == signal.SIGINT:
            self.signum = signum
            self._signalled_at = time.monotonic()
            self._deadline = self._signalled_at + self.grace
            if self._raise:
                self._arm()
            return
        self.signum = self.signum or signum
        self.immediate = True
        if self._raise:
            raise StopNow

    def _on_alarm(self, signum: int, frame) -> None:
        self.immediate = True
        if self._raise:
            raise StopNow

    def _arm(self) -> None:
        left = self._deadline - time.monotonic()
        if self.immediate or left <= 0:
            self.immediate = True
            raise StopNow
        signal.setitimer(signal.ITIMER_REAL, left)

    @contextlib.contextmanager
    def raising(self) -> Iterator[None]:
        """Deliver the stop as :class:`StopNow` in this thread while inside the block."""
        if not self._saved:  # not the main thread: nothing can be delivered here
            yield
            return
        self._raise = True
        try:
            if self.requested:
                self._arm()
            yield
        finally:
            self._raise = False
            signal.setitimer(signal.ITIMER_REAL, 0)


def worker_init(parent: int) -> None:
    """A pool worker's start: ignore SIGINT (a terminal's Ctrl-C reaches the whole process
    group; the parent decides what stops) and exit when the parent ``parent`` is gone, so
    that a killed run leaves no worker writing job files behind it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


@contextlib.contextmanager
def sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread while a worker process is spawned: the child starts with
    it blocked, so a Ctrl-C during its start-up (before :func:`worker_init`) is dropped, not
    a traceback. The parent gets a blocked signal once the block ends."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
