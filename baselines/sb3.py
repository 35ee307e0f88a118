"""Stable-Baselines3 PPO, SAC and TD3 on any ``sa_envs`` env, with or without the situation symbol.

Model-free baselines for the comparison harness: the same algorithm is trained once on the
plain observation and once on observation + situation symbol
(:class:`~sa_agents.wrappers.SituationObservationWrapper`, paper identification settings for
the platform), so any difference is the symbol's.

- Envs are vectorized with SB3's own VecEnvs (``DummyVecEnv`` by default, ``SubprocVecEnv``
  with ``vec="subproc"``); SB3 rejects gymnasium's ``VectorEnv``. Sub-env ``i`` is seeded
  ``seed + i`` (env reset and action space), and the algorithm gets ``seed`` too, so two runs
  with the same arguments give the same policy on one machine.
- With ``situation=True`` the training VecEnv is wrapped by
  :class:`~sa_agents.vec_wrapper.SituationVecEnvWrapper`: one identifier in the main process,
  one run state per sub-env, one library, so a situation id (and its symbol) means the same
  in every sub-env. :func:`save_situation_library` saves it so a test env can be built with
  it frozen (``make_env_fn(..., library=path)``, a single env with
  :class:`~sa_agents.wrappers.SituationObservationWrapper`).
- Save / load: SB3's own ``.zip`` (``model.save(path)``; :func:`load_sb3` or
  ``ALGOS[algo].load(path)``). The zip holds the policy and the optimizer, not the env and not
  the situation library; save that separately with :func:`save_situation_library`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper

from sa_agents.vec_wrapper import SituationVecEnvWrapper

ALGOS: dict[str, type[BaseAlgorithm]] = {"PPO": PPO, "SAC": SAC, "TD3": TD3}
VEC_KINDS = ("dummy", "subproc")


def _algo_class(algo: str) -> tuple[str, type[BaseAlgorithm]]:
    key = str(algo).upper()
    if key not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {sorted(ALGOS)}")
    return key, ALGOS[key]


def make_env_fn(
    env_id: str,
    situation: bool,
    seed: int,
    identifier_kwargs: dict | None = None,
    env_kwargs: dict | None = None,
    library: str | Path | None = None,
    training: bool | None = None,
) -> Callable[[], gym.Env]:
    """A picklable thunk building one ``Monitor``-wrapped env (for SB3 VecEnvs and the harness).

    ``situation=True`` wraps the env in ``SituationObservationWrapper`` through
    ``make_situation_env``: paper defaults for the platform overridden by
    ``identifier_kwargs``, or the saved ``library`` (frozen unless ``training=True``). That
    env has its own identifier: for a test env; train with :func:`make_vec_env`, whose
    sub-envs share one library.
    The thunk seeds the action space with ``seed`` and makes the first ``reset()`` without a
    seed use ``seed``, so the harness's own episode loop is reproducible too.
    """
    if not situation and (identifier_kwargs or library is not None):
        raise ValueError("identifier_kwargs / library only apply with situation=True")
    seed = int(seed)

    def _thunk() -> gym.Env:
        import sa_envs  # noqa: F401  (registers the IDs, also inside subprocesses)

        if situation:
            from sa_agents.wrappers import make_situation_env

            env: gym.Env = make_situation_env(
                env_id,
                library=library,
                training=training,
                env_kwargs=env_kwargs,
                **(identifier_kwargs or {}),
            )
        else:
            env = gym.make(env_id, **(env_kwargs or {}))
        env = _SeedFirstReset(Monitor(env), seed)
        env.action_space.seed(seed)
        return env

    return _thunk


class _SeedFirstReset(gym.Wrapper):
    """Use ``seed`` on the first ``reset()`` that passes none (later resets continue the RNG)."""

    def __init__(self, env: gym.Env, seed: int):
        super().__init__(env)
        self._pending_seed: int | None = seed

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None:
            seed = self._pending_seed
        self._pending_seed = None
        return self.env.reset(seed=seed, options=options)


def make_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int = 0,
    situation: bool = False,
    vec: str = "dummy",
    identifier_kwargs: dict | None = None,
    env_kwargs: dict | None = None,
) -> VecEnv:
    """``n_envs`` copies of the env in an SB3 VecEnv, sub-env ``i`` seeded ``seed + i``;
    with ``situation=True`` wrapped by one :class:`SituationVecEnvWrapper` (platform paper
    settings overridden by ``identifier_kwargs``; one library for all sub-envs)."""
    if int(n_envs) < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if vec not in VEC_KINDS:
        raise ValueError(f"vec must be one of {VEC_KINDS}, got {vec!r}")
    if not situation and identifier_kwargs:
        raise ValueError("identifier_kwargs only apply with situation=True")
    fns = [make_env_fn(env_id, False, seed + i, None, env_kwargs) for i in range(int(n_envs))]
    venv: VecEnv = DummyVecEnv(fns) if vec == "dummy" else SubprocVecEnv(fns)
    venv.seed(seed)  # SB3 passes seed + i to sub-env i at the next reset
    if situation:
        venv = SituationVecEnvWrapper(venv, env_id=env_id, **(identifier_kwargs or {}))
    return venv


def _largest_divisor_at_most(n: int, cap: int) -> int:
    for d in range(min(n, cap), 0, -1):
        if n % d == 0:
            return d
    return 1


def default_algo_kwargs(algo: str, timesteps: int, n_envs: int, action_dim: int) -> dict:
    """Small-budget defaults: a budget of a few hundred steps must still run and learn.

    PPO: rollout length cut to the budget (SB3 always collects a full rollout first),
    minibatch a divisor of it. SAC/TD3: ``learning_starts`` at most a quarter of the budget,
    a replay buffer no bigger than needed. TD3: Gaussian exploration noise sigma 0.1 (in SB3's
    [-1, 1] scaled action space).
    """
    key, _ = _algo_class(algo)
    if key == "PPO":
        n_steps = int(np.clip(timesteps // n_envs, 16, 2048))
        rollout = n_steps * n_envs
        return {
            "n_steps": n_steps,
            "batch_size": _largest_divisor_at_most(rollout, 64),
            "n_epochs": 10,
        }
    kw: dict[str, Any] = {
        "learning_starts": int(min(100, timesteps // 4)),
        "buffer_size": int(min(1_000_000, max(timesteps, 1_000))),
        "batch_size": 256,
    }
    if key == "TD3":
        kw["action_noise"] = NormalActionNoise(
            mean=np.zeros(action_dim), sigma=0.1 * np.ones(action_dim)
        )
    return kw


class _TqdmCallback(BaseCallback):
    """Progress bar on tqdm (SB3's own ``progress_bar`` also needs ``rich``)."""

    def __init__(self, total: int):
        super().__init__()
        self.total = total
        self.bar: Any = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.bar = tqdm(total=self.total, unit="step")

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def train_sb3(
    algo: str,
    env_id: str,
    situation: bool,
    timesteps: int,
    seed: int = 0,
    n_envs: int = 1,
    vec: str = "dummy",
    algo_kwargs: dict | None = None,
    progress: bool = False,
    device: str = "cpu",
    identifier_kwargs: dict | None = None,
    env_kwargs: dict | None = None,
) -> BaseAlgorithm:
    """Train ``algo`` ("PPO", "SAC", "TD3") for ``timesteps`` env steps and return the model.

    ``algo_kwargs`` override :func:`default_algo_kwargs`. The training VecEnv stays attached
    (``model.get_env()``: close it when done; with ``situation=True`` it holds the grown
    library, see :func:`save_situation_library`). One torch thread: the baselines run many
    small MLPs side by side on few cores, where threads only contend.
    """
    key, cls = _algo_class(algo)
    if isinstance(timesteps, bool) or not isinstance(timesteps, (int, np.integer)):
        raise ValueError(f"timesteps must be a positive integer, got {timesteps!r}")
    if timesteps < 1:
        raise ValueError(f"timesteps must be a positive integer, got {timesteps}")
    torch.set_num_threads(1)
    venv = make_vec_env(
        env_id,
        n_envs,
        seed,
        situation,
        vec,
        identifier_kwargs=identifier_kwargs,
        env_kwargs=env_kwargs,
    )
    if not isinstance(venv.action_space, gym.spaces.Box) and key != "PPO":
        venv.close()
        raise ValueError(f"{key} needs a continuous (Box) action space, got {venv.action_space}")
    action_dim = int(np.prod(venv.action_space.shape))
    kwargs = default_algo_kwargs(key, int(timesteps), int(n_envs), action_dim)
    kwargs.update(algo_kwargs or {})
    model = cls("MlpPolicy", venv, seed=seed, device=device, verbose=0, **kwargs)
    callback = _TqdmCallback(int(timesteps)) if progress else None
    model.learn(total_timesteps=int(timesteps), callback=callback)
    return model


def load_sb3(path: str | Path, algo: str, device: str = "cpu") -> BaseAlgorithm:
    """Load a model saved with ``model.save(path)`` (SB3 ``.zip``)."""
    _, cls = _algo_class(algo)
    return cls.load(str(path), device=device)


def save_situation_library(
    model_or_env: BaseAlgorithm | VecEnv, path: str | Path, index: int = 0
) -> Path:
    """Save the training env's situation library so test envs can load it frozen.

    The harness must test a ``situation=True`` policy with the library it was trained with
    (``make_env_fn(..., situation=True, library=path)``): a fresh library gives other ids.
    A :class:`SituationVecEnvWrapper` has one library; for a VecEnv of individually wrapped
    sub-envs, sub-env ``index``'s is saved.
    """
    venv = model_or_env.get_env() if isinstance(model_or_env, BaseAlgorithm) else model_or_env
    if venv is None:
        raise ValueError("the model has no env attached (loaded models do not keep one)")
    layer = venv
    while isinstance(layer, VecEnvWrapper):
        if isinstance(layer, SituationVecEnvWrapper):
            return layer.identifier.save(path)
        layer = layer.venv
    try:
        (ident,) = venv.get_attr("identifier", indices=[index])
    except AttributeError:
        raise ValueError("the env has no SituationObservationWrapper (situation=False?)") from None
    return ident.save(path)


class SB3Controller:
    """Drive an SB3 policy in the harness's episode loop (same interface as the other baselines).

    Model-free: it never predicts poses, so ``predict_next`` returns ``None`` and
    ``observe`` does nothing; the harness skips control inconsistency for it.
    """

    def __init__(self, model: BaseAlgorithm, deterministic: bool = True):
        self.model = model
        self.deterministic = bool(deterministic)
        self.action_space = model.action_space

    def reset(self) -> None:
        """Nothing to reset: the MLP policies are stateless."""

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        """The policy's action for one (unbatched) observation, inside the action space."""
        obs = np.asarray(obs, dtype=np.float32)
        expected = self.model.observation_space.shape
        if obs.shape != expected:
            raise ValueError(
                f"observation has shape {obs.shape}, the policy was trained on {expected} "
                "(build the env with the same make_env_fn(..., situation=...))"
            )
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.asarray(action)

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        """No-op: the policy is not adapted during evaluation."""

    def predict_next(self, s: np.ndarray, a: np.ndarray) -> None:
        """Model-free: no pose prediction."""
        return None
