"""``--out`` for the scripts whose results are the tables they print: :func:`tee_stdout`
copies what a block prints to a file, written atomically when the block ends. A library
module, not a script."""

from __future__ import annotations

import contextlib
import io
import sys
from collections.abc import Iterator

from sa_agents.util import write_atomic


class _Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, s: str) -> int:
        for stream in self.streams:
            stream.write(s)
        return len(s)

    def flush(self) -> None:
        for stream in self.streams:
            stream.flush()


@contextlib.contextmanager
def tee_stdout(path: str | None) -> Iterator[None]:
    """Print as usual; with ``path``, also write everything printed there (text) at the end
    (also when the block raises: what was measured so far is kept)."""
    if path is None:
        yield
        return
    copy = io.StringIO()
    with contextlib.redirect_stdout(_Tee(sys.stdout, copy)):
        try:
            yield
        finally:
            write_atomic(path, lambda f: f.write(copy.getvalue()), binary=False)
