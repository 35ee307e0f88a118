"""Append the current situation symbol to any Gymnasium observation.

``SituationObservationWrapper`` feeds every transition of the env through a
:class:`~sa_agents.situation.tracker.SituationTracker`: it builds
``x_t = [f(s_{t-1}); a_{t-1}; f(s_t)]`` from the state each ``sa_envs`` env reports in
``info["state"]`` (described by ``env.unwrapped.state_layout``), runs a
:class:`~sa_agents.situation.SituationIdentifier` on it, and appends the symbol to the flat
observation. Any agent (SB3, your own) then sees the situation without knowing about it.

The situation library persists across episodes; a reset closes the current run (during
training that run may become a new situation) and starts a fresh one. Until the first step of
an episode, and whenever no situation exists yet, the symbol is all zeros and the id is -1.

For SB3's vector envs use :class:`~sa_agents.vec_wrapper.SituationVecEnvWrapper` instead: one
identifier and one library for all sub-envs (with this wrapper inside each sub-env, every
worker would grow its own library, and "situation 0" would mean something else in each).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sa_agents.situation import TransitionFeaturizer
from sa_agents.situation.base import Identifier
from sa_agents.situation.config import IdentifierConfig, action_dim_of
from sa_agents.situation.presets import default_preset, identifier_presets, preset_config
from sa_agents.situation.registry import as_config, load_identifier
from sa_agents.situation.tracker import Featurizer, SituationTracker
from sa_agents.situation_info import situation_info
from sa_envs.core.platform import Platform
from sa_envs.core.state import StateLayout

StateFn = Callable[[Any, dict], np.ndarray]


def state_from_info(obs: Any, info: dict) -> np.ndarray:
    """The ``sa_envs`` contract: the proprioceptive state is ``info["state"]``."""
    if "state" not in info:
        raise KeyError(
            "the environment does not report info['state']; pass state_fn=(obs, info) -> state "
            "(and a featurizer if it has no state_layout)"
        )
    return np.asarray(info["state"], dtype=np.float64)


class SituationObservationWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Observation = env observation + situation symbol; ``info["situation"]`` says more.

    Args:
        env: an env with a flat ``Box`` observation space.
        identifier: an identifier object (any registered kind); default: a new one sized for
            the featurizer, built from ``config`` (an
            :class:`~sa_agents.situation.config.IdentifierConfig`; default the platform's
            ``preset``) changed by ``identifier_kwargs``.
        featurizer: ``(s_prev, a, s) -> x``; default: :class:`TransitionFeaturizer` on
            ``env.unwrapped.state_layout``. A plain function needs ``dim=`` or gets its
            identifier at the first step, sized from the first vector.
        state_fn: ``(obs, info) -> state``; default: ``info["state"]``.
        preset: the platform's identifier preset a new identifier starts from
            (:mod:`sa_agents.situation.presets`); default ``"filter"`` on every ``sa_envs``
            platform (``"paper"`` for the paper's); ``identifier_kwargs`` change single
            settings.
        dim: the situation vector length, for a featurizer without a ``.dim``.
        library: a file saved by an identifier's ``save``: its identifier is loaded,
            frozen unless ``training=True`` (test phase).
        training: without ``library``, the new identifier's mode (default: training).

    The constructor arguments are recorded (``gymnasium.utils.RecordConstructorArgs``), so
    ``env.spec``, ``env.spec.make()`` and ``gym.make(env.spec)`` re-create the wrapped env;
    an ``identifier`` object is recorded as a copy of its state at construction.

    ``info["situation"]`` has one type per key on every step
    (:func:`~sa_agents.situation_info.situation_info`), so ``gym.make_vec(...,
    wrappers=[SituationObservationWrapper])`` can batch it: ``changepoint_at`` and
    ``created`` are -1 where there is none (never ``None``).
    """

    def __init__(
        self,
        env: gym.Env,
        identifier: Identifier | None = None,
        featurizer: Featurizer | None = None,
        state_fn: StateFn | None = None,
        preset: str | None = None,
        dim: int | None = None,
        library: str | Path | None = None,
        training: bool | None = None,
        **identifier_kwargs: Any,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, identifier=identifier, featurizer=featurizer, state_fn=state_fn,
            preset=preset, dim=dim, library=library, training=training, **identifier_kwargs,
        )  # fmt: skip
        gym.Wrapper.__init__(self, env)
        space = env.observation_space
        u = env.unwrapped
        self.tracker = build_tracker(
            env.action_space, getattr(u, "state_layout", None), getattr(u, "platform", None),
            identifier=identifier, featurizer=featurizer, preset=preset, dim=dim,
            library=library, training=training, **identifier_kwargs,
        )  # fmt: skip
        self.state_fn = state_fn or state_from_info
        self.observation_space = with_symbol_space(space, self.tracker.symbol_dim)

    @property
    def identifier(self) -> Identifier | None:
        """The tracker's identifier (``None`` until the first step for a featurizer of unknown
        size); assign a loaded one of the same sizes to use its library."""
        return self.tracker.identifier

    @identifier.setter
    def identifier(self, identifier: Identifier) -> None:
        self.tracker.identifier = identifier

    @property
    def featurizer(self) -> Featurizer:
        return self.tracker.featurizer

    def _augment(self, obs: Any, symbol: np.ndarray) -> np.ndarray:
        flat = np.asarray(obs, dtype=np.float32).ravel()
        return np.concatenate([flat, symbol.astype(np.float32)])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        result = self.tracker.reset(self.state_fn(obs, info))
        info = dict(info)
        info["situation"] = situation_info(result)
        return self._augment(obs, result.symbol), info

    def step(self, action: Any):
        if self.tracker.prev_state is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        result = self.tracker.step(action, self.state_fn(obs, info))
        info = dict(info)
        info["situation"] = situation_info(result)
        return self._augment(obs, result.symbol), reward, terminated, truncated, info


def with_symbol_space(space: gym.Space, symbol_dim: int) -> gym.spaces.Box:
    """A flat ``Box`` observation space with ``symbol_dim`` unbounded entries appended
    (``TypeError`` for any other space)."""
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise TypeError(f"needs a flat Box observation space, got {space}")
    low = np.concatenate([space.low, np.full(symbol_dim, -np.inf)]).astype(np.float32)
    high = np.concatenate([space.high, np.full(symbol_dim, np.inf)]).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def build_tracker(
    action_space: gym.Space,
    layout: StateLayout | None = None,
    platform: Platform | None = None,
    identifier: Identifier | None = None,
    featurizer: Featurizer | None = None,
    preset: str | None = None,
    dim: int | None = None,
    library: str | Path | None = None,
    training: bool | None = None,
    config: IdentifierConfig | None = None,
    **settings: Any,
) -> SituationTracker:
    """The :class:`SituationTracker` of an env with this action space, state layout and
    platform (what both situation wrappers build; arguments as theirs).

    Three ways in: an ``identifier`` object (used as it is, on a plain
    :class:`TransitionFeaturizer` unless a featurizer is given); a saved ``library``
    (loaded, frozen unless ``training``, on the featurizer of the preset it was saved with
    unless another ``preset`` is named); or a new identifier from ``config`` (default: the
    platform's ``preset``, :func:`identifier_defaults`), changed by ``settings``, built by
    :meth:`~sa_agents.situation.config.IdentifierConfig.build_tracker`.
    """
    if featurizer is None and layout is None:
        raise ValueError("env.unwrapped has no state_layout: pass featurizer=(s_prev, a, s) -> x")
    if library is not None:
        if identifier is not None or config is not None or settings:
            raise TypeError("identifier settings come from the saved library; drop the kwargs")
        return _library_tracker(
            action_space, layout, platform, featurizer, preset, dim, library, training
        )
    if identifier is not None:
        if config is not None or settings or training is not None:
            given = [*settings, *(["config"] if config is not None else []),
                     *(["training"] if training is not None else [])]  # fmt: skip
            raise TypeError(f"identifier given, so these are not used: {sorted(given)}")
        if featurizer is None:
            featurizer = TransitionFeaturizer(layout, action_dim_of(action_space))
        return SituationTracker(featurizer, identifier, action_space=action_space, dim=dim)
    if platform is not None and preset is None:
        preset = default_preset(platform)
    cfg = _new_config(platform, preset, config, settings)
    return cfg.build_tracker(
        action_space, platform, layout=layout, featurizer=featurizer, dim=dim,
        training=True if training is None else bool(training), preset=preset,
    )  # fmt: skip


def _new_config(
    platform: Platform | None, preset: str | None, config: Any, settings: dict[str, Any]
) -> IdentifierConfig:
    """A new identifier's config: ``config`` or the preset's, with ``settings`` changed
    (a ``kind=`` other than the preset's starts from that kind's defaults)."""
    if config is None:
        if platform is None:
            if preset not in (None, "paper"):
                raise ValueError(f"preset={preset!r} needs an env with a platform descriptor")
            config = as_config(None)
        else:
            config = preset_config(platform, preset)
    return as_config(config, **settings)


def _library_tracker(
    action_space: gym.Space,
    layout: StateLayout | None,
    platform: Platform | None,
    featurizer: Featurizer | None,
    preset: str | None,
    dim: int | None,
    library: str | Path,
    training: bool | None,
) -> SituationTracker:
    """A tracker on a saved library, with the featurizer its vectors were built with."""
    identifier = load_identifier(
        library,
        training=bool(training),
        platform=getattr(platform, "name", None),
        state_layout=None if platform is None else list(platform.state_layout.names),
    )
    saved = identifier.metadata.get("preset")
    if preset is None and platform is not None:
        known = saved in identifier_presets(platform)
        preset = saved if known else default_preset(platform)
    if featurizer is None:
        if platform is not None:
            featurizer = preset_config(platform, preset).featurizer(
                platform, action_dim_of(action_space)
            )
        else:
            featurizer = TransitionFeaturizer(layout, action_dim_of(action_space))
    if getattr(featurizer, "dim", identifier.dim) != identifier.dim:
        raise ValueError(
            f"{library} holds an identifier for {identifier.dim}-D vectors, this env builds "
            f"{featurizer.dim}-D ones with preset={preset!r}: saved with another preset?"
        )
    return SituationTracker(featurizer, identifier, action_space=action_space, dim=dim)


def identifier_defaults(
    env: gym.Env | str | Platform, preset: str | None = None
) -> IdentifierConfig:
    """The identifier config of an env's (or registered env ID's) platform preset, with its
    named state entries resolved to the columns of the platform's featurizer
    (:meth:`IdentifierConfig.resolve <sa_agents.situation.config.IdentifierConfig.resolve>`):
    ``preset="filter"`` (dynamics models and a filter over them), ``"paper"`` (the paper's),
    ``"dynamics"`` (segment on the entries the hidden condition acts on); None: the
    platform's default (``"filter"`` where it has one). ``.replace(**changes)`` gives a
    variant; ``.featurizer(platform)`` the featurizer its columns index. ``TypeError`` for an
    env without a descriptor."""
    import sa_envs

    platform = sa_envs.platform_for(env)
    cfg = preset_config(platform, preset)
    return cfg.resolve(cfg.featurizer(platform))


def make_situation_env(
    env_id: str,
    library: str | Path | None = None,
    training: bool | None = None,
    env_kwargs: dict | None = None,
    preset: str | None = None,
    **identifier_kwargs: Any,
) -> SituationObservationWrapper:
    """``gym.make(env_id)`` wrapped with a situation identifier, in one line.

    With ``library`` (a file saved by an identifier's ``save``) the saved identifier is
    loaded, frozen unless ``training=True`` (test phase). Without it a new identifier is built
    with the platform's ``preset`` settings (:func:`identifier_defaults`), overridden by
    ``identifier_kwargs``. The result re-creates itself from ``env.spec``.
    """
    import sa_envs  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **(env_kwargs or {}))
    return SituationObservationWrapper(
        env, preset=preset, library=library, training=training, **identifier_kwargs
    )
