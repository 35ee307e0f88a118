"""skrl's PPO trains on SituationVectorWrapper through skrl's Gymnasium adapter, and the
policy's input is the observation + symbol the wrapper gives (optional extra ``skrl``)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium.vector import VectorWrapper

pytest.importorskip("skrl")

from tests.clients.conftest import load_example  # noqa: E402

STEPS, ROLLOUTS = 1024, 256
pytestmark = pytest.mark.filterwarnings("ignore:.*np.bool8:DeprecationWarning")  # skrl's


class Recorder(VectorWrapper):
    """What the vector env hands its client: each observation and the symbol in its info."""

    def __init__(self, env):
        super().__init__(env)
        self.obs, self.symbols = [], []

    def _keep(self, obs, infos):
        self.obs.append(np.array(obs))
        self.symbols.append(np.array(infos["situation"]["symbol"]))

    def reset(self, **kwargs):
        obs, infos = self.env.reset(**kwargs)
        self._keep(obs, infos)
        return obs, infos

    def step(self, actions):
        out = self.env.step(actions)
        self._keep(out[0], out[-1])
        return out


def test_skrl_ppo_trains_and_its_policy_sees_the_symbol(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # skrl's experiment folder, if it makes one
    skrl_ppo = load_example("skrl_ppo")
    torch.set_num_threads(1)
    seen: list[torch.Tensor] = []

    class SeeingPolicy(skrl_ppo.Policy):
        def compute(self, inputs, role=""):
            if not torch.is_grad_enabled():  # acting, not updating
                seen.append(inputs["observations"].detach().clone())
            return super().compute(inputs, role)

    envs = Recorder(skrl_ppo.make_env("sa_envs/ASV-LakeWaves-v0", 2, warmup=32))
    try:
        agent = skrl_ppo.train(envs, STEPS, rollouts=ROLLOUTS, policy_cls=SeeingPolicy)
        k = envs.env.trackers[0].symbol_dim
        policy = agent.models["policy"]
        assert policy.net[0].in_features == envs.single_observation_space.shape[0]
        assert policy.net[0].in_features == envs.env.env.single_observation_space.shape[0] + k
        given = np.stack(envs.obs[:STEPS])  # the observation each action was chosen on
        acted = torch.stack(seen).numpy()
        assert acted.shape == given.shape == (STEPS, 2, policy.net[0].in_features)
        np.testing.assert_array_equal(acted, given)
        symbols = np.stack(envs.symbols[:STEPS]).astype(np.float32)
        np.testing.assert_array_equal(acted[..., -k:], symbols)  # the symbol reached it
        assert np.abs(symbols).sum(-1).max() > 0  # situations were identified
    finally:
        envs.close()
