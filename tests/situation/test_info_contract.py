"""``info`` keeps one type per key on every step, so Gymnasium's vector envs can batch it.

Gymnasium builds each info key's batch array from the first sub-env's value: before the fix,
``info["situation"]["changepoint_at"]`` and ``["created"]`` were ``None`` on most steps and
an int on others, and ``gym.make_vec(..., wrappers=[SituationObservationWrapper])`` raised
``int(None)`` once one sub-env had a changepoint (303-339 steps into 7 of the 9 IDs).

The sweep here runs every registered ID under ``make_vec`` sync (one ID per platform also
async) with a short identifier warm-up (``WARMUP``), so the first changepoints and created
situations come within ``STEPS`` steps (with ``None`` in the info, 7 of the 9 IDs fail it);
``SA_LONG_TESTS=1`` runs every ID in both modes for 2,000 steps with the IDs' own warm-up
(tens of minutes on two cores).
"""

from __future__ import annotations

import os
from functools import partial

import gymnasium as gym
import numpy as np
import pytest

import sa_envs
from sa_agents import SituationObservationWrapper, make_situation_env
from sa_agents.situation.base import SituationStep
from sa_agents.situation_info import NO_INDEX, SCALAR_TYPES, situation_info
from sa_envs.core.contract import info_signature

LONG = os.environ.get("SA_LONG_TESTS") == "1"
STEPS, WARMUP = (2000, None) if LONG else (160, 32)


def _step(**fields) -> SituationStep:
    base = dict(
        id=-1, symbol=np.zeros(2), distance=float("inf"), changepoint=False,
        changepoint_at=None, run_length=0, created=None,
    )  # fmt: skip
    return SituationStep(**{**base, **fields})


def test_situation_info_has_one_type_per_key_whatever_the_step():
    none = situation_info(_step())
    some = situation_info(
        _step(id=np.int64(3), distance=np.float32(1.5), changepoint=np.bool_(True),
              changepoint_at=np.int64(41), run_length=7, created=2, probability=1)
    )  # fmt: skip
    assert none["changepoint_at"] == NO_INDEX == none["created"] == -1
    assert (some["id"], some["changepoint_at"], some["created"]) == (3, 41, 2)
    assert some["distance"] == 1.5 and some["probability"] == 1.0
    for key, kind in SCALAR_TYPES.items():
        assert type(none[key]) is kind and type(some[key]) is kind, key
    assert info_signature(none) == info_signature(some)
    assert none["symbol"].dtype == np.float64 and none["posterior"].shape == (0,)


def test_check_env_names_a_key_that_changes_type():
    env = gym.make("sa_envs/ASV-LakeWaves-v0")
    try:
        inner, real_info = env.unwrapped, env.unwrapped._info
        calls = []

        def flipping(*a, **kw):
            calls.append(1)
            return {**real_info(*a, **kw), "extra": {"at": None if len(calls) < 3 else 5}}

        inner._info = flipping
        with pytest.raises(AssertionError, match=r"step 2: info\['extra.at'\] is int, at reset"):
            sa_envs.check_env(env, steps=5)

        def resizing(*a, **kw):
            calls.append(1)
            return {**real_info(*a, **kw), "v": np.zeros(len(calls) % 2)}

        inner._info = resizing
        calls.clear()
        resized = r"step 1: info\['v'\] is ndarray float64 \(0,\), at reset it was ndarray float64"
        with pytest.raises(AssertionError, match=resized):
            sa_envs.check_env(env, steps=5)
    finally:
        env.close()


def test_a_wrapped_env_keeps_the_contract_past_its_first_changepoints():
    env = make_situation_env("sa_envs/UGV-Terrain-D1-v0", warmup=WARMUP)
    try:
        sa_envs.check_env(env, steps=STEPS)
    finally:
        env.close()


def _sweep(env_id: str, mode: str) -> dict[str, set]:
    wrapper = partial(SituationObservationWrapper, **({"warmup": WARMUP} if WARMUP else {}))
    envs = gym.make_vec(env_id, 2, vectorization_mode=mode, wrappers=[wrapper])
    seen: dict[str, set] = {"changepoint_at": set(), "created": set()}
    try:
        _, infos = envs.reset(seed=0)
        signature = info_signature(infos)
        envs.action_space.seed(0)
        for _ in range(STEPS):
            _, _, _, _, infos = envs.step(envs.action_space.sample())
            assert info_signature(infos) == signature
            for key in seen:
                seen[key].update(infos["situation"][key].tolist())
    finally:
        envs.close()
    return seen


#: one ID per platform runs async too (two cores: the full grid takes minutes)
ASYNC_IDS = (
    sa_envs.ENV_IDS
    if LONG
    else tuple(
        next(i for i in sa_envs.ENV_IDS if i.startswith(f"sa_envs/{p}"))
        for p in ("UGV-T", "QuadX", "ASV")
    )
)
#: the IDs whose first changepoints or situations come within the short sweep
EVENTFUL = {"UGV-Terrain-D1", "UGV-Terrain-D2", "UGV-Terrain-D4", "QuadX", "ASV"}


@pytest.mark.parametrize(
    ("env_id", "mode"),
    [(i, "sync") for i in sa_envs.ENV_IDS] + [(i, "async") for i in ASYNC_IDS],
)
def test_every_id_runs_under_make_vec_with_the_wrapper(env_id, mode):
    seen = _sweep(env_id, mode)
    assert NO_INDEX in seen["changepoint_at"] and NO_INDEX in seen["created"]
    if any(env_id.startswith(f"sa_envs/{name}") for name in EVENTFUL):
        # the ints the None used to be mixed with did occur (the old failure's condition)
        assert max(seen["changepoint_at"] | seen["created"]) >= 0
