"""Transition datasets: the replay buffer of the active loop and the file of the passive mode.

A :class:`TransitionDataset` holds, per transition ``t``: ``state`` s_t, ``action`` a_t (as
executed, i.e. clipped to the action box), ``next_state`` s_{t+1}, ``symbol`` (the situation
symbol the agent *had when it acted*, computed from transitions before t, so it never
contains s_{t+1}), ``situation_id`` (-1: none yet / not annotated), ``latent`` (the env's
hidden condition during the step, ``info["latent"]``; evaluation only, -1 if unknown) and
``episode``.

On disk (``.npz``, written atomically by
:func:`~sa_agents.situation.library.save_npz_atomic`): a JSON header ``{"format":
"sa_agents.transition_dataset", "version": 1, "state_dim", "action_dim", "symbol_dim", "n",
"meta": {...}}`` and the arrays ``states`` [N, S] f8, ``actions`` [N, A] f8, ``next_states``
[N, S] f8, ``symbols`` [N, K] f8 (K may be 0), ``situation_ids``, ``latents``, ``episodes``
[N] i8. A wrong, corrupt or inconsistent file raises ``ValueError``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sa_agents.rollout import ExplorerPolicy, run_steps
from sa_agents.situation import TransitionFeaturizer
from sa_agents.situation.base import Identifier
from sa_agents.situation.registry import as_config
from sa_agents.situation.tracker import SituationTracker
from sa_agents.util import load_npz_checked, save_npz_atomic

FORMAT = "sa_agents.transition_dataset"
VERSION = 1
FIELDS = ("states", "actions", "next_states", "symbols", "situation_ids", "latents", "episodes")
_INT_FIELDS = ("situation_ids", "latents", "episodes")

Policy = Callable[[np.ndarray, dict, np.random.Generator], np.ndarray]


class TransitionDataset:
    """Growable columns of transitions (amortized O(1) :meth:`add`); views via properties."""

    def __init__(
        self, state_dim: int, action_dim: int, symbol_dim: int = 0, meta: dict | None = None
    ):
        self.state_dim, self.action_dim, self.symbol_dim = (
            int(state_dim),
            int(action_dim),
            int(symbol_dim),
        )
        self.meta = dict(meta or {})
        self._n = 0
        self._cols = self._empty(16)

    def _empty(self, cap: int) -> dict[str, np.ndarray]:
        S, A, K = self.state_dim, self.action_dim, self.symbol_dim
        return {
            "states": np.zeros((cap, S)),
            "actions": np.zeros((cap, A)),
            "next_states": np.zeros((cap, S)),
            "symbols": np.zeros((cap, K)),
            "situation_ids": np.full(cap, -1, dtype=np.int64),
            "latents": np.full(cap, -1, dtype=np.int64),
            "episodes": np.zeros(cap, dtype=np.int64),
        }

    def __len__(self) -> int:
        return self._n

    def _reserve(self, extra: int) -> None:
        cap = len(self._cols["episodes"])
        if self._n + extra <= cap:
            return
        new = self._empty(max(2 * cap, self._n + extra))
        for k, v in self._cols.items():
            new[k][: self._n] = v[: self._n]
        self._cols = new

    def add(
        self,
        state: np.ndarray,
        action: np.ndarray,
        next_state: np.ndarray,
        symbol: np.ndarray | None = None,
        situation_id: int = -1,
        latent: int = -1,
        episode: int = 0,
    ) -> None:
        """Append one transition."""
        self._reserve(1)
        i, c = self._n, self._cols
        c["states"][i] = state
        c["actions"][i] = np.asarray(action, dtype=np.float64).reshape(-1)
        c["next_states"][i] = next_state
        if self.symbol_dim:
            if symbol is None:
                raise ValueError(f"this dataset stores {self.symbol_dim}-D symbols: pass symbol")
            c["symbols"][i] = np.asarray(symbol, dtype=np.float64).reshape(-1)
        c["situation_ids"][i], c["latents"][i], c["episodes"][i] = situation_id, latent, episode
        self._n += 1

    def extend(self, other: TransitionDataset) -> None:
        """Append every transition of a dataset with the same dimensions."""
        if (other.state_dim, other.action_dim, other.symbol_dim) != (
            self.state_dim,
            self.action_dim,
            self.symbol_dim,
        ):
            raise ValueError("datasets have different dimensions")
        self._reserve(len(other))
        for k in FIELDS:
            self._cols[k][self._n : self._n + len(other)] = getattr(other, k)
        self._n += len(other)

    # column views (no copies)
    @property
    def states(self) -> np.ndarray:
        return self._cols["states"][: self._n]

    @property
    def actions(self) -> np.ndarray:
        return self._cols["actions"][: self._n]

    @property
    def next_states(self) -> np.ndarray:
        return self._cols["next_states"][: self._n]

    @property
    def symbols(self) -> np.ndarray:
        return self._cols["symbols"][: self._n]

    @property
    def situation_ids(self) -> np.ndarray:
        return self._cols["situation_ids"][: self._n]

    @property
    def latents(self) -> np.ndarray:
        return self._cols["latents"][: self._n]

    @property
    def episodes(self) -> np.ndarray:
        return self._cols["episodes"][: self._n]

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in FIELDS}

    @classmethod
    def from_arrays(
        cls, arrays: dict[str, np.ndarray], meta: dict | None = None
    ) -> TransitionDataset:
        """Build from column arrays (symbols, ids, latents, episodes optional); checks shapes."""
        try:
            s = np.asarray(arrays["states"], dtype=np.float64)
            a = np.asarray(arrays["actions"], dtype=np.float64)
            s2 = np.asarray(arrays["next_states"], dtype=np.float64)
        except KeyError as e:
            raise ValueError(f"missing dataset column {e}") from None
        if a.ndim == 1:
            a = a[:, None]
        n = s.shape[0] if s.ndim == 2 else -1
        sym = np.asarray(arrays.get("symbols", np.zeros((max(n, 0), 0))), dtype=np.float64)
        if sym.ndim == 1:
            sym = sym[:, None]
        if (
            s.ndim != 2
            or s2.shape != s.shape
            or a.ndim != 2
            or len(a) != n
            or sym.ndim != 2
            or len(sym) != n
        ):
            raise ValueError(
                f"inconsistent dataset columns: states {s.shape}, actions {a.shape}, "
                f"next_states {s2.shape}, symbols {sym.shape}"
            )
        ds = cls(s.shape[1], a.shape[1], sym.shape[1], meta)
        ds._reserve(n)
        c = ds._cols
        c["states"][:n], c["actions"][:n], c["next_states"][:n], c["symbols"][:n] = s, a, s2, sym
        for k in _INT_FIELDS:
            if k in arrays:
                v = np.asarray(arrays[k])
                if v.shape != (n,) or not np.issubdtype(v.dtype, np.integer):
                    raise ValueError(f"column {k} must be an integer vector of length {n}")
                c[k][:n] = v
        ds._n = n
        return ds

    def subset(self, index: np.ndarray) -> TransitionDataset:
        """A copy with the rows ``index`` (integer indices or a boolean mask)."""
        return TransitionDataset.from_arrays(
            {k: v[index] for k, v in self.arrays().items()}, self.meta
        )

    def with_symbols(self, symbols: np.ndarray, situation_ids: np.ndarray) -> TransitionDataset:
        """A copy with new symbol and situation-id columns (e.g. after annotation)."""
        arrays = dict(self.arrays())
        arrays["symbols"] = np.asarray(symbols, dtype=np.float64).reshape(len(self), -1)
        arrays["situation_ids"] = np.asarray(situation_ids, dtype=np.int64)
        return TransitionDataset.from_arrays(arrays, self.meta)

    def save(self, path: str | os.PathLike) -> Path:
        return write_dataset(path, self)

    @classmethod
    def load(cls, path: str | os.PathLike) -> TransitionDataset:
        return read_dataset(path)


def write_dataset(path: str | os.PathLike, ds: TransitionDataset) -> Path:
    """Write ``ds`` atomically in the format described in the module docstring."""
    header = {
        "format": FORMAT,
        "version": VERSION,
        "state_dim": ds.state_dim,
        "action_dim": ds.action_dim,
        "symbol_dim": ds.symbol_dim,
        "n": len(ds),
        "meta": ds.meta,
    }
    return save_npz_atomic(path, header, ds.arrays())


def read_dataset(path: str | os.PathLike) -> TransitionDataset:
    """Read a file written by :func:`write_dataset`; ``ValueError`` if wrong or corrupt."""
    header, arrays = load_npz_checked(path, FORMAT, VERSION)
    missing = [k for k in FIELDS if k not in arrays]
    if missing:
        raise ValueError(f"{path} lacks dataset columns {missing}")
    ds = TransitionDataset.from_arrays(arrays, header.get("meta"))
    expect = (
        header.get("state_dim"),
        header.get("action_dim"),
        header.get("symbol_dim"),
        header.get("n"),
    )
    if expect != (ds.state_dim, ds.action_dim, ds.symbol_dim, len(ds)):
        raise ValueError(f"{path}: header {expect} does not match the arrays")
    return ds


# ------------------------------------------------------------------------- annotation
ANNOTATIONS = ("online", "segment")


def annotate_situations(
    ds: TransitionDataset,
    layout: Any,
    identifier: Identifier | None = None,
    featurizer: Any = None,
    *,
    labels: str = "online",
    **identifier_kwargs: Any,
) -> tuple[TransitionDataset, Identifier]:
    """Label every row of ``ds`` with a situation (passive mode).

    ``labels="online"`` (default): feed ``ds`` in order through the identifier. Row t gets
    the symbol and id the identifier had *before* seeing transition t (what an agent acting
    at t would have had), exactly as :func:`collect` records them with the wrapper on. Each
    episode starts with ``identifier.end_run()`` (closing whatever run was open), and the
    last one is closed at the end; the identifier learns if it is in training mode.

    ``labels="segment"``: the dataset is given whole, so label it with the identifier's MAP
    segmentation instead (``identifier.map_labels``, e.g.
    :meth:`~sa_agents.situation.dynamics_identifier.DynamicsIdentifier.map_labels`): row t
    gets the MAP situation *of transition t* given every row, and its symbol
    (``identifier.symbol_of``). Nothing is learned. ``ValueError`` for an identifier
    without offline segmentation. ``featurizer``: what builds the vectors the identifier
    reads (default a :class:`TransitionFeaturizer` of ``layout``).

    Returns the annotated copy and the identifier.
    """
    if labels not in ANNOTATIONS:
        raise ValueError(f"labels must be one of {ANNOTATIONS}, got {labels!r}")
    feat = TransitionFeaturizer(layout, ds.action_dim) if featurizer is None else featurizer
    if labels == "segment":
        return _annotate_segmented(ds, feat, identifier), identifier
    if identifier is None:
        tracker = SituationTracker(feat, config=as_config(None, **identifier_kwargs))
    elif identifier_kwargs:
        raise TypeError(f"identifier given, so these are not used: {sorted(identifier_kwargs)}")
    else:
        tracker = SituationTracker(feat, identifier)
    n = len(ds)
    symbols = np.zeros((n, tracker.symbol_dim))
    ids = np.full(n, -1, dtype=np.int64)
    prev_ep = None
    for t in range(n):
        ep = ds.episodes[t]
        if ep != prev_ep:
            tracker.reset()  # rows bring their own previous state
            prev_ep = ep
        symbols[t], ids[t] = tracker.current.symbol, tracker.current.id
        tracker.step(ds.actions[t], ds.next_states[t], prev_state=ds.states[t])
    tracker.reset()
    return ds.with_symbols(symbols, ids), tracker.identifier


def supports_segmentation(identifier: Any) -> bool:
    """Whether ``identifier`` can label a whole dataset offline (``map_labels``)."""
    return callable(getattr(identifier, "map_labels", None))


def _annotate_segmented(ds: TransitionDataset, feat: Any, identifier: Any) -> TransitionDataset:
    if identifier is None or not supports_segmentation(identifier):
        raise ValueError(
            f"labels='segment' needs an identifier with offline segmentation (map_labels), "
            f"got {type(identifier).__name__}; use labels='online'"
        )
    rows = zip(ds.states, ds.actions, ds.next_states, strict=True)
    X = np.array([feat(s, a, s2) for s, a, s2 in rows]).reshape(len(ds), -1)
    ids = np.asarray(identifier.map_labels(X, ds.episodes), dtype=np.int64)
    table = {int(k): identifier.symbol_of(int(k)) for k in np.unique(ids)}
    symbols = np.array([table[int(k)] for k in ids]).reshape(len(ds), identifier.symbol_dim)
    return ds.with_symbols(symbols, ids)


# ---------------------------------------------------------------------------- collection
def _random_policy(space) -> Policy:
    def act(obs: np.ndarray, info: dict, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(space.low, space.high).astype(space.dtype)

    return act


class _Recorder(ExplorerPolicy):
    """The collection policy: records every transition with the situation the agent had
    when it acted (``info["situation"]`` of the step before, when the env is wrapped)."""

    def __init__(self, policy: Policy, rng: np.random.Generator, ds: TransitionDataset, bar=None):
        super().__init__(policy, rng)
        self.ds, self.bar, self.episode = ds, bar, 0
        self._situation: dict = {}

    def act(self, obs: Any, info: dict) -> np.ndarray:
        self._situation = info.get("situation", {})
        return super().act(obs, info)

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        sit = self._situation
        self.ds.add(s, a, s2, sit.get("symbol"), int(sit.get("id", -1)),
                    int(info.get("latent", -1)), self.episode)  # fmt: skip
        if self.bar is not None:
            self.bar.update(1)

    def end_episode(self) -> None:
        self.episode += 1


def collect(
    env_id: str,
    steps: int,
    policy: str | Policy = "random",
    seed: int = 0,
    situation: bool = False,
    env_kwargs: dict | None = None,
    identifier_kwargs: dict | None = None,
    max_episode_steps: int | None = None,
    progress: bool = False,
) -> TransitionDataset:
    """Roll ``env_id`` for ``steps`` transitions and record them (with ``info["latent"]``).

    ``policy``: ``"random"`` (uniform in the action box) or ``policy(obs, info, rng) ->
    action``; if it has a ``reset()`` method it is called at every episode start. Episodes
    (:func:`sa_agents.rollout.run_steps`) end on termination, truncation or
    ``max_episode_steps``; episode ``e`` is reset with seed ``seed + e``. With
    ``situation=True`` the env is wrapped by :func:`~sa_agents.make_situation_env`
    (``identifier_kwargs`` for it) and the symbol and id the agent had when acting are
    stored; ``meta["library"]`` is not saved here (use the wrapper's identifier yourself if
    you need it).
    """
    import gymnasium as gym

    import sa_envs  # noqa: F401  (registers the IDs)
    from sa_agents.wrappers import make_situation_env

    if situation:
        env = make_situation_env(env_id, env_kwargs=env_kwargs, **(identifier_kwargs or {}))
        k = env.tracker.symbol_dim
    else:
        env = gym.make(env_id, **(env_kwargs or {}))
        k = 0
    space = env.action_space
    act = _random_policy(space) if policy == "random" else policy
    if not callable(act):
        raise ValueError(f"policy must be 'random' or a callable, got {policy!r}")
    rng = np.random.default_rng(seed)
    space.seed(seed)
    layout = env.unwrapped.state_layout
    ds = TransitionDataset(
        layout.size, int(np.prod(space.shape)), k, {"env_id": env_id, "seed": seed}
    )
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=steps, desc=f"collect {env_id}", leave=False)
    try:
        run_steps(env, _Recorder(act, rng, ds, bar), steps, seed, max_episode_steps or None)
    finally:
        env.close()
        if bar is not None:
            bar.close()
    return ds
