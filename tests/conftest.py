"""Fixtures shared by every test folder.

- Every test starts from the same global RNG state (numpy's legacy generator and torch's),
  so a test that draws from them is reproducible alone and in any order.
- ``make_env``: ``gym.make`` whose envs are closed after the test (pybullet clients leak
  otherwise).
"""

from __future__ import annotations

import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    # one BLAS thread per xdist worker (set before numpy loads): N workers on N cores with
    # more threads each were measured 10-30x slower on small batched linear algebra
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

from collections.abc import Callable, Iterator

import gymnasium as gym
import numpy as np
import pytest
import torch

import sa_envs  # noqa: F401  (registers the IDs)

if os.environ.get("PYTEST_XDIST_WORKER"):
    torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _seeded_global_rngs() -> None:
    np.random.seed(0)  # noqa: NPY002  (tests that draw from the legacy global RNG)
    torch.manual_seed(0)


@pytest.fixture
def make_env() -> Iterator[Callable[..., gym.Env]]:
    envs: list[gym.Env] = []

    def _make(env_id: str, **kwargs) -> gym.Env:
        env = gym.make(env_id, **kwargs)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()
