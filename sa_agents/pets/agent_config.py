"""What rebuilds an SA-PETS agent: its settings (:class:`AgentConfig`, saved with it)."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym

from sa_agents.pets.cost_config import CostConfig
from sa_agents.pets.model import ModelSpec
from sa_agents.pets.mppi import MPPIConfig
from sa_agents.situation.config import IdentifierConfig
from sa_envs.core.platform import platform_of


def default_spec(env: gym.Env) -> ModelSpec:
    """The paper's SA model for the env's platform (its descriptor's ``models["sa"]``)."""
    return ModelSpec.preset(platform_of(env).model("sa"))


@dataclass
class AgentConfig:
    """Everything needed to rebuild an agent (saved with it).

    ``planner`` may be a preset name ("paper", "cpu"), resolved for the env's platform.
    ``identifier``: an :class:`~sa_agents.situation.config.IdentifierConfig` (or plain
    settings with an optional ``"kind"``; default: the platform's default preset,
    :func:`~sa_agents.wrappers.identifier_defaults`). ``cost``: the task cost's settings
    (:class:`CostConfig`; a dict of its fields is converted on assignment, ``ValueError``
    for an unknown or bad one).
    ``sample``: draw rollout states from each member's Gaussian (PETS) or use its mean.
    ``val_fraction``: held out for early stopping at every retraining.
    ``relabel``: before every active retraining, recompute the buffer's symbols and
    situation ids under the dynamics identifier's current library
    (:meth:`SAPETSAgent.relabel_buffer`); ``False`` trains on the symbols recorded when
    each transition was taken (the paper's Algorithm 1; with the dynamics filter those
    change meaning as its refits renumber the entries).
    ``final_fit``: when the test phase starts after training, refit the model once on
    everything training collected, under the library as the freeze left it
    (:meth:`SAPETSAgent.start_episode`); ``False``: test the model of the last training
    episode's start, as Algorithm 1 does.
    """

    model: ModelSpec | None = None
    planner: MPPIConfig | str = "cpu"
    identifier: IdentifierConfig | dict | None = None
    cost: CostConfig = field(default_factory=CostConfig)
    sample: bool = True
    val_fraction: float = 0.1
    seed: int = 0
    relabel: bool = True
    final_fit: bool = True

    def __setattr__(self, name: str, value: object) -> None:
        if name == "cost":  # at construction and on assignment: checked once, typed after
            value = CostConfig.coerce(value)
        super().__setattr__(name, value)
