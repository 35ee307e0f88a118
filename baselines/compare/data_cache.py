"""A cache of the passive training datasets, so the methods of one seed share one file.

Every method of a seed trains on the same dataset (same env, source, budget and seed; see
:func:`baselines.compare.streams.quad_data`). Without a cache each job simulates it again:
100k gate-flight transitions take about 3 minutes alone on a 2-core laptop, a third of a
PETS job, and a comparison of three model-based methods makes every dataset three times.

Entries are ``<dir>/<source>-<env>-n<steps>-s<seed>-<hash>.npz`` in the
:class:`~sa_agents.pets.buffer.TransitionDataset` format, written atomically. The hash covers
``spec``, everything that determines the data (the generator's config included); the spec is
also stored in the entry's ``meta["cache_spec"]`` and checked on load. A generated dataset
gets the same ``meta`` before it is returned, so a job sees identical data whether it made
the entry or read it.

Concurrent workers that need the same entry wait on a lock file (``fcntl``, where the
platform has it) instead of simulating the same data twice. An entry that does not read
back (a truncated or foreign file, another spec) is regenerated, with a warning on stderr:
the cache holds derived data only.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from sa_agents.pets.buffer import TransitionDataset

try:  # POSIX; elsewhere concurrent workers may both generate (atomic writes keep it correct)
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None


def entry_path(cache_dir: str | Path, spec: dict) -> Path:
    """Where the dataset described by ``spec`` is cached (``spec`` must be JSON-able and
    hold ``source``, ``env_id``, ``steps`` and ``seed``)."""
    missing = [k for k in ("source", "env_id", "steps", "seed") if k not in spec]
    if missing:
        raise ValueError(f"dataset cache spec lacks {missing}: {spec}")
    blob = json.dumps(spec, sort_keys=True)
    digest = hashlib.sha256(blob.encode()).hexdigest()[:12]
    env = str(spec["env_id"]).replace("sa_envs/", "").replace("/", "_")
    name = f"{spec['source']}-{env}-n{int(spec['steps'])}-s{int(spec['seed'])}-{digest}.npz"
    return Path(cache_dir) / name


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` + ``.lock`` (a no-op without ``fcntl``)."""
    if fcntl is None:  # pragma: no cover
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "a") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def _read(path: Path, spec: dict) -> TransitionDataset | None:
    """The entry at ``path`` if it reads back and was made from ``spec`` (as JSON reads it
    back), else ``None``."""
    if not path.exists():
        return None
    try:
        ds = TransitionDataset.load(path)
    except (ValueError, OSError) as e:
        print(f"dataset cache: {path} is unreadable ({e}); regenerating", file=sys.stderr)
        return None
    if ds.meta.get("cache_spec") != spec:
        print(f"dataset cache: {path} was made from another spec; regenerating", file=sys.stderr)
        return None
    return ds


def cached_dataset(
    cache_dir: str | Path | None, spec: dict, make: Callable[[], TransitionDataset]
) -> TransitionDataset:
    """The dataset ``make()`` returns for ``spec``, read from ``cache_dir`` when an entry
    exists there and written there when not; ``cache_dir=None`` calls ``make()`` only."""
    if cache_dir is None:
        return make()
    path = entry_path(cache_dir, spec)
    spec = json.loads(json.dumps(spec))  # what the entry's meta holds once read back
    with _locked(path):
        ds = _read(path, spec)
        if ds is not None:
            return ds
        ds = make()
        if not isinstance(ds, TransitionDataset):
            raise TypeError(f"make() must return a TransitionDataset, got {type(ds).__name__}")
        ds.meta = {**ds.meta, "cache_spec": spec}
        ds.save(path)
        return ds
