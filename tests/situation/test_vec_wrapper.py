"""SituationVecEnvWrapper: one library across SB3 vector envs, ids that agree across workers."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from sa_agents import SituationObservationWrapper, SituationVecEnvWrapper
from tests.situation.toy_env import HiddenDragEnv

TOY = {"tau": 5.0, "min_support": 25}
STEPS = 450


class EpisodeSeededDrag(HiddenDragEnv):
    """Episode ``e`` is reset with ``offset + e`` whatever seed it is asked for, so copies
    with the same offset are the same stream, under any VecEnv's auto-reset."""

    def __init__(self, offset: int = 0):
        super().__init__(max_steps=100)
        self.offset, self.episodes = offset, 0

    def reset(self, *, seed=None, options=None):
        self.episodes += 1
        return super().reset(seed=self.offset + self.episodes - 1, options=options)


def _actions(n_envs: int, same: bool) -> np.ndarray:
    rng = np.random.default_rng(7)
    a = rng.uniform([-1, -1.5], [1, 1.5], size=(STEPS, 1 if same else n_envs, 2))
    return np.repeat(a, n_envs, axis=1) if same else a


def _vec_stream(vec_cls, offsets, same_actions: bool):
    venv = SituationVecEnvWrapper(
        vec_cls([lambda o=o: EpisodeSeededDrag(o) for o in offsets]), **TOY
    )
    try:
        obs = venv.reset()
        assert obs.shape == (len(offsets), 13)
        ids, symbols, created, terminal = [], [], [], []
        for a in _actions(len(offsets), same_actions):
            obs, _, dones, infos = venv.step(a.astype(np.float32))
            sits = [info["situation"] for info in infos]
            ids.append([s["id"] for s in sits])
            symbols.append([s["symbol"] for s in sits])
            created.append([s["created"] for s in sits])
            for i, done in enumerate(dones):
                if done:
                    terminal.append((infos[i]["terminal_observation"], sits[i]["symbol"], obs[i]))
                    created.append([-1] * len(offsets))  # a run closed at the reset
                    created[-1][i] = venv.reset_infos[i]["situation"]["created"]
        return np.array(ids), np.array(symbols), created, terminal, venv.identifier
    finally:
        venv.close()


def _single_stream():
    env = SituationObservationWrapper(EpisodeSeededDrag(0), **TOY)
    env.reset()
    ids, symbols = [], []
    for a in _actions(1, True):
        _, _, term, trunc, info = env.step(a[0].astype(np.float32))  # as the VecEnv gets
        ids.append(info["situation"]["id"])
        symbols.append(info["situation"]["symbol"])
        if term or trunc:
            env.reset()
    return np.array(ids), np.array(symbols)


@pytest.mark.parametrize("vec_cls", [DummyVecEnv, SubprocVecEnv])
def test_identical_workers_get_identical_ids_and_the_first_is_the_single_env(vec_cls):
    ids, symbols, _, terminal, ident = _vec_stream(vec_cls, [0, 0], same_actions=True)
    ref_ids, ref_symbols = _single_stream()
    assert (ref_ids >= 0).sum() > 100 and len(set(ref_ids[ref_ids >= 0])) >= 2
    np.testing.assert_array_equal(ids[:, 0], ref_ids)  # sub-env 0 = one wrapped env
    np.testing.assert_array_equal(ids[:, 1], ids[:, 0])
    np.testing.assert_array_equal(symbols[:, 0], ref_symbols)
    np.testing.assert_array_equal(symbols[:, 1], symbols[:, 0])
    # episode ends: the last observation carries the last step's symbol, the new one none
    assert len(terminal) == 2 * (STEPS // 100)
    for last_obs, symbol, first_obs in terminal:
        assert last_obs.shape == (13,) and last_obs[-1] == np.float32(symbol[0])
        assert first_obs[-1] == 0.0


@pytest.mark.parametrize("vec_cls", [DummyVecEnv, SubprocVecEnv])
def test_workers_share_one_library(vec_cls):
    ids, symbols, created, _, ident = _vec_stream(vec_cls, [0, 500], same_actions=False)
    known = ids >= 0
    assert known[:, 0].any() and known[:, 1].any()
    for k in np.unique(ids[known]):  # an id means one situation, whichever worker says it
        for w in (0, 1):
            for sym in symbols[ids[:, w] == k, w]:
                np.testing.assert_array_equal(sym, ident.symbol_of(int(k)))
    by_worker = [{c[w] for c in created if c[w] >= 0} for w in (0, 1)]  # -1: none created
    assert by_worker[0] and by_worker[1]  # both grew the one library
    assert set(ids[:, 0]) & by_worker[1]  # worker 0 recognises a situation worker 1 found
    assert max(ids.max(), *by_worker[0], *by_worker[1]) < len(ident.library)  # one library


def test_vec_wrapper_on_a_registered_env_and_its_errors():
    import gymnasium as gym

    import sa_envs  # noqa: F401

    env_id = "sa_envs/ASV-LakeWaves-v0"
    venv = SituationVecEnvWrapper(DummyVecEnv([lambda: gym.make(env_id)]), preset="paper", warmup=5)
    single = SituationObservationWrapper(gym.make(env_id), preset="paper")
    try:
        assert venv.identifier.config == single.identifier.config.replace(warmup=5)
        assert venv.observation_space.shape == single.observation_space.shape
        venv.reset()
        _, info = single.reset(seed=0)
        assert set(venv.reset_infos[0]["situation"]) == set(info["situation"])
        for _ in range(8):
            _, _, _, infos = venv.step(np.zeros((1, 2), dtype=np.float32))
        assert set(infos[0]["situation"]) == set(info["situation"])
        assert venv.identifier.prior is not None  # warmed up: the symbol path ran
        venv.set_training(False)
        assert venv.identifier.library.frozen
    finally:
        venv.close()
        single.close()
    with pytest.raises(ValueError, match="dim="):
        SituationVecEnvWrapper(
            DummyVecEnv([EpisodeSeededDrag]), featurizer=lambda s0, a, s: np.zeros(3)
        )

    class NoFork:  # an identifier that cannot give one run state per sub-env
        dim, symbol_dim = 26, 1

        def symbol_of(self, situation_id):
            return np.zeros(1)

    with pytest.raises(TypeError, match="fork"):
        SituationVecEnvWrapper(DummyVecEnv([EpisodeSeededDrag] * 2), identifier=NoFork())
