"""One situation library across a Gymnasium vector env (``gym.make_vec``, any client).

The Gymnasium counterpart of :class:`~sa_agents.vec_wrapper.SituationVecEnvWrapper` (SB3):
it wraps the vector env in the main process, keeps one run state per sub-env on one shared
identifier (:func:`~sa_agents.vec_wrapper.shared_trackers`), and appends the symbol to
every sub-env's observation, so a situation any sub-env discovers has the same id and
symbol in all of them (with :class:`~sa_agents.SituationObservationWrapper` inside each
sub-env every worker would grow its own library).

    import gymnasium as gym
    from sa_agents import SituationVectorWrapper

    envs = SituationVectorWrapper(gym.make_vec(env_id, 4, vectorization_mode="async"))
    obs, infos = envs.reset(seed=0)          # obs: (4, obs_dim + symbol_dim)
    ...
    envs.identifier.save("library.npz")      # the one library of every sub-env

Gymnasium 1.x autoreset is respected in all three modes, so no transition across an
episode boundary reaches the identifier: with ``NEXT_STEP`` (``make_vec``'s default) the
step after a sub-env's episode ended is its reset (its action is ignored): the tracker
closes the run and restarts from the reset state. With ``SAME_STEP`` the final transition
goes in from ``infos["final_info"]["state"]`` (``final_obs`` gets its symbol) and the run
restarts from the reset state in the same step. With ``DISABLED`` only the sub-envs of
``reset(options={"reset_mask": ...})`` restart. Within a vector step every sub-env's
transition goes in before any run is closed, as in the SB3 wrapper.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space

from sa_agents.situation.base import Identifier, SituationStep
from sa_agents.situation_info import situation_info
from sa_agents.vec_wrapper import layout_and_platform, shared_trackers
from sa_agents.wrappers import build_tracker, with_symbol_space


class SituationVectorWrapper(VectorWrapper):
    """Observation = each sub-env's observation + the situation symbol, from one identifier.

    Args:
        env: a Gymnasium vector env of envs with flat ``Box`` observations that report
            ``info["state"]`` (``sa_envs`` envs, or any with a ``featurizer``).
        env_id: the sub-envs' registered ID (default: the vector env's or the first
            sub-env's spec), for its platform's identifier settings and state layout.
        settings: ``identifier``, ``featurizer``, ``preset``, ``dim``, ``library``,
            ``training`` and identifier settings, as for
            :class:`~sa_agents.SituationObservationWrapper`; a plain featurizer needs ``dim=``.

    ``infos["situation"]`` holds each key of the single-env wrapper's ``info["situation"]``
    batched over sub-envs (with Gymnasium's ``_key`` masks).
    """

    def __init__(self, env: VectorEnv, env_id: str | None = None, **settings: Any):
        super().__init__(env)
        if env_id is None:
            env_id = getattr(getattr(env, "spec", None), "id", None)
        layout, platform = layout_and_platform(env_id, lambda name: env.get_attr(name)[0])
        first = build_tracker(env.single_action_space, layout, platform, **settings)
        if first.identifier is None:
            raise ValueError("a vector env needs the situation vector length: pass dim=")
        self.trackers = shared_trackers(first, first.identifier, self.num_envs)
        self.single_observation_space = with_symbol_space(
            env.single_observation_space, first.symbol_dim
        )
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.autoreset_mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self._resetting = np.zeros(self.num_envs, dtype=bool)  # NEXT_STEP: reset this step

    @property
    def identifier(self) -> Identifier:
        """The shared identifier (its library is every sub-env's); save it for the test phase."""
        return self.trackers[0].identifier

    def set_training(self, training: bool) -> None:
        """Grow the shared library (True) or freeze it (test phase), for every sub-env."""
        self.identifier.set_training(training)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        mask = (options or {}).get("reset_mask")  # read first: the vector env pops it
        obs, infos = self.env.reset(seed=seed, options=options)
        which = np.ones(self.num_envs, bool) if mask is None else np.asarray(mask, bool)
        results = [t.current for t in self.trackers]
        for i in np.flatnonzero(which):
            results[i] = self.trackers[i].reset(_state(infos, i))
        self._resetting[which] = False
        infos["situation"], infos["_situation"] = _batched(results), np.ones(self.num_envs, bool)
        return self._augment(obs, results), infos

    def step(self, actions: Any):
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        done = np.logical_or(terminations, truncations)
        same_step = self.autoreset_mode == AutoresetMode.SAME_STEP
        results: list[SituationStep | None] = [None] * self.num_envs
        for i in np.flatnonzero(self._resetting):  # NEXT_STEP: episodes that ended last step
            results[i] = self.trackers[i].reset(_state(infos, i))
        for i, tracker in enumerate(self.trackers):
            if not self._resetting[i]:
                source = infos["final_info"] if same_step and done[i] else infos
                results[i] = tracker.step(actions[i], _state(source, i))
        if same_step and done.any():  # every transition first, then the runs end
            self._final(infos, results, done)
            for i in np.flatnonzero(done):
                results[i] = self.trackers[i].reset(_state(infos, i))
        self._resetting = done & (self.autoreset_mode == AutoresetMode.NEXT_STEP)
        infos["situation"], infos["_situation"] = _batched(results), np.ones(self.num_envs, bool)
        return self._augment(obs, results), rewards, terminations, truncations, infos

    def _final(self, infos: dict, results: list, done: np.ndarray) -> None:
        """SAME_STEP: the final observations and infos carry their last step's symbol."""
        final_obs = infos["final_obs"]
        for i in np.flatnonzero(done):
            final_obs[i] = self._augment(final_obs[i][None], [results[i]])[0]
        infos["final_info"]["situation"] = _batched(results)
        infos["final_info"]["_situation"] = np.array(done, dtype=bool)

    def _augment(self, obs: np.ndarray, results: list) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32).reshape(len(results), -1)
        symbols = np.asarray([r.symbol for r in results], dtype=np.float32)
        return np.concatenate([obs, symbols], axis=1)


def _state(infos: dict, i: int) -> np.ndarray:
    """Sub-env ``i``'s ``info["state"]`` from batched vector infos."""
    if "state" not in infos or not infos.get("_state", np.ones(i + 1, bool))[i]:
        raise KeyError(
            f"sub-env {i} reports no info['state']; the situation needs the env's state "
            "(sa_envs envs report it)"
        )
    return np.asarray(infos["state"][i], dtype=np.float64)


def _batched(results: list[SituationStep]) -> dict[str, Any]:
    """The sub-envs' :func:`situation_info` dicts as one dict of arrays with ``_key`` masks
    (Gymnasium's layout of vector infos)."""
    rows = [situation_info(r) for r in results]
    out: dict[str, Any] = {}
    for key in rows[0]:
        out[key] = np.array([row[key] for row in rows])
        out[f"_{key}"] = np.ones(len(rows), dtype=bool)
    return out


__all__ = ["SituationVectorWrapper"]
