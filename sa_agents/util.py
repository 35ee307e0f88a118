"""Small runtime helpers every part of ``sa_agents`` (and ``baselines``) shares.

- Atomic files: every saved artefact (library, agent, dataset, sa-compare job) is written to
  a temporary file in the same folder and moved into place with ``os.replace``, so a crash
  never leaves half a file; it gets the usual ``0644`` permissions (``mkstemp`` alone would
  leave ``0600``).
- :func:`single_thread`: torch on one thread for small batched linear algebra.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import numpy as np
import torch


@contextmanager
def single_thread() -> Iterator[None]:
    """Run torch on one thread inside the block: on small batched linear algebra two threads
    were measured 10-30x slower than one on a 2-core machine. Restores the caller's setting."""
    n = torch.get_num_threads()
    if n == 1:
        yield
        return
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(n)


def _file_mode() -> int:
    """``0666`` less the process umask (what ``open()`` would have given the file)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomic(path: str | os.PathLike, write: Callable[[IO], None], binary: bool) -> Path:
    """Call ``write(f)`` on a temp file beside ``path``, fsync it, then move it into place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json_atomic(path: str | os.PathLike, payload: dict | list) -> Path:
    """Write JSON atomically (see the module docstring)."""
    return write_atomic(path, lambda f: json.dump(payload, f, indent=1, allow_nan=True), False)


def save_npz_atomic(path: str | os.PathLike, header: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``header`` (JSON, stored as ``__header__``) and ``arrays`` to ``path``
    atomically; read it back with :func:`load_npz_checked`."""
    payload = dict(arrays)
    payload["__header__"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    return write_atomic(path, lambda f: np.savez(f, **payload), True)


_ZIP_MAGIC = b"PK\x03\x04"  # every .npz (a zip archive with entries) starts with this


def _read_npz(path: Path, not_it: str) -> tuple[object, dict[str, np.ndarray]]:
    """The decoded header and the arrays of a file written by :func:`save_npz_atomic`;
    ``ValueError`` starting ``not_it`` when the file is not one."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise
    except OSError as e:  # a folder, no permission, ...
        raise ValueError(f"{not_it}: it cannot be read ({e})") from e
    if not raw.startswith(_ZIP_MAGIC):
        # np.load would try it as a pickle and say "pickled data", which misleads
        raise ValueError(
            f"{not_it}: not an .npz archive (no zip signature; {len(raw)} bytes, "
            f"starting {raw[:8]!r})"
        )
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, EOFError) as e:
        raise ValueError(f"{not_it}: a damaged .npz archive ({e})") from e
    except ValueError as e:  # e.g. object arrays, which this project never writes
        raise ValueError(f"{not_it}: an .npz archive this project did not write ({e})") from e
    if "__header__" not in arrays:
        raise ValueError(f"{not_it}: an .npz archive without the header this project writes")
    try:
        header = json.loads(arrays.pop("__header__").tobytes().decode())
    except ValueError as e:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise ValueError(f"{not_it}: its header is not JSON ({e})") from e
    return header, arrays


def load_npz_checked(
    path: str | os.PathLike, fmt: str, max_version: int
) -> tuple[dict, dict[str, np.ndarray]]:
    """Read a file written by :func:`save_npz_atomic`, checking its format name and version;
    ``ValueError`` naming what the file is not when it is corrupt or of another kind."""
    path = Path(path)
    header, arrays = _read_npz(path, f"{path} is not a {fmt} file (corrupt or wrong type)")
    if not isinstance(header, dict) or header.get("format") != fmt:
        got = header.get("format") if isinstance(header, dict) else None
        raise ValueError(f"{path} holds {got!r}, expected {fmt!r}")
    version = header.get("version")
    # versions start at 1; a bool is an int to isinstance, not a version
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= max_version:
        raise ValueError(f"{path} has {fmt} version {version}; this code reads <= {max_version}")
    return header, arrays


def npz_format(path: str | os.PathLike, what: str) -> object:
    """The format name a file written by :func:`save_npz_atomic` declares (None if its
    header has none), so a loader can dispatch on it; ``ValueError`` saying it is not a
    ``what`` file when it is corrupt."""
    path = Path(path)
    header, _ = _read_npz(path, f"{path} is not a {what} file (corrupt or wrong type)")
    return header.get("format") if isinstance(header, dict) else None
