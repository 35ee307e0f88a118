"""Feed a recorded stream of situation vectors to an identifier, episode by episode.

Every offline use of an identifier (the examples, ``sa-compare`` probes, the tests) feeds a
stream in order, closes the open run at each episode boundary (a reset is not a hidden
switch, and a run must not span two episodes) and at the end, and keeps the ids and the
changes it declared. :func:`feed_stream` is that loop, once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sa_agents.situation.identifier import SituationStep


class _Feedable(Protocol):
    def step(self, x: np.ndarray) -> SituationStep: ...

    def end_run(self) -> int | None: ...


@dataclass(frozen=True)
class StreamPass:
    """What an identifier said over a stream of ``n`` rows.

    ``ids[t]``: the situation id after row ``t``. ``prior_ids[t]``: the id held before row
    ``t``, what an agent acting at ``t`` had (``-1`` at each episode's first row).
    ``declared``: the rows at which a change was declared; ``located``: for each, the row its
    new run started at (``t - run_length + 1``).
    """

    ids: np.ndarray
    prior_ids: np.ndarray
    declared: np.ndarray
    located: np.ndarray


def feed_stream(
    identifier: _Feedable, X: np.ndarray, episodes: np.ndarray | None = None
) -> StreamPass:
    """Feed rows of ``X`` ``[n, d]`` in order to ``identifier.step``; ``identifier.end_run()``
    before each row whose episode differs from the previous row's (``episodes`` ``[n]``; None:
    one episode) and after the last row. The identifier learns if it is in training mode.
    ``ValueError`` for a non-2-D ``X``, non-finite rows or an ``episodes`` of another length.
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must be [n, d], got shape {X.shape}")
    if not np.isfinite(X).all():
        bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
        raise ValueError(f"X has non-finite rows, first at {int(bad[0])}")
    n = X.shape[0]
    ep = np.zeros(n, dtype=np.int64) if episodes is None else np.asarray(episodes).reshape(-1)
    if ep.shape[0] != n:
        raise ValueError(f"episodes has {ep.shape[0]} entries for {n} rows")
    ids = np.full(n, -1, dtype=np.int64)
    prior = np.full(n, -1, dtype=np.int64)
    declared, located = [], []
    held = -1
    for t in range(n):
        if t and ep[t] != ep[t - 1]:
            identifier.end_run()
            held = -1
        prior[t] = held
        out = identifier.step(X[t])
        ids[t] = held = out.id
        if out.changepoint:
            declared.append(t)
            located.append(t - out.run_length + 1)
    if n:
        identifier.end_run()
    return StreamPass(ids, prior, np.array(declared, dtype=np.int64),
                      np.array(located, dtype=np.int64))  # fmt: skip
