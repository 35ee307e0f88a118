"""Every method ``sa-compare`` can run, behind one controller interface.

A method is built for one env and seed from a :class:`~baselines.compare.presets.Preset`
and then driven by the one episode loop (:func:`sa_agents.rollout.run_episode`):

- ``begin_episode(train) -> dict``: before ``env.reset``; a model-based method retrains its
  model on the replay buffer here when training (the paper's Algorithm 1);
- ``start_episode(train)``: after ``env.reset``;
- ``act(obs, info) -> action``; ``observe(s, a, s2, info)`` after each step;
- ``end_episode()``; ``predict_next(s, a)``: the pose the model expects from a command
  (control inconsistency; ``None`` for model-free methods).

Model-based methods (SA-PETS, PETS and its ablations, PE+LSTM, CaDM, Dubins) are
:class:`~sa_agents.pets.SAPETSAgent` or subclasses planning through the same MPPI: only the
model differs. SB3 methods train by timesteps in SB3's own loop (``fit_timesteps``) and are
evaluated in the harness's loop on an env built the same way as their training env.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np

from baselines.compare.presets import Preset
from sa_agents.pets.agent import AgentConfig, AgentPolicy, SAPETSAgent
from sa_agents.pets.model import ModelSpec
from sa_agents.pets.mppi import preset as mppi_preset
from sa_envs.core.platform import platform_of


class PlanningMethod(AgentPolicy):
    """An :class:`SAPETSAgent` (or subclass) as a harness method: the agent's own episode
    policy (:class:`~sa_agents.pets.agent.AgentPolicy`) and what the harness reports."""

    trains_by = "episodes"

    def __init__(self, agent: SAPETSAgent):
        super().__init__(agent)

    @property
    def env(self) -> gym.Env:
        return self.agent.env

    @property
    def transitions(self) -> int:
        return len(self.agent.buffer)

    @property
    def situations(self) -> int:
        return self.agent.identifier.n_situations


class SB3Method:
    """An SB3 algorithm, with or without the situation wrapper on its observations."""

    trains_by = "timesteps"

    def __init__(
        self, algo: str, situation: bool, env_id: str, seed: int, env_kwargs: dict | None = None
    ):
        self.algo, self.situation, self.env_id, self.seed = algo, situation, env_id, seed
        self.env_kwargs = env_kwargs
        self.model = None
        self.controller = None
        self.env: gym.Env | None = None

    def fit_timesteps(self, timesteps: int, progress: bool = False) -> list[dict]:
        """Train; returns one row per finished training episode (return, length)."""
        from baselines.sb3 import SB3Controller, make_env_fn, train_sb3

        self.model = train_sb3(
            self.algo, self.env_id, self.situation, timesteps, seed=self.seed, progress=progress
        )
        self.controller = SB3Controller(self.model)
        self.env = make_env_fn(self.env_id, self.situation, self.seed + 50_000, None,
                               self.env_kwargs)()  # fmt: skip
        train_venv = self.model.get_env()
        if self.situation:  # test phase: the library learned in training, frozen
            from sa_agents.vec_wrapper import SituationVecEnvWrapper
            from sa_agents.wrappers import SituationObservationWrapper

            src = _find_vec(train_venv, SituationVecEnvWrapper)
            dst = _find(self.env, SituationObservationWrapper)
            dst.identifier = src.identifier
            dst.identifier.set_training(False)
        from stable_baselines3.common.monitor import Monitor

        mon = _find(train_venv.unwrapped.envs[0], Monitor)
        curve = [
            {"return": float(r), "steps": int(n)}
            for r, n in zip(mon.get_episode_rewards(), mon.get_episode_lengths(), strict=True)
        ]
        self.model.get_env().close()  # its physics clients; the identifier lives on above
        return curve

    def begin_episode(self, train: bool) -> dict:
        if train:
            raise RuntimeError("SB3 methods train with fit_timesteps, not episode by episode")
        return {}

    def start_episode(self, train: bool) -> None:
        self.controller.reset()

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.controller.act(obs, info)

    def observe(self, s, a, s2, info) -> None:
        self.controller.observe(s, a, s2, info)

    def end_episode(self) -> None:
        pass

    def predict_next(self, s, a) -> None:
        return None

    @property
    def transitions(self) -> int:
        return int(self.model.num_timesteps) if self.model is not None else 0

    @property
    def situations(self) -> int:
        from sa_agents.wrappers import SituationObservationWrapper

        w = _find(self.env, SituationObservationWrapper) if self.env is not None else None
        return w.identifier.n_situations if w is not None else 0


def _find_vec(venv: Any, cls: type) -> Any:
    """The ``cls`` layer of an SB3 VecEnv wrapper chain (``None`` if there is none)."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    while not isinstance(venv, cls):
        if not isinstance(venv, VecEnvWrapper):
            return None
        venv = venv.venv
    return venv


def _find(env: gym.Env, cls: type) -> Any:
    e = env
    while True:
        if isinstance(e, cls):
            return e
        if not isinstance(e, gym.Wrapper):
            return None
        e = e.env


# ----------------------------------------------------------------------------- registry
def _agent_config(
    env: gym.Env, spec: ModelSpec, preset: Preset, seed: int, identifier: dict | None = None
) -> AgentConfig:
    platform = platform_of(env)
    spec = replace(spec, **preset.model_for(platform.name))
    planner = mppi_preset(preset.planner, platform).with_(**preset.planner_for(platform.name))
    cost = preset.cost_for(platform.name)
    return AgentConfig(model=spec, planner=planner, identifier=identifier, cost=cost, seed=seed)


def _spec_method(role: str, identifier: str | None = "paper") -> Callable[..., PlanningMethod]:
    """A method planning with the platform's ``role`` model (``platform.models``) and the
    ``identifier`` preset (None: the platform's default, the filter on every ``sa_envs``
    platform)."""

    def build(env: gym.Env, env_id: str, seed: int, preset: Preset) -> PlanningMethod:
        from sa_agents.wrappers import identifier_defaults

        spec = ModelSpec.preset(platform_of(env).model(role))
        ident = identifier_defaults(env, identifier)
        return PlanningMethod(SAPETSAgent(env, _agent_config(env, spec, preset, seed, ident)))

    return build


def _oracle_method(env: gym.Env, env_id: str, seed: int, preset: Preset) -> PlanningMethod:
    """SA-PETS with the oracle identifier: the filter preset's entries fitted on the
    true labels (``info["latent"]``) of the preset's prediction training stream of this seed
    (``preset.predict_train_steps`` exploratory transitions from env seeds ``1000 seed + 1``:
    in ``sa-compare predict``, the very stream the model then trains on), frozen throughout.
    The ceiling of the symbol beside the unsupervised SA-PETS."""
    from baselines.compare.streams import stream_oracle
    from sa_agents.wrappers import identifier_defaults

    spec = ModelSpec.preset(platform_of(env).model("sa"))
    ident = stream_oracle(env_id, preset.predict_train_steps, 1000 * seed + 1, preset)
    cfg = _agent_config(env, spec, preset, seed, identifier_defaults(env, "filter"))
    return PlanningMethod(SAPETSAgent(env, cfg, identifier=ident))


def _true_condition(env: gym.Env, env_id: str, seed: int, preset: Preset) -> PlanningMethod:
    """SA-PETS whose symbol is a one-hot of the true condition (privileged,
    :mod:`baselines.true_condition`)."""
    from baselines.true_condition import TrueConditionAgent
    from sa_agents.wrappers import identifier_defaults

    spec = ModelSpec.preset(platform_of(env).model("sa"))
    cfg = _agent_config(env, spec, preset, seed, identifier_defaults(env, "paper"))
    return PlanningMethod(TrueConditionAgent(env, cfg))


class SimMPCMethod(PlanningMethod):
    """Sim-MPC as a harness method: nothing to train (``trains_by = "nothing"``)."""

    trains_by = "nothing"


def _sim_mpc(blind: bool) -> Callable[..., PlanningMethod]:
    def build(env: gym.Env, env_id: str, seed: int, preset: Preset) -> PlanningMethod:
        from baselines.sim_mpc import SimMPCAgent, settings_for

        name = platform_of(env).name
        settings = settings_for(name, preset.sim_mpc_for(name))
        agent = SimMPCAgent(env, settings, preset.cost_for(name), blind=blind, seed=seed)
        return SimMPCMethod(agent)

    return build


def _dubins(env: gym.Env, env_id: str, seed: int, preset: Preset) -> PlanningMethod:
    from baselines.dubins import DubinsAgent

    cfg = _agent_config(env, ModelSpec.ground_pets(), preset, seed)
    return PlanningMethod(DubinsAgent(env, cfg))


def _pid(env: gym.Env, env_id: str, seed: int, preset: Preset) -> Any:
    from baselines.pid import PIDMethod

    return PIDMethod(env)


def _context(kind: str) -> Callable[..., PlanningMethod]:
    def build(env: gym.Env, env_id: str, seed: int, preset: Preset) -> PlanningMethod:
        from baselines.cadm import make_cadm_agent
        from baselines.pe_lstm import make_pe_lstm_agent

        make = {"lstm": make_pe_lstm_agent, "cadm": make_cadm_agent}
        platform = platform_of(env)
        planner = mppi_preset(preset.planner, platform).with_(**preset.planner_for(platform.name))
        kw = {**preset.model_for(platform.name), **preset.context_model}  # same network sizes
        method = PlanningMethod(make[kind](env, seed=seed, planner=planner, **kw))
        method.agent.config.cost = preset.cost_for(platform.name)
        return method

    return build


def _sb3(algo: str, situation: bool) -> Callable[..., SB3Method]:
    def build(env: gym.Env, env_id: str, seed: int, preset: Preset) -> SB3Method:
        env.close()  # SB3 builds its own vectorized training env and an eval env
        return SB3Method(algo, situation, env_id, seed)

    return build


#: The method families (``MethodInfo.family``); "privileged" methods read the env's truth.
FAMILIES = ("model-based", "model-free", "privileged")

#: The experiments a method of each family serves, unless it names its own: ``predict``
#: scores learned dynamics models, so model-free and privileged methods have nothing to score.
FAMILY_EXPERIMENTS: dict[str, frozenset[str]] = {
    "model-based": frozenset({"navigate", "curves", "quadx", "predict"}),
    "model-free": frozenset({"navigate", "curves", "quadx"}),
    "privileged": frozenset({"navigate", "curves", "quadx"}),
}


@dataclass(frozen=True)
class MethodInfo:
    """A registered method: how to build it, what it is, and what it serves.

    ``experiments``: the ``sa-compare`` experiments it can run (default: its family's,
    :data:`FAMILY_EXPERIMENTS`); ``platforms``: the platform names
    (``Platform.name``) it can drive, ``None`` for any. ``sa-compare`` refuses any other
    combination before a job starts (:meth:`refusal`)."""

    name: str
    build: Callable[[gym.Env, str, int, Preset], Any]
    family: str
    description: str
    experiments: frozenset[str] | None = None
    platforms: frozenset[str] | None = None

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"{self.name}: family must be one of {FAMILIES}, got {self.family!r}")
        if self.experiments is None:
            object.__setattr__(self, "experiments", FAMILY_EXPERIMENTS[self.family])

    def refusal(self, experiment: str, platform: str) -> str | None:
        """Why this method cannot run ``experiment`` on a ``platform`` env (``None``: it can)."""
        if experiment not in self.experiments:
            return (f"{self.name} ({self.family}) does not serve {experiment}; it serves "
                    f"{', '.join(sorted(self.experiments))}")  # fmt: skip
        if self.platforms is not None and platform not in self.platforms:
            return (f"{self.name} drives {', '.join(sorted(self.platforms))} envs only, "
                    f"not a {platform} env")  # fmt: skip
        return None


METHODS: dict[str, MethodInfo] = {
    m.name: m
    for m in (
        MethodInfo("SA-PETS", _spec_method("sa", None), "model-based",
                   "ensemble + situation symbol from the platform's default identifier (the "
                   "filter: dynamics models + sticky HMM filter, posterior-weighted one-hot "
                   "symbol), MPPI (this package)"),
        MethodInfo("SA-PETS-paper", _spec_method("sa", "paper"), "model-based",
                   "SA-PETS with the paper's identifier (joint BOCD, log-MGF symbol; "
                   "'SA-PETS' in tables made before the filter became the default)"),
        MethodInfo("SA-PETS-dyn", _spec_method("sa", "dynamics"), "model-based",
                   "SA-PETS with the identifier segmenting on the dynamics "
                   "(identifier_defaults(env, 'dynamics'))"),
        MethodInfo("SA-PETS-oracle", _oracle_method, "model-based",
                   "SA-PETS with the oracle identifier: the filter's entries fitted on the "
                   "true labels (info['latent']) of the training stream, the same filter"),
        MethodInfo("SA-PETS-true", _true_condition, "privileged",
                   "SA-PETS whose symbol is a one-hot of the true condition (info['latent']): "
                   "the model-level ceiling of identification"),
        MethodInfo("Sim-MPC", _sim_mpc(False), "privileged",
                   "the same MPPI and cost planning through the env's own physics, hidden "
                   "condition included: the ceiling of a perfect model"),
        MethodInfo("Sim-MPC-blind", _sim_mpc(True), "privileged",
                   "Sim-MPC with the hidden condition replaced by a nominal one (ground robot: "
                   "the map's most common surface; quadrotor: calm air; boat: a calm lake)"),
        MethodInfo("PETS", _spec_method("pets"), "model-based",
                   "same ensemble without the symbol (PE-RPY inputs on the ground robot)"),
        MethodInfo("PE-Y", _spec_method("pe_y"), "model-based",
                   "heading + commands"),
        MethodInfo("PE-RPY-VW", _spec_method("pe_rpy_vw"),
                   "model-based", "orientation + linear velocities + commands"),
        MethodInfo("Full", _spec_method("full"), "model-based",
                   "position, orientation, velocities + commands"),
        MethodInfo("PE+LSTM", _context("lstm"), "model-based",
                   "LSTM over the last 50 transitions feeding the ensemble"),
        MethodInfo("CaDM", _context("cadm"), "model-based",
                   "context encoder (K=10) + forward/backward models (Lee et al. 2020)"),
        MethodInfo("Dubins", _dubins, "model-based", "unicycle kinematics, nothing learned",
                   platforms=frozenset({"ugv", "asv"})),
        MethodInfo("PID", _pid, "model-free",
                   "cascaded position -> attitude -> body-rate controller, nothing learned "
                   "(quadrotor gates task)", experiments=frozenset({"quadx"}),
                   platforms=frozenset({"quadx"})),
        *(
            MethodInfo(f"{algo}{'+SA' if sa else ''}", _sb3(algo, sa), "model-free",
                       f"SB3 {algo}" + (" on observations + situation symbol" if sa else ""))
            for algo in ("PPO", "SAC", "TD3")
            for sa in (False, True)
        ),
    )
}  # fmt: skip


#: ``SA-PETS:<preset>``: SA-PETS on any identifier preset of the env's platform
#: (``sa_agents.situation.presets``), e.g. a kind a user registered (docs/identifiers.md).
PRESET_METHOD = "SA-PETS:"


def method_info(name: str) -> MethodInfo:
    """The registry entry of ``name`` (``SA-PETS:<preset>`` made on the fly); ``ValueError``
    for an unknown method."""
    if name in METHODS:
        return METHODS[name]
    if name.startswith(PRESET_METHOD) and len(name) > len(PRESET_METHOD):
        preset_name = name[len(PRESET_METHOD) :]
        return MethodInfo(name, _spec_method("sa", preset_name), "model-based",
                          f"SA-PETS with the identifier preset {preset_name!r}")  # fmt: skip
    raise ValueError(
        f"unknown method {name!r}; choose from {', '.join(METHODS)} or {PRESET_METHOD}<preset>"
    )


def identifier_preset_of(name: str) -> str | None:
    """The identifier preset a ``SA-PETS:<preset>`` method names (None for other methods)."""
    return name[len(PRESET_METHOD) :] if name.startswith(PRESET_METHOD) else None


def build_method(name: str, env: gym.Env, env_id: str, seed: int, preset: Preset) -> Any:
    """Build method ``name`` for ``env``; ``ValueError`` for an unknown or unfit method."""
    return method_info(name).build(env, env_id, seed, preset)
