"""The RLlib example's shipping half (no Ray needed): a library trained once, saved, and
loaded frozen by every env creator call gives every runner's env the same ids."""

from __future__ import annotations

import numpy as np

from tests.clients.conftest import load_example

ENV_ID = "sa_envs/ASV-LakeWaves-v0"


def test_every_env_creator_loads_the_same_frozen_library(tmp_path):
    rllib = load_example("rllib_frozen_library")
    path = rllib.train_library(ENV_ID, 400, tmp_path / "library.npz", warmup=32)
    envs = [rllib.env_creator({"env_id": ENV_ID, "library": str(path)}) for _ in range(2)]
    try:
        size = len(envs[0].identifier.library)
        assert size >= 1
        ids = []
        for env in envs:
            assert not env.identifier.training and len(env.identifier.library) == size
            env.reset(seed=3)
            env.action_space.seed(3)
            ids.append(
                [env.step(env.action_space.sample())[-1]["situation"]["id"] for _ in range(120)]
            )
        np.testing.assert_array_equal(ids[0], ids[1])  # one file, one meaning of each id
        assert max(ids[0]) >= 0  # the shipped situations are recognised
        assert len(envs[0].identifier.library) == size  # frozen: nothing was added
    finally:
        for env in envs:
            env.close()
