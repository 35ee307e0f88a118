"""Append the current situation symbol to any Gymnasium observation.

``SituationObservationWrapper`` builds ``x_t = [f(s_{t-1}); a_{t-1}; f(s_t)]`` from the state
each ``sa_envs`` env reports in ``info["state"]`` (described by ``env.unwrapped.state_layout``),
runs a :class:`~sa_agents.situation.SituationIdentifier` on it, and appends the symbol to the
flat observation. Any agent (SB3, your own) then sees the situation without knowing about it.

The situation library persists across episodes; a reset closes the current run (during
training that run may become a new situation) and starts a fresh one. Until the first step of
an episode, and whenever no situation exists yet, the symbol is all zeros and the id is -1.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sa_agents.situation import SituationIdentifier, TransitionFeaturizer
from sa_envs.core.control import checked_action
from sa_envs.core.platform import Platform, platform_of

StateFn = Callable[[Any, dict], np.ndarray]
Featurizer = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

def _state_from_info(obs: Any, info: dict) -> np.ndarray:
    if "state" not in info:
        raise KeyError(
            "the environment does not report info['state']; pass state_fn=(obs, info) -> state "
            "(and a featurizer if it has no state_layout)"
        )
    return np.asarray(info["state"], dtype=np.float64)


class SituationObservationWrapper(gym.Wrapper):
    """Observation = env observation + situation symbol; ``info["situation"]`` says more.

    Args:
        env: an env with a flat ``Box`` observation space.
        identifier: a :class:`SituationIdentifier`; default: a new one sized for the featurizer,
            built with ``identifier_kwargs``.
        featurizer: ``(s_prev, a, s) -> x``; default: :class:`TransitionFeaturizer` on
            ``env.unwrapped.state_layout``.
        state_fn: ``(obs, info) -> state``; default: ``info["state"]``.
        preset: the platform's identifier preset (``env.unwrapped.platform``) a new
            identifier starts from; ``identifier_kwargs`` override single settings.
    """

    def __init__(
        self,
        env: gym.Env,
        identifier: SituationIdentifier | None = None,
        featurizer: Featurizer | None = None,
        state_fn: StateFn | None = None,
        preset: str = "paper",
        **identifier_kwargs: Any,
    ):
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"needs a flat Box observation space, got {space}")
        act = env.action_space
        if isinstance(act, gym.spaces.Box):
            action_dim = int(np.prod(act.shape))
        elif isinstance(act, gym.spaces.Discrete):
            action_dim = 1
        else:
            raise TypeError(f"unsupported action space {act}")
        if featurizer is None:
            layout = getattr(env.unwrapped, "state_layout", None)
            if layout is None:
                raise ValueError(
                    "env.unwrapped has no state_layout: pass featurizer=(s_prev, a, s) -> x"
                )
            featurizer = TransitionFeaturizer(layout, action_dim)
        self.featurizer = featurizer
        self.state_fn = state_fn or _state_from_info
        if identifier is None:
            if getattr(env.unwrapped, "platform", None) is not None:
                identifier_kwargs = {**identifier_defaults(env, preset), **identifier_kwargs}
            dim = getattr(featurizer, "dim", None)
            if dim is None:
                raise ValueError("pass an identifier, or a featurizer with a .dim attribute")
            if identifier_kwargs.get("detector") == "conditional":
                identifier_kwargs.setdefault("n_inputs", getattr(featurizer, "input_dim", None))
            identifier = SituationIdentifier(int(dim), **identifier_kwargs)
        elif identifier_kwargs:
            raise TypeError(f"identifier given, so these are not used: {sorted(identifier_kwargs)}")
        self.identifier = identifier
        k = identifier.symbol_dim
        low = np.concatenate([space.low, np.full(k, -np.inf)]).astype(np.float32)
        high = np.concatenate([space.high, np.full(k, np.inf)]).astype(np.float32)
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._prev_state: np.ndarray | None = None
        self._no_situation = self.identifier.symbol_of(-1)

    def _augment(self, obs: Any, symbol: np.ndarray) -> np.ndarray:
        flat = np.asarray(obs, dtype=np.float32).ravel()
        return np.concatenate([flat, symbol.astype(np.float32)])

    def _action_vector(self, action: Any) -> np.ndarray:
        """The action as the env applied it (sa_envs clip to the box, see checked_action)."""
        space = self.env.action_space
        if isinstance(space, gym.spaces.Box):
            return checked_action(action, space)
        return np.asarray(action, dtype=np.float64).reshape(-1)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        created = self.identifier.end_run()
        self._prev_state = self.state_fn(obs, info)
        info = dict(info)
        info["situation"] = {
            "id": -1,
            "symbol": self._no_situation.copy(),
            "changepoint": False,
            "changepoint_at": None,
            "run_length": 0,
            "created": created,
        }
        return self._augment(obs, self._no_situation), info

    def step(self, action: Any):
        if self._prev_state is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        state = self.state_fn(obs, info)
        x = self.featurizer(self._prev_state, self._action_vector(action), state)
        result = self.identifier.step(x)
        self._prev_state = state
        info = dict(info)
        info["situation"] = result.as_info()
        return self._augment(obs, result.symbol), reward, terminated, truncated, info


def identifier_defaults(env: gym.Env | str, preset: str = "paper") -> dict[str, Any]:
    """``SituationIdentifier`` settings for an env (or registered env ID) from its platform
    descriptor (``env.unwrapped.platform.identifier``): ``preset="paper"`` (the paper's) or
    ``"dynamics"`` (segment on the entries the hidden condition acts on). A preset naming
    ``targets`` becomes the identifier's ``select`` / ``n_inputs`` for the platform's
    :class:`TransitionFeaturizer`; one naming ``state_entries`` selects the columns of those
    entries (and every action): the ground robot's paper preset sees the paper's 26-D vector
    although its state also holds motor readings. ``TypeError`` for an env without a
    descriptor."""
    platform = _platform(env)
    cfg = platform.identifier_settings(preset)
    targets = cfg.pop("targets", None)
    entries = cfg.pop("state_entries", None)
    if targets is not None or entries is not None:
        feat = TransitionFeaturizer(platform.state_layout, platform.action_dim)
        ni = feat.input_dim
        kept = list(range(feat.state_feature_dim))
        if entries is not None:
            kept = _feature_columns(feat, entries)
        inputs = kept + list(range(feat.state_feature_dim, ni))
        outputs = kept if targets is None else _feature_columns(feat, targets)
        cfg["select"] = inputs + [ni + i for i in outputs]
        if targets is not None:
            cfg["n_inputs"] = len(inputs)
    return cfg


def _feature_columns(feat: TransitionFeaturizer, entries) -> list[int]:
    """Columns of ``f(s)`` that come from the named state entries (an angle gives two)."""
    names = feat.state_feature_names
    cols = [i for n in entries for i, f in enumerate(names) if f in (n, f"sin_{n}", f"cos_{n}")]
    return sorted(cols)


def _platform(env: gym.Env | str) -> Platform:
    if isinstance(env, str):
        import sa_envs

        return sa_envs.platform_for(env)
    return platform_of(env)


def make_situation_env(
    env_id: str,
    library: str | Path | None = None,
    training: bool | None = None,
    env_kwargs: dict | None = None,
    preset: str = "paper",
    **identifier_kwargs: Any,
) -> SituationObservationWrapper:
    """``gym.make(env_id)`` wrapped with a situation identifier, in one line.

    With ``library`` (a file saved by ``SituationIdentifier.save``) the saved identifier is
    loaded, frozen unless ``training=True`` (test phase). Without it a new identifier is built
    with the platform's ``preset`` settings (:func:`identifier_defaults`), overridden by
    ``identifier_kwargs``.
    """
    import sa_envs  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **(env_kwargs or {}))
    if library is not None:
        if identifier_kwargs:
            raise TypeError("identifier settings come from the saved library; drop the kwargs")
        ident = SituationIdentifier.load(library, training=bool(training))
        return SituationObservationWrapper(env, identifier=ident)
    cfg = dict(identifier_kwargs)
    if training is not None:
        cfg["training"] = training
    return SituationObservationWrapper(env, preset=preset, **cfg)
