"""SA-PETS: a situation-conditioned ensemble planned with MPPI, on any ``sa_envs`` env.

Active mode (the paper's Algorithm 1, :meth:`SAPETSAgent.train`): at the start of every
episode the ensemble is retrained on the whole replay buffer (the first episode, with an
empty buffer, acts at random to explore); during the episode MPPI plans from the current
state with the current situation symbol held constant over the horizon, the first action is
executed, and ``(s, theta, a, s')`` is recorded while the situation identifier runs and grows
its library. Test phase (:meth:`SAPETSAgent.evaluate`): library frozen (closest situation
used), no retraining, nothing recorded.

Passive mode (:meth:`SAPETSAgent.train_passive`): a :class:`TransitionDataset` is fed in order
through the identifier (it learns), every transition is labelled with its situation (the
dataset is given whole, so by the identifier's MAP segmentation where it has one, else by
the online pass; :func:`~sa_agents.pets.buffer.annotate_situations`), added to the buffer,
and the model is trained. Passive then
active (hybrid) works: the first active episode then already plans.

Situations: with a plain env the agent runs its own
:class:`~sa_agents.situation.tracker.SituationTracker` (a :class:`SituationIdentifier` on
:class:`TransitionFeaturizer` vectors of ``info["state"]``); with an env wrapped by
:class:`~sa_agents.SituationObservationWrapper` it reads the wrapper's tracker (so the
identifier is stepped exactly once per env step either way). The symbol recorded with a
transition is the one the agent *had when it acted*, as in :mod:`sa_agents.pets.buffer`.
Episodes run in the one episode loop, :func:`sa_agents.rollout.run_episode`, driven through
:class:`AgentPolicy`.
"""

from __future__ import annotations

import csv
import warnings
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from sa_agents.pets.agent_config import AgentConfig, default_spec
from sa_agents.pets.agent_file import FORMAT, VERSION, find_wrapper, load_agent, save_agent
from sa_agents.pets.buffer import (
    TransitionDataset,
    annotate_situations,
    read_dataset,
    supports_segmentation,
)
from sa_agents.pets.costs import task_cost
from sa_agents.pets.dynamics import EnsembleDynamics
from sa_agents.pets.model import DynamicsModel
from sa_agents.pets.mppi import MPPI, bf16_matmul_native, preset
from sa_agents.rollout import run_episode
from sa_agents.situation.base import Identifier
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.registry import as_config
from sa_agents.situation.tracker import SituationTracker
from sa_agents.wrappers import identifier_defaults
from sa_envs.core.platform import platform_of

__all__ = ["FORMAT", "METRIC_FIELDS", "VERSION", "AgentConfig", "AgentPolicy", "SAPETSAgent",
           "default_spec", "mean_next_state"]  # fmt: skip

#: Columns of the per-episode metrics CSV.
METRIC_FIELDS = (
    "episode",
    "phase",
    "return",
    "success",
    "steps",
    "situations",
    "train_loss",
    "val_loss",
    "fit_epochs",
    "plan_ms",
    "wall_s",
)


class SAPETSAgent:
    """Situationally-aware PETS for any ``sa_envs`` env (optionally already wrapped).

    Args:
        env: a ``sa_envs`` env (``info["state"]``, ``unwrapped.state_layout``), plain or wrapped
            by :class:`SituationObservationWrapper` (its identifier is then used).
        config: :class:`AgentConfig`; default: the platform's paper model and the "cpu" planner.
        identifier: an existing identifier (e.g. a loaded library); default: new, or the wrapper's.
        device: torch device of the model and the planner.
        metrics_csv: per-episode metrics are appended to this CSV when given.
        progress: tqdm bars for episodes (and model fits).
    """

    def __init__(
        self,
        env: gym.Env,
        config: AgentConfig | None = None,
        identifier: Identifier | None = None,
        device: str | torch.device = "cpu",
        metrics_csv: str | Path | None = None,
        progress: bool = False,
    ):
        self.env = env
        self.config = cfg = replace(config) if config is not None else AgentConfig()
        self.device = torch.device(device)
        self.metrics_csv = Path(metrics_csv) if metrics_csv is not None else None
        self.progress = bool(progress)
        u = env.unwrapped
        self.layout = getattr(u, "state_layout", None)
        if self.layout is None:
            raise ValueError("SAPETSAgent needs an env with unwrapped.state_layout (sa_envs)")
        space = env.action_space
        if not isinstance(space, gym.spaces.Box):
            raise TypeError(f"SAPETSAgent needs a Box action space, got {space}")
        self.action_low = np.asarray(space.low, dtype=np.float64).reshape(-1)
        self.action_high = np.asarray(space.high, dtype=np.float64).reshape(-1)
        self.action_dim = self.action_low.size
        self.platform = platform_of(env)

        wrapped = find_wrapper(env)
        #: stepped by the wrapper's own step when the env is wrapped, here otherwise
        self._own_tracker = wrapped is None
        if wrapped is not None:
            if wrapped.identifier is None:
                raise ValueError("the wrapper's identifier does not exist yet: give it dim=")
            if identifier is not None and identifier is not wrapped.identifier:
                raise ValueError("the env's wrapper has its own identifier; do not pass another")
            self.tracker = wrapped.tracker
        else:
            if cfg.identifier is None:
                settings = identifier_defaults(env)
            else:
                settings = as_config(cfg.identifier)
            featurizer = settings.featurizer(self.platform, self.action_dim)
            if identifier is None:
                settings = settings.resolve(settings.featurizer(self.platform), featurizer)
                identifier = settings.build(featurizer.dim)
            if identifier.dim != featurizer.dim:
                raise ValueError(f"identifier has dim {identifier.dim}, env needs {featurizer.dim}")
            self.tracker = SituationTracker(featurizer, identifier, action_space=space)
        identifier = self.identifier

        if cfg.model is None:
            cfg.model = default_spec(env)
        if isinstance(cfg.planner, str):
            cfg.planner = preset(cfg.planner, self.platform)
        self.model = DynamicsModel(
            cfg.model,
            self.layout,
            self.action_dim,
            symbol_dim=self._symbol_dim(),
            seed=cfg.seed,
            device=self.device,
        )
        self.planner = MPPI(
            self.action_low, self.action_high, cfg.planner, seed=cfg.seed, device=self.device
        )
        if cfg.planner.matmul_dtype == "bfloat16" and bf16_matmul_native(self.device) is False:
            warnings.warn(
                f"planner matmul_dtype 'bfloat16' on {self.device} without bf16 units "
                "(AVX512-BF16 or AMX on a CPU, Ampere or later on a GPU): the matmuls are "
                "emulated, plans slower than float32 (1.3-18x measured on CPUs)",
                RuntimeWarning,
                stacklevel=2,
            )
        self.buffer = TransitionDataset(self.layout.size, self.action_dim, self._symbol_dim())
        self.rng = np.random.default_rng(cfg.seed)
        self.episode = 0
        self.history: list[dict] = []
        self._recording = False
        self._fitted_on: tuple | None = None  # _fit_state() at the last fit

    def _symbol_dim(self) -> int:
        """Size of the symbol the model reads: the identifier's (a privileged subclass,
        :mod:`baselines.true_condition`, gives the true condition's instead)."""
        return self.identifier.symbol_dim

    # ------------------------------------------------------------------ acting
    @property
    def identifier(self) -> Identifier:
        """The situation identifier (the wrapper's, when the env is wrapped)."""
        return self.tracker.identifier

    @property
    def symbol(self) -> np.ndarray:
        """The current situation symbol (zeros before any situation exists)."""
        return self.tracker.current.symbol

    def act(self, state: np.ndarray, info: dict) -> np.ndarray:
        """One MPPI plan from ``state`` toward the task in ``info``; random before any fit."""
        if not self.model.fitted:
            return self.rng.uniform(self.action_low, self.action_high)
        cost = task_cost(self.env, info, self.config.cost)
        return self.planner.plan(np.asarray(state, dtype=np.float64), self.dynamics(), cost)

    def dynamics(self):
        """The planner's dynamics ``(states, actions, t) -> next`` for the current situation.

        Subclasses (baselines) override this to plan with another model through the same MPPI.
        """
        return EnsembleDynamics(
            self.model,
            self.config.model.members,
            symbol=self.symbol if self.config.model.uses_symbol else None,
            sample=self.config.sample,
            generator=self.planner.generator,
            device=self.device,
            matmul_dtype=self.config.planner.torch_matmul_dtype,
        )

    def predict_next(self, state: np.ndarray, action: np.ndarray) -> np.ndarray | None:
        """The model's mean next state for one executed command (control inconsistency);
        ``None`` before the first fit."""
        if not self.model.fitted:
            return None
        m = self.config.model.members
        sym = self.symbol if self.config.model.uses_symbol else None
        return mean_next_state(self.model, state, action, sym, m, self.layout, self.device)

    def start_episode(self, train: bool) -> None:
        """After ``env.reset``: close the previous run under the previous mode (it may become a
        situation if that was training), then switch (test phase = frozen library). A
        wrapper closes the run in its own ``reset``.

        When this starts the test phase after training (and ``config.final_fit``), the
        model is refitted once on the whole buffer if it has changed since the last fit.
        Why: Algorithm 1 retrains before each training episode, so the last episode's data
        would never reach the model, and freezing the dynamics filter runs a last EM refit,
        which renumbers the entries the model's symbols referred to; refitted now (buffer
        relabelled, :meth:`relabel_buffer`), the tested model knows the frozen library."""
        was_training = self.identifier.training
        if self._own_tracker:
            self.tracker.reset()  # the first transition brings its previous state (observe)
        self.identifier.set_training(train)
        self.planner.reset()
        self._recording = bool(train)
        if (
            was_training
            and not train
            and self.config.final_fit
            and self.model.fitted
            and self._fit_state() != self._fitted_on
        ):
            self._log_fit(self.episode, "final fit", self.train_model(), len(self.buffer))

    def _fit_state(self) -> tuple[int, int, int]:
        """What the model's fit depends on besides its seed: the buffer's size and the
        library's (entries, and the dynamics library's refit count)."""
        ident = self.identifier
        return len(self.buffer), ident.n_situations, ident.library_version

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        """After every env step: record ``(s, theta, a, s')`` when training (theta = the symbol
        the agent had when it acted), then update the situation."""
        if self._recording:
            self.buffer.add(
                s, a, s2, self.symbol, self.tracker.current.id,
                int(info.get("latent", -1)), self.episode,
            )  # fmt: skip
        if self._own_tracker:
            self.tracker.step(a, s2, prev_state=s)

    # ---------------------------------------------------------------- training
    def train_model(self) -> dict:
        """Fit the ensemble on the whole buffer (situation-weighted NLL when it reads symbols).

        A model that reads the symbol of a dynamics identifier is fitted on the buffer
        relabelled under the current library (:meth:`relabel_buffer`, unless
        ``config.relabel`` is off)."""
        uses = self.config.model.uses_symbol
        if uses and self.config.relabel and isinstance(self.identifier, DynamicsIdentifier):
            self.relabel_buffer()
        b = self.buffer
        hist = self.model.fit(
            b.states,
            b.actions,
            b.next_states,
            symbols=b.symbols if uses else None,
            situation_ids=b.situation_ids if uses else None,
            val_fraction=self.config.val_fraction,
            progress=self.progress,
        )
        self._fitted_on = self._fit_state()
        return hist

    def relabel_buffer(self) -> None:
        """Recompute every buffered transition's symbol and situation id under the
        dynamics identifier's library as it is now, frozen (nothing is learned).

        Why: the dynamics identifier refits its entries by EM while it learns, and a refit
        renumbers them, so the symbol recorded with a transition in episode 3 may mean
        another situation by episode 10; a model fitted on the recorded symbols learns from
        inputs whose meaning has changed, and acts on symbols of the current meaning. The
        symbols become those of an online pass over each buffered episode (row t: what the
        agent would have had before transition t, as when it acts), the ids those of the
        MAP segmentation (the situation-weighted loss groups by them), as the passive mode
        labels its dataset (:meth:`train_passive`). With its own tracker, the agent first
        closes the open run (as :meth:`start_episode` would next), so that the library is
        the one the next episode acts with; a wrapper closes its run in its own ``reset``.
        """
        if not isinstance(self.identifier, DynamicsIdentifier):
            raise TypeError(
                f"relabel_buffer needs a DynamicsIdentifier, got {type(self.identifier).__name__}"
            )
        if self._own_tracker:
            self.tracker.reset()
        if len(self.buffer) == 0 or self.identifier.n_situations == 0:
            return  # no situation yet: the recorded symbols are the no-situation ones
        self.buffer = self._annotate(self.buffer, self.identifier.frozen_copy())

    def _annotate(
        self,
        ds: TransitionDataset,
        identifier: DynamicsIdentifier,
        labels: str = "segment",
        symbols: str = "online",
    ) -> TransitionDataset:
        """``ds`` with the symbols and ids a frozen dynamics ``identifier`` gives it:
        ``"online"`` (its pass over each episode) or ``"segment"`` (its MAP segmentation),
        for each of the two columns."""
        feat = self.tracker.featurizer
        annotated, _ = annotate_situations(ds, self.layout, identifier, feat)
        if "segment" in (labels, symbols):
            seg, _ = annotate_situations(ds, self.layout, identifier, feat, labels="segment")
            annotated = annotated.with_symbols(
                (seg if symbols == "segment" else annotated).symbols,
                (seg if labels == "segment" else annotated).situation_ids,
            )
        return annotated

    def run_episode(
        self, train: bool = True, seed: int | None = None, max_steps: int | None = None
    ) -> dict:
        """One episode; ``train``: retrain first, grow the library, record transitions."""
        episode = self.episode
        ep = run_episode(self.env, AgentPolicy(self), train, seed, max_steps, predict=False)
        fit = ep.fit
        row = {
            "episode": episode,
            "phase": "train" if train else "test",
            "return": ep.ret,
            "success": int(ep.success),
            "steps": ep.steps,
            "situations": self.identifier.n_situations,
            "train_loss": fit["train_loss"][-1] if fit else float("nan"),
            "val_loss": fit.get("best_val_loss", float("nan")),
            "fit_epochs": fit.get("epochs", 0),
            "plan_ms": ep.plan_ms,
            "wall_s": ep.wall_s,
        }
        self._log(row)
        return row

    def train(self, episodes: int, seed: int = 0, max_steps: int | None = None) -> list[dict]:
        """Active mode: ``episodes`` episodes of Algorithm 1 (env reset seeds ``seed + i``)."""
        return self._episodes(episodes, True, seed, max_steps)

    def evaluate(
        self, episodes: int, seed: int = 10_000, max_steps: int | None = None
    ) -> list[dict]:
        """Test phase: library frozen, no retraining, nothing recorded."""
        was = self.identifier.training
        try:
            return self._episodes(episodes, False, seed, max_steps)
        finally:
            self.identifier.set_training(was)

    def _episodes(self, n: int, train: bool, seed: int, max_steps: int | None) -> list[dict]:
        from tqdm.auto import tqdm

        rows = []
        bar = tqdm(range(n), desc="train" if train else "test", disable=not self.progress)
        for i in bar:
            row = self.run_episode(train, seed + i, max_steps)
            rows.append(row)
            bar.set_postfix(ret=f"{row['return']:.2f}", ok=row["success"], sit=row["situations"])
        return rows

    def train_passive(
        self,
        dataset: TransitionDataset | str | Path,
        fit: bool = True,
        labels: str = "auto",
        symbols: str = "online",
    ) -> TransitionDataset:
        """Passive mode: annotate ``dataset`` with the identifier, add it, train.

        The identifier first learns from ``dataset`` in order (switched to training, as in
        the active loop). Then every row gets a situation id and a symbol:

        - ``labels`` (the ``situation_ids`` column, which situation a transition belongs
          to; the model's situation-weighted loss groups by it): ``"segment"``, the MAP
          segmentation of the whole dataset under the library it produced (row t: the MAP
          situation of transition t given every row, :func:`annotate_situations`);
          ``"online"``, the identifier's online pass (row t: what it had before transition
          t). ``"auto"`` (default): ``"segment"`` for an identifier with offline
          segmentation (the dynamics filter), else ``"online"``.
        - ``symbols`` (the model's input): ``"online"`` (default), the online pass's,
          which is what the agent will be given when it acts; ``"segment"``, the symbol of
          the MAP situation. Trained on MAP symbols and scored on online ones, SA-PETS's
          held-out NLL was worse on 5 of 6 runs (``results/identification/passive-labels``).

        A dynamics identifier's online pass is rerun frozen (its EM refits renumber the
        situations while it learns), so a symbol means at training what it will mean at
        test time. Returns the annotated copy.
        """
        for name, v, ok in (("labels", labels, ("auto", "online", "segment")),
                            ("symbols", symbols, ("online", "segment"))):  # fmt: skip
            if v not in ok:
                raise ValueError(f"{name} must be one of {ok}, got {v!r}")
        if labels == "auto":
            labels = "segment" if supports_segmentation(self.identifier) else "online"
        if "segment" in (labels, symbols) and not supports_segmentation(self.identifier):
            raise ValueError(
                f"{type(self.identifier).__name__} has no offline segmentation: "
                "use labels='online', symbols='online'"
            )
        ds = read_dataset(dataset) if isinstance(dataset, (str, Path)) else dataset
        if (ds.state_dim, ds.action_dim) != (self.layout.size, self.action_dim):
            raise ValueError(
                f"dataset has state/action dims {(ds.state_dim, ds.action_dim)}, the env "
                f"{(self.layout.size, self.action_dim)}"
            )
        self.identifier.set_training(True)
        feat = self.tracker.featurizer  # what the identifier reads
        annotated, _ = annotate_situations(ds, self.layout, self.identifier, feat)
        if isinstance(self.identifier, DynamicsIdentifier):
            self.identifier.set_training(False)  # a last refit over the dataset, then frozen
            annotated = self._annotate(ds, self.identifier, labels, symbols)
            self.identifier.set_training(True)
        arrays = dict(annotated.arrays())
        arrays["episodes"] = arrays["episodes"] + self.episode  # keep episodes distinct
        self.buffer.extend(TransitionDataset.from_arrays(arrays))
        self.episode = int(self.buffer.episodes.max()) + 1 if len(self.buffer) else self.episode
        if fit:
            self._log_fit(self.episode - 1, "passive", self.train_model(), len(ds))
        return annotated

    def _log_fit(self, episode: int, phase: str, hist: dict, steps: int) -> None:
        """One metrics row for a fit outside the episode loop (the trainer's history)."""
        self._log({"episode": episode, "phase": phase, "train_loss": hist["train_loss"][-1],
                   "val_loss": hist["best_val_loss"], "fit_epochs": hist["epochs"],
                   "situations": self.identifier.n_situations, "steps": steps})  # fmt: skip

    def _log(self, row: dict) -> None:
        row = {k: row.get(k, "") for k in METRIC_FIELDS}
        self.history.append(row)
        if self.metrics_csv is None:
            return
        self.metrics_csv.parent.mkdir(parents=True, exist_ok=True)
        new = not self.metrics_csv.exists() or self.metrics_csv.stat().st_size == 0
        with self.metrics_csv.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
            if new:
                w.writeheader()
            w.writerow(row)

    # ------------------------------------------------------------- persistence
    def save(self, path: str | Path) -> Path:
        """One ``.npz`` (atomic): model weights and normalizers, situation library, replay
        buffer, planner warm start and RNG states, config. The identifier's current run (its
        changepoint window) is not kept: save between episodes."""
        return save_agent(self, path)

    @classmethod
    def load(
        cls,
        path: str | Path,
        env: gym.Env,
        device: str | torch.device = "cpu",
        metrics_csv: str | Path | None = None,
        progress: bool = False,
    ) -> SAPETSAgent:
        """Rebuild a saved agent on ``env``; ``ValueError`` if the file is wrong or corrupt.

        If ``env`` is wrapped by :class:`SituationObservationWrapper`, the wrapper gets the
        saved identifier (its observations then carry the saved library's symbols).
        """
        return load_agent(cls, path, env, device, metrics_csv, progress)


class AgentPolicy:
    """An :class:`SAPETSAgent` (or subclass) as the episode loop's policy
    (:class:`sa_agents.rollout.EpisodePolicy`): retrain before a training episode (once the
    buffer holds two transitions), plan from ``info["state"]``, record, count episodes."""

    def __init__(self, agent: SAPETSAgent):
        self.agent = agent

    def begin_episode(self, train: bool) -> dict:
        if train and len(self.agent.buffer) >= 2:
            return self.agent.train_model() or {}
        return {}

    def start_episode(self, train: bool) -> None:
        self.agent.start_episode(train)

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.agent.act(np.asarray(info["state"], dtype=np.float64), info)

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        self.agent.observe(s, a, s2, info)

    def end_episode(self) -> None:
        self.agent.episode += 1

    def predict_next(self, s: np.ndarray, a: np.ndarray) -> np.ndarray | None:
        return self.agent.predict_next(s, a)


def mean_next_state(
    model,
    state: np.ndarray,
    action: np.ndarray,
    context: np.ndarray | None,
    members: int,
    layout,
    device: torch.device | str = "cpu",
) -> np.ndarray:
    """Ensemble-mean next state of a ``step(states, actions, context, members, sample)`` model
    for one ``(state, action)``: every member's mean, deltas averaged (angles wrapped)."""
    dev = torch.device(device)
    s = torch.as_tensor(np.asarray(state, dtype=np.float32), device=dev).reshape(1, -1)
    a = torch.as_tensor(np.asarray(action, dtype=np.float32), device=dev).reshape(1, -1)
    ctx = None
    if context is not None:
        ctx = torch.as_tensor(np.asarray(context, dtype=np.float32), device=dev).reshape(1, -1)
        ctx = ctx.expand(members, -1)
    idx = torch.arange(members, device=dev)
    nxt = model.step(s.expand(members, -1), a.expand(members, -1), ctx, idx, sample=False)
    delta = (nxt - s).double().cpu().numpy()
    ang = list(layout.angles)
    delta[:, ang] = np.arctan2(np.sin(delta[:, ang]), np.cos(delta[:, ang]))
    out = np.asarray(state, dtype=np.float64) + delta.mean(axis=0)
    out[ang] = np.arctan2(np.sin(out[ang]), np.cos(out[ang]))
    return out
