"""One situation library across an SB3 vector env: the way to train SB3 agents with the symbol.

With :class:`~sa_agents.SituationObservationWrapper` inside each sub-env of a
``SubprocVecEnv``, every worker grows its own library, so "situation 0" means another thing
in each worker (and the policy sees inconsistent symbols). :class:`SituationVecEnvWrapper`
wraps the vector env instead: it runs in the main process, keeps one run state per sub-env
(its changepoint detector and window) and one identifier, whose prior and library all run
states share, and appends the symbol to every sub-env's observation.

    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import SubprocVecEnv
    from sa_agents.vec_wrapper import SituationVecEnvWrapper

    venv = SituationVecEnvWrapper(SubprocVecEnv([lambda: gym.make(env_id)] * 4), env_id=env_id)
    SAC("MlpPolicy", venv).learn(10_000)
    venv.identifier.save("library.npz")       # the one library of every sub-env

Sub-env 0 drives the identifier itself (its stream warms up the prior, exactly as one
wrapped env would); each other sub-env gets its own run state once the prior exists (the
vectors of its current run are kept until then and replayed, as the identifier replays its
own warm-up run). A situation any sub-env discovers is the same id and symbol for all.

The dynamics filter (:class:`~sa_agents.situation.dynamics_identifier.DynamicsIdentifier`,
``preset="filter"``) forks the same way (:meth:`DynamicsIdentifier.fork`): each sub-env has
its own filter belief, changepoint state and detector, and all share one prior and one
library object. Shared rather than copied: a copy per sub-env would drift apart in training
(each growing and refitting its own entries, so an id would mean another situation in each
worker: the problem this wrapper exists to solve), and frozen a copy buys nothing. In
training the forks hand each finished episode to the shared identifier's buffer, whose EM
refits (the only ones) fit the entries on every sub-env's data; a refit renumbers the
entries, and every fork's belief restarts when it sees the new library.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from sa_agents.situation.base import Identifier, SituationStep
from sa_agents.situation.tracker import SituationTracker, no_situation
from sa_agents.situation_info import situation_info
from sa_agents.wrappers import build_tracker, state_from_info, with_symbol_space
from sa_envs.core.platform import Platform
from sa_envs.core.state import StateLayout


def can_fork(identifier: Any) -> bool:
    """Whether the identifier can share its library with other streams (``fork()``)."""
    if isinstance(identifier, Identifier):
        return identifier.can_fork
    return callable(getattr(identifier, "fork", None))


class SharedRun:
    """One sub-env's run state on a shared identifier (the tracker's identifier for sub-envs
    other than the first): the shared one's ``fork()``, made once it has its prior;
    the shared identifier's training mode governs it."""

    def __init__(self, shared: Identifier):
        self.shared = shared
        self.dim = shared.dim
        self.run: Identifier | None = None
        self._waiting: list[np.ndarray] = []  # current run's vectors, before the prior

    @property
    def symbol_dim(self) -> int:
        return self.shared.symbol_dim

    def symbol_of(self, situation_id: int) -> np.ndarray:
        return self.shared.symbol_of(situation_id)

    def _synced(self) -> Identifier | None:
        if self.run is None and self.shared.prior is not None:
            self.run = self.shared.fork()
            waiting, self._waiting = self._waiting, []
            for x in waiting:
                self.run.step(x)
        if self.run is not None and self.run.training != self.shared.training:
            self.run.set_training(self.shared.training)
        return self.run

    def _no_situation(self, created: int | None = None) -> SituationStep:
        reset_step = getattr(self.shared, "reset_step", None)  # the identifier's own keys
        if reset_step is not None:
            return reset_step(created)
        return no_situation(self.shared.symbol_of(-1), created)

    def reset_step(self, created: int | None = None) -> SituationStep:
        """The shared identifier's answer before a first transition (its posterior length:
        every sub-env's ``info["situation"]`` has the same shapes)."""
        return self._no_situation(created)

    def step(self, x: np.ndarray) -> SituationStep:
        run = self._synced()
        if run is None:
            self._waiting.append(np.array(x, dtype=np.float64))
            return replace(self._no_situation(), run_length=len(self._waiting))
        return run.step(x)

    def end_run(self) -> int | None:
        run = self._synced()
        self._waiting = []
        return run.end_run() if run is not None else None


def shared_trackers(
    first: SituationTracker, identifier: Identifier, num_envs: int
) -> list[SituationTracker]:
    """One tracker per sub-env on one identifier: ``first`` steps ``identifier`` itself,
    each other sub-env a :class:`SharedRun` of it (``TypeError`` if it cannot fork)."""
    if num_envs > 1 and not can_fork(identifier):
        raise TypeError(
            f"{type(identifier).__name__} has no fork() for one run state per sub-env: "
            "use the paper's or the dynamics identifier (preset 'paper' or 'filter')"
        )
    first.identifier = identifier
    return [first] + [
        SituationTracker(first.featurizer, SharedRun(identifier), action_space=first.action_space)
        for _ in range(1, num_envs)
    ]


class SituationVecEnvWrapper(VecEnvWrapper):
    """Observation = each sub-env's observation + the situation symbol, from one identifier.

    Args:
        venv: an SB3 vector env of plain envs with flat ``Box`` observations that report
            ``info["state"]`` (``sa_envs`` envs, or any with a ``featurizer``).
        env_id: the sub-envs' registered ID (default: read from the first sub-env's spec), for
            its platform's identifier settings and state layout.
        settings: ``identifier``, ``featurizer``, ``preset``, ``dim``, ``library``,
            ``training`` and identifier settings, as for
            :class:`~sa_agents.SituationObservationWrapper` (:func:`~sa_agents.wrappers.
            build_tracker`); the vector length must be known here: a plain featurizer needs
            ``dim=``.

    ``info["situation"]`` of every sub-env holds the same keys as the single-env wrapper's.
    At an episode end, the sub-env's ``terminal_observation`` carries the symbol of its last
    step, and the new episode's first observation the "no situation" symbol.
    """

    def __init__(self, venv: VecEnv, env_id: str | None = None, **settings: Any):
        layout, platform = _layout_and_platform(venv, env_id)
        first = build_tracker(venv.action_space, layout, platform, **settings)
        if first.identifier is None:
            raise ValueError("a vector env needs the situation vector length: pass dim=")
        space = with_symbol_space(venv.observation_space, first.symbol_dim)
        super().__init__(venv, observation_space=space)
        self.trackers = [first]
        self._share(first.identifier)
        self._actions: np.ndarray | None = None

    def _share(self, identifier: Identifier) -> None:
        """Sub-env 0 steps ``identifier``; every other sub-env a run state sharing it."""
        self.trackers = shared_trackers(self.trackers[0], identifier, self.num_envs)

    @property
    def identifier(self) -> Identifier:
        """The shared identifier (its library is every sub-env's); save it for the test phase."""
        return self.trackers[0].identifier

    @identifier.setter
    def identifier(self, identifier: Identifier) -> None:
        """Use another identifier (e.g. a loaded library): every sub-env starts a new run."""
        self._share(identifier)
        for t in self.trackers:
            t.reset(t.prev_state)

    def set_training(self, training: bool) -> None:
        """Grow the shared library (True) or freeze it (test phase), for every sub-env."""
        self.identifier.set_training(training)

    def _augment(self, obs: np.ndarray, symbols: list[np.ndarray]) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32).reshape(len(symbols), -1)
        return np.concatenate([obs, np.asarray(symbols, dtype=np.float32)], axis=1)

    def reset(self) -> VecEnvObs:
        obs = self.venv.reset()
        symbols = []
        for i, tracker in enumerate(self.trackers):
            reset_info = self.venv.reset_infos[i]
            result = tracker.reset(state_from_info(None, reset_info))
            self.reset_infos[i] = {**reset_info, "situation": situation_info(result)}
            symbols.append(result.symbol)
        return self._augment(obs, symbols)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.array(actions)
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Every sub-env's transition first, then the episode ends (a run one sub-env closes
        is not in the library while another sub-env's step of the same vector step is
        identified)."""
        if self._actions is None:
            raise RuntimeError("step_async must come before step_wait")
        obs, rewards, dones, infos = self.venv.step_wait()
        symbols = []
        for i, tracker in enumerate(self.trackers):
            result = tracker.step(self._actions[i], state_from_info(None, infos[i]))
            infos[i]["situation"] = situation_info(result)
            symbols.append(result.symbol)
        for i in np.flatnonzero(dones):  # these sub-envs have already reset themselves
            if "terminal_observation" in infos[i]:
                last = infos[i]["terminal_observation"][None]
                infos[i]["terminal_observation"] = self._augment(last, [symbols[i]])[0]
            reset_info = self.venv.reset_infos[i]
            result = self.trackers[i].reset(state_from_info(None, reset_info))
            self.reset_infos[i] = {**reset_info, "situation": situation_info(result)}
            symbols[i] = result.symbol
        self._actions = None
        return self._augment(obs, symbols), rewards, dones, infos


def _layout_and_platform(
    venv: VecEnv, env_id: str | None
) -> tuple[StateLayout | None, Platform | None]:
    """The SB3 vector env's :func:`layout_and_platform`."""
    return layout_and_platform(env_id, lambda name: venv.get_attr(name, [0])[0])


def layout_and_platform(
    env_id: str | None, first_attr: Callable[[str], Any]
) -> tuple[StateLayout | None, Platform | None]:
    """The sub-envs' state layout and platform (``None`` where they have none): the platform
    of ``env_id``, else of the first sub-env's registered ID; else its ``state_layout``.
    ``first_attr(name)`` reads an attribute of the first sub-env (``AttributeError`` if it
    has none)."""
    import sa_envs

    if env_id is None:
        env_id = getattr(first_attr("spec"), "id", None)
    platform = None
    if env_id is not None:
        try:
            platform = sa_envs.platform_for(env_id)
        except TypeError:  # a registered env without a platform descriptor
            platform = None
    if platform is not None:
        return platform.state_layout, platform
    try:
        return first_attr("state_layout"), None
    except AttributeError:
        return None, None
