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

from sa_agents.situation import SituationIdentifier, TransitionFeaturizer
from sa_agents.situation.factory import load_identifier
from sa_agents.situation.regressor_features import REGRESSORS_KEY, featurizer_for
from sa_agents.situation.tracker import Featurizer, SituationTracker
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
        identifier: a :class:`SituationIdentifier`; default: a new one sized for the featurizer,
            built with the platform's ``preset`` and ``identifier_kwargs``.
        featurizer: ``(s_prev, a, s) -> x``; default: :class:`TransitionFeaturizer` on
            ``env.unwrapped.state_layout``. A plain function needs ``dim=`` or gets its
            identifier at the first step, sized from the first vector.
        state_fn: ``(obs, info) -> state``; default: ``info["state"]``.
        preset: the platform's identifier preset (``env.unwrapped.platform``) a new
            identifier starts from; default: the platform's ``default_identifier``
            (``"filter"`` on every ``sa_envs`` platform; ``"paper"`` for the paper's);
            ``identifier_kwargs`` override single settings.
        dim: the situation vector length, for a featurizer without a ``.dim``.
        library: a file saved by ``SituationIdentifier.save``: its identifier is loaded,
            frozen unless ``training=True`` (test phase).
        training: without ``library``, the new identifier's mode (default: training).

    The constructor arguments are recorded (``gymnasium.utils.RecordConstructorArgs``), so
    ``env.spec``, ``env.spec.make()`` and ``gym.make(env.spec)`` re-create the wrapped env;
    an ``identifier`` object is recorded as a copy of its state at construction.
    """

    def __init__(
        self,
        env: gym.Env,
        identifier: SituationIdentifier | None = None,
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
    def identifier(self) -> SituationIdentifier | None:
        """The tracker's identifier (``None`` until the first step for a featurizer of unknown
        size); assign a loaded one of the same sizes to use its library."""
        return self.tracker.identifier

    @identifier.setter
    def identifier(self, identifier: SituationIdentifier) -> None:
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
        info["situation"] = result.as_info()
        return self._augment(obs, result.symbol), info

    def step(self, action: Any):
        if self.tracker.prev_state is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        result = self.tracker.step(action, self.state_fn(obs, info))
        info = dict(info)
        info["situation"] = result.as_info()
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
    identifier: SituationIdentifier | None = None,
    featurizer: Featurizer | None = None,
    preset: str | None = None,
    dim: int | None = None,
    library: str | Path | None = None,
    training: bool | None = None,
    **identifier_kwargs: Any,
) -> SituationTracker:
    """The :class:`SituationTracker` of an env with this action space, state layout and
    platform (what both situation wrappers build; arguments as theirs).

    Without a featurizer, the one the platform's ``preset`` selects from
    (:func:`~sa_agents.situation.regressor_features.featurizer_for`), or without a platform
    a :class:`TransitionFeaturizer` on ``layout`` (``ValueError`` if there is none).
    Without an identifier or a ``library``, a new one: the platform's ``preset`` settings
    overridden by ``identifier_kwargs`` (for the conditional detector, ``n_inputs``
    defaults to the featurizer's regressors). ``preset=None``: the platform's
    ``default_identifier``; with a ``library``, the preset it was saved with (its
    metadata), so its vectors are built as they were.
    """
    named = preset is not None  # a library without a named preset brings its own
    if preset is None and platform is not None:
        preset = platform.default_identifier
    if isinstance(action_space, gym.spaces.Box):
        action_dim = int(np.prod(action_space.shape))
    elif isinstance(action_space, gym.spaces.Discrete):
        action_dim = 1
    else:
        raise TypeError(f"unsupported action space {action_space}")
    if featurizer is None and layout is None:
        raise ValueError("env.unwrapped has no state_layout: pass featurizer=(s_prev, a, s) -> x")
    own_featurizer = featurizer is None
    if library is not None:
        if identifier is not None or identifier_kwargs:
            raise TypeError("identifier settings come from the saved library; drop the kwargs")
        identifier = load_identifier(
            library,
            training=bool(training),
            platform=getattr(platform, "name", None),
            state_layout=None if platform is None else list(platform.state_layout.names),
        )
        saved = identifier.metadata.get("preset")
        if not named and platform is not None and saved in platform.identifier:
            preset = saved  # the featurizer the library's vectors were built with
    # the platform's settings of the preset: a new identifier's, and the columns the
    # featurizer must build (for a library, those of the preset it was saved with)
    defaults = None
    if platform is not None and (identifier is None or library is not None):
        defaults = identifier_defaults(platform, preset)
    if own_featurizer:
        if defaults is not None:
            featurizer = featurizer_for(platform, defaults, action_dim)
        else:
            featurizer = TransitionFeaturizer(layout, action_dim)
    if library is not None:
        if getattr(featurizer, "dim", identifier.dim) != identifier.dim:
            raise ValueError(
                f"{library} holds an identifier for {identifier.dim}-D vectors, this env builds "
                f"{featurizer.dim}-D ones with preset={preset!r}: saved with another preset?"
            )
    elif identifier is not None:
        if identifier_kwargs or training is not None:
            extra = sorted([*identifier_kwargs, *(["training"] if training is not None else [])])
            raise TypeError(f"identifier given, so these are not used: {extra}")
    else:
        if defaults is not None:  # REGRESSORS_KEY said which featurizer; not a setting
            settings = {k: v for k, v in defaults.items() if k != REGRESSORS_KEY}
            identifier_kwargs = {**settings, **identifier_kwargs}
        elif preset not in (None, "paper"):
            raise ValueError(f"preset={preset!r} needs an env with a platform descriptor")
        if training is not None:
            identifier_kwargs["training"] = training
        if identifier_kwargs.get("detector") == "conditional" or (
            identifier_kwargs.get("kind") == "filter"
        ):
            identifier_kwargs.setdefault("n_inputs", getattr(featurizer, "input_dim", None))
        if platform is not None:  # saved with the library, checked when it is loaded
            identifier_kwargs.setdefault(
                "metadata",
                {
                    "platform": platform.name,
                    "featurizer_dim": getattr(featurizer, "dim", None),
                    "state_layout": list(platform.state_layout.names),
                    "preset": preset,
                },
            )
    return SituationTracker(
        featurizer, identifier, action_space=action_space, dim=dim, **identifier_kwargs
    )


def identifier_defaults(env: gym.Env | str | Platform, preset: str | None = None) -> dict[str, Any]:
    """``SituationIdentifier`` settings for an env (or registered env ID) from its platform
    descriptor (``env.unwrapped.platform.identifier``): ``preset="filter"`` (dynamics models
    and a filter over them), ``"paper"`` (the paper's), ``"dynamics"`` (segment on the
    entries the hidden condition acts on); None: the platform's ``default_identifier``
    (``"filter"`` where it has one). A preset naming
    ``targets`` becomes the identifier's ``select`` / ``n_inputs`` for the platform's
    :class:`TransitionFeaturizer`; one naming ``state_entries`` selects the columns of those
    entries (and every action): the ground robot's paper preset sees the paper's 26-D vector
    although its state also holds motor readings. A preset with ``"inputs": "regressors"``
    regresses its targets on the platform's regressors alone; its settings then carry
    ``"regressors": True``, and :func:`~sa_agents.situation.regressor_features.featurizer_for`
    gives the featurizer they select from. ``TypeError`` for an env without a descriptor."""
    import sa_envs

    platform = sa_envs.platform_for(env)
    cfg = platform.identifier_settings(preset)
    targets = cfg.pop("targets", None)
    entries = cfg.pop("state_entries", None)
    regress = cfg.pop("inputs", "state") == "regressors"
    if targets is not None or entries is not None or regress:
        if regress:
            cfg[REGRESSORS_KEY] = True
        feat = featurizer_for(platform, cfg)
        ni = feat.input_dim
        kept = list(range(feat.state_feature_dim))
        if entries is not None:
            kept = _feature_columns(feat, entries)
        actions = list(range(feat.state_feature_dim, feat.state_feature_dim + feat.action_dim))
        inputs = feat.regressor_columns if regress else kept + actions
        outputs = kept if targets is None else _feature_columns(feat, targets)
        cfg["select"] = inputs + [ni + i for i in outputs]
        if targets is not None or regress:
            cfg["n_inputs"] = len(inputs)
    return cfg


def _feature_columns(feat: TransitionFeaturizer, entries) -> list[int]:
    """Columns of ``f(s)`` that come from the named state entries (an angle gives two)."""
    names = feat.state_feature_names
    cols = [i for n in entries for i, f in enumerate(names) if f in (n, f"sin_{n}", f"cos_{n}")]
    return sorted(cols)


def make_situation_env(
    env_id: str,
    library: str | Path | None = None,
    training: bool | None = None,
    env_kwargs: dict | None = None,
    preset: str | None = None,
    **identifier_kwargs: Any,
) -> SituationObservationWrapper:
    """``gym.make(env_id)`` wrapped with a situation identifier, in one line.

    With ``library`` (a file saved by ``SituationIdentifier.save``) the saved identifier is
    loaded, frozen unless ``training=True`` (test phase). Without it a new identifier is built
    with the platform's ``preset`` settings (:func:`identifier_defaults`), overridden by
    ``identifier_kwargs``. The result re-creates itself from ``env.spec``.
    """
    import sa_envs  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **(env_kwargs or {}))
    return SituationObservationWrapper(
        env, preset=preset, library=library, training=training, **identifier_kwargs
    )
