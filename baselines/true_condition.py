"""SA-PETS-true: SA-PETS whose symbol is the true hidden condition (privileged).

The model-level counterpart of the Sim-MPC ceilings: the same ensemble, planner and cost
as SA-PETS, but its symbol is a one-hot of ``info["latent"]`` instead of the identifier's.
SA-PETS-true minus SA-PETS is what imperfect identification costs; Sim-MPC minus
SA-PETS-true is what the learned model costs (:mod:`baselines.sim_mpc`).

Which latent: when acting, the one in the last ``info`` (the condition of the step just
taken, on the quadrotor and the boat; the surface under the robot, on the ground robot);
for a recorded transition, the ``info["latent"]`` of that transition. Privileged: it reads
the ground truth, which no agent may.
"""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np

from sa_agents.pets.agent import AgentConfig, SAPETSAgent
from sa_agents.pets.buffer import TransitionDataset, read_dataset


def one_hot(latent: int, n: int) -> np.ndarray:
    """The symbol of condition ``latent`` among ``n`` (``ValueError`` outside ``[0, n)``)."""
    if not 0 <= int(latent) < n:
        raise ValueError(f"latent {latent} outside the env's {n} conditions")
    out = np.zeros(n)
    out[int(latent)] = 1.0
    return out


class TrueConditionAgent(SAPETSAgent):
    """:class:`SAPETSAgent` with ``symbol = one_hot(info["latent"])`` (see the module)."""

    def __init__(self, env: gym.Env, config: AgentConfig, **kw):
        conditions = getattr(env.unwrapped, "conditions", None)
        if conditions is None:
            raise ValueError("SA-PETS-true needs an env with unwrapped.conditions (sa_envs)")
        self.n_conditions = len(conditions)
        self._latent = 0
        super().__init__(env, replace(config, relabel=False), **kw)

    def _symbol_dim(self) -> int:
        return self.n_conditions

    @property
    def symbol(self) -> np.ndarray:
        return one_hot(self._latent, self.n_conditions)

    def act(self, state: np.ndarray, info: dict) -> np.ndarray:
        self._latent = int(info["latent"])
        return super().act(state, info)

    def observe(self, s: np.ndarray, a: np.ndarray, s2: np.ndarray, info: dict) -> None:
        latent = int(info["latent"])
        if self._recording:
            sym = one_hot(latent, self.n_conditions)
            self.buffer.add(s, a, s2, sym, latent, latent, self.episode)
        self._latent = latent

    def train_passive(self, dataset, fit: bool = True, **_: object) -> TransitionDataset:
        """Passive mode: the dataset's own ``latents`` become its symbols and ids."""
        ds = read_dataset(dataset) if not isinstance(dataset, TransitionDataset) else dataset
        if (ds.latents < 0).any():
            raise ValueError("SA-PETS-true needs a dataset with every transition's latent")
        sym = np.stack([one_hot(k, self.n_conditions) for k in ds.latents])
        labelled = TransitionDataset.from_arrays({**ds.arrays(), "symbols": sym,
                                                  "situation_ids": ds.latents.copy()})  # fmt: skip
        arrays = dict(labelled.arrays())
        arrays["episodes"] = arrays["episodes"] + self.episode
        self.buffer.extend(TransitionDataset.from_arrays(arrays))
        self.episode = int(self.buffer.episodes.max()) + 1 if len(self.buffer) else self.episode
        if fit:
            self._log_fit(self.episode - 1, "passive", self.train_model(), len(ds))
        return labelled
