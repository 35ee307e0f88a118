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

StateFn = Callable[[Any, dict], np.ndarray]
Featurizer = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

#: The paper's identification settings per platform (Tables of hyperparameters).
PAPER_DEFAULTS: dict[str, dict[str, Any]] = {
    "sa_envs/UGV": {"hazard_lambda": 60.0, "tau": 80.0, "min_support": 60},
    "sa_envs/QuadX": {"hazard_lambda": 60.0, "tau": 200.0, "min_support": 40},
}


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
    """

    def __init__(
        self,
        env: gym.Env,
        identifier: SituationIdentifier | None = None,
        featurizer: Featurizer | None = None,
        state_fn: StateFn | None = None,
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


def paper_defaults(env_id: str) -> dict[str, Any]:
    """The paper's (hazard, tau, support) for an ``sa_envs`` ID; {} for other envs."""
    for prefix, cfg in PAPER_DEFAULTS.items():
        if env_id.startswith(prefix):
            return dict(cfg)
    return {}


#: Beyond the paper, per platform: segment and identify on the dynamics of the state entries
#: the hidden condition acts on (``DYNAMICS_TARGETS``), regressed on all of ``f(s_prev)`` and
#: ``a``; the library holds Gaussians of the residuals of the pooled dynamics. Chosen on
#: streams of env seeds 9000-9500 (``examples/identify_envs.py``), never on the evaluation
#: seeds. A wind is a force, so the quadrotor's velocities; the ground robot's surface acts
#: through slip, so its forward speed and yaw rate.
DYNAMICS_TARGETS: dict[str, tuple[str, ...]] = {
    "sa_envs/UGV": ("vx", "wz"),
    "sa_envs/QuadX": ("vx", "vy", "vz"),
}
DYNAMICS_SETTINGS: dict[str, dict[str, Any]] = {
    "sa_envs/UGV": {"hazard_lambda": 60.0, "tau": 2.0, "min_support": 30},
    "sa_envs/QuadX": {"hazard_lambda": 30.0, "tau": 2.0, "min_support": 15},
}
_DYNAMICS_COMMON: dict[str, Any] = {
    "detector": "conditional",
    "library_model": "residual",
    "refine": True,
    "library_floor": 1.0,
    "warmup": 300,
    "symbol": "mean",
}


def dynamics_defaults(env_id: str, featurizer: TransitionFeaturizer | None = None) -> dict:
    """Identifier settings that segment on the dynamics (see ``DYNAMICS_TARGETS``) for an
    ``sa_envs`` ID; the paper's settings for other envs. ``featurizer``: the env's (default:
    the platform's state layout with its action size)."""
    for prefix, targets in DYNAMICS_TARGETS.items():
        if not env_id.startswith(prefix):
            continue
        if featurizer is None:
            from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT

            quad = prefix.endswith("QuadX")
            layout = QUADX_STATE_LAYOUT if quad else GROUND_STATE_LAYOUT
            featurizer = TransitionFeaturizer(layout, 4 if quad else 2)
        ni = featurizer.input_dim
        outputs = [ni + featurizer.state_feature_names.index(n) for n in targets]
        return {
            **_DYNAMICS_COMMON,
            **DYNAMICS_SETTINGS[prefix],
            "select": list(range(ni)) + outputs,
            "n_inputs": ni,
        }
    return paper_defaults(env_id)


def identifier_defaults(env_id: str, preset: str = "paper") -> dict:
    """``SituationIdentifier`` settings for an env: ``preset="paper"`` (the paper's) or
    ``"dynamics"`` (:func:`dynamics_defaults`)."""
    if preset == "paper":
        return paper_defaults(env_id)
    if preset == "dynamics":
        return dynamics_defaults(env_id)
    raise ValueError(f"unknown preset {preset!r}; choose 'paper' or 'dynamics'")


def make_situation_env(
    env_id: str,
    library: str | Path | None = None,
    training: bool | None = None,
    env_kwargs: dict | None = None,
    **identifier_kwargs: Any,
) -> SituationObservationWrapper:
    """``gym.make(env_id)`` wrapped with a situation identifier, in one line.

    With ``library`` (a file saved by ``SituationIdentifier.save``) the saved identifier is
    loaded, frozen unless ``training=True`` (test phase). Without it a new identifier is built
    with the paper's defaults for the platform, overridden by ``identifier_kwargs``.
    """
    import sa_envs  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **(env_kwargs or {}))
    if library is not None:
        if identifier_kwargs:
            raise TypeError("identifier settings come from the saved library; drop the kwargs")
        ident = SituationIdentifier.load(library, training=bool(training))
        return SituationObservationWrapper(env, identifier=ident)
    cfg = paper_defaults(env_id)
    cfg.update(identifier_kwargs)
    if training is not None:
        cfg["training"] = training
    return SituationObservationWrapper(env, **cfg)
