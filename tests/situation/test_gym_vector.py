"""SituationVectorWrapper: one library across Gymnasium vector envs, autoreset respected."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from sa_agents import SituationObservationWrapper, SituationVectorWrapper
from sa_agents.situation import TransitionFeaturizer
from sa_envs.core import GROUND_STATE_LAYOUT
from tests.situation.test_vec_wrapper import TOY, EpisodeSeededDrag

STEPS, EPISODE = 450, 100


class Recording(TransitionFeaturizer):
    """The toy's featurizer, recording every ``(s_prev, a, s)`` it is given (a subclass,
    so the tracker calls it rather than its fast path)."""

    def __init__(self):
        super().__init__(GROUND_STATE_LAYOUT, 2)
        self.calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, s_prev, a, s):
        self.calls.append((np.array(s_prev), np.array(a), np.array(s)))
        return super().__call__(s_prev, a, s)


def _actions(n_envs: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    return rng.uniform([-1, -1.5], [1, 1.5], size=(STEPS, n_envs, 2)).astype(np.float32)


def _make(mode: str, offsets, autoreset=AutoresetMode.NEXT_STEP, **settings):
    """Sub-env ``i``'s episode ``e`` is seeded ``offsets[i] + e``."""
    cls = gym.vector.SyncVectorEnv if mode == "sync" else gym.vector.AsyncVectorEnv
    envs = cls([lambda o=o: EpisodeSeededDrag(o) for o in offsets], autoreset_mode=autoreset)
    return SituationVectorWrapper(envs, **{**TOY, **settings})


def _vector_stream(mode: str, offsets, actions, autoreset=AutoresetMode.NEXT_STEP, **settings):
    envs = _make(mode, offsets, autoreset, **settings)
    try:
        obs, infos = envs.reset(seed=0)
        assert envs.observation_space.contains(obs) and obs.shape == (len(offsets), 13)
        ids, symbols, finals = [], [], []
        for a in actions:
            obs, _, term, trunc, infos = envs.step(a)
            sit = infos["situation"]
            ids.append(sit["id"])
            symbols.append(sit["symbol"])
            np.testing.assert_array_equal(obs[:, -1], sit["symbol"][:, 0].astype(np.float32))
            if "final_obs" in infos:
                for i in np.flatnonzero(term | trunc):
                    finals.append((infos["final_obs"][i], infos["final_info"]["situation"], i))
        return np.array(ids), np.array(symbols), finals, envs.identifier
    finally:
        envs.close()


def _single_stream(actions, next_step: bool, **settings):
    """One wrapped env fed sub-env 0's stream, answering as the vector env: under NEXT_STEP
    autoreset the step after an episode end is the reset (its action is not taken), under
    SAME_STEP the episode's last step is answered by the reset."""
    env = SituationObservationWrapper(EpisodeSeededDrag(0), **{**TOY, **settings})
    env.reset()
    ids, symbols, resetting = [], [], False
    for a in actions[:, 0]:
        if resetting:
            _, info = env.reset()
            resetting = False
        else:
            _, _, term, trunc, info = env.step(a)
            if (term or trunc) and next_step:
                resetting = True
            elif term or trunc:  # SAME_STEP: the step answers with the new episode's start
                _, info = env.reset()
        ids.append(info["situation"]["id"])
        symbols.append(info["situation"]["symbol"])
    return np.array(ids), np.array(symbols)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_identical_sub_envs_get_the_single_env_ids_exactly(mode):
    actions = np.repeat(_actions(1), 2, axis=1)
    ids, symbols, _, _ = _vector_stream(mode, [0, 0], actions)
    ref_ids, ref_symbols = _single_stream(actions, next_step=True)
    assert (ref_ids >= 0).sum() > 100 and len(set(ref_ids[ref_ids >= 0])) >= 2
    np.testing.assert_array_equal(ids[:, 0], ref_ids)
    np.testing.assert_array_equal(ids[:, 1], ids[:, 0])
    np.testing.assert_array_equal(symbols[:, 0], ref_symbols)
    np.testing.assert_array_equal(symbols[:, 1], symbols[:, 0])
    # the reset steps: "no situation", every EPISODE + 1 steps
    np.testing.assert_array_equal(np.flatnonzero(ids[:, 0] == -1)[-4:], [100, 201, 302, 403])


def test_same_step_autoreset_sends_the_final_transition_and_marks_final_obs():
    actions = np.repeat(_actions(1), 2, axis=1)
    ids, symbols, finals, _ = _vector_stream("sync", [0, 0], actions, AutoresetMode.SAME_STEP)
    ref_ids, _ = _single_stream(actions, next_step=False)
    np.testing.assert_array_equal(ids[:, 0], ref_ids)
    assert [i for _, _, i in finals] == [0, 1] * (STEPS // EPISODE)
    for final_obs, final_sit, i in finals:
        assert final_obs.shape == (13,) and final_obs[-1] == np.float32(final_sit["symbol"][i, 0])
    assert (ids[EPISODE - 1 :: EPISODE] == -1).all()  # the new episode's first answer


def test_no_transition_crosses_an_episode_boundary():
    """Every vector the identifier gets is one step of one episode of one sub-env, in order,
    with the action that sub-env took (the reset step's ignored action is not one)."""
    actions = _actions(2)
    rec = Recording()
    _vector_stream("sync", [0, 500], actions, featurizer=rec)
    expected = []
    envs = [EpisodeSeededDrag(0), EpisodeSeededDrag(500)]
    prev = [e.reset()[1]["state"] for e in envs]
    resetting = [False, False]
    for a in actions:
        for i, env in enumerate(envs):
            if resetting[i]:
                prev[i], resetting[i] = env.reset()[1]["state"], False
                continue
            _, _, term, trunc, info = env.step(a[i])
            expected.append((prev[i], a[i], info["state"]))
            prev[i], resetting[i] = info["state"], term or trunc
    assert len(rec.calls) == len(expected) == 2 * STEPS - 2 * (STEPS // EPISODE)
    for (s0, a, s), (e0, ea, e) in zip(rec.calls, expected, strict=True):
        np.testing.assert_array_equal(s0, e0)
        np.testing.assert_array_equal(a, ea.astype(np.float64))
        np.testing.assert_array_equal(s, e)


def test_sub_envs_share_one_library():
    ids, symbols, _, ident = _vector_stream("sync", [0, 500], _actions(2))
    known = ids >= 0
    assert known[:, 0].any() and known[:, 1].any()
    assert set(ids[known[:, 0], 0]) & set(ids[known[:, 1], 1])  # ids both sub-envs use
    for k in np.unique(ids[known]):
        for w in (0, 1):
            for sym in symbols[ids[:, w] == k, w]:
                np.testing.assert_array_equal(sym, ident.symbol_of(int(k)))


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_of_a_registered_id_gets_its_platform_and_spaces(mode):
    env_id = "sa_envs/ASV-LakeWaves-v0"
    envs = SituationVectorWrapper(gym.make_vec(env_id, 2, vectorization_mode=mode))
    single = SituationObservationWrapper(gym.make(env_id))
    try:
        assert envs.identifier.config == single.identifier.config
        assert envs.single_observation_space == single.observation_space
        assert envs.observation_space.shape == (2, *single.observation_space.shape)
        assert envs.single_action_space == single.action_space
        obs, infos = envs.reset(seed=0)
        assert envs.observation_space.contains(obs)
        assert set(infos["situation"]) >= {"id", "_id", "symbol", "created", "changepoint_at"}
        obs, *_ = envs.step(envs.action_space.sample())
        assert envs.observation_space.contains(obs)
        envs.set_training(False)
        assert not envs.identifier.training
    finally:
        envs.close()
        single.close()


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="dim="):
        SituationVectorWrapper(
            gym.vector.SyncVectorEnv([EpisodeSeededDrag]), featurizer=lambda s0, a, s: np.zeros(3)
        )

    class NoFork:
        dim, symbol_dim = 26, 1

        def symbol_of(self, situation_id):
            return np.zeros(1)

    with pytest.raises(TypeError, match="fork"):
        SituationVectorWrapper(
            gym.vector.SyncVectorEnv([EpisodeSeededDrag] * 2), identifier=NoFork()
        )


def test_disabled_autoreset_restarts_only_the_masked_sub_envs():
    rec = Recording()
    envs = _make("sync", [0, 500], AutoresetMode.DISABLED, featurizer=rec)
    try:
        envs.reset(seed=0)
        actions = _actions(2)
        for a in actions[:50]:
            _, _, _, _, infos = envs.step(a)
        last = np.array(infos["state"])
        _, infos = envs.reset(options={"reset_mask": np.array([True, False])})
        assert infos["situation"]["id"][0] == -1 and infos["situation"]["run_length"][0] == 0
        restart = np.array(infos["state"][0])
        rec.calls.clear()
        envs.step(actions[50])
        (s0_prev, _, _), (s1_prev, _, _) = rec.calls
        np.testing.assert_array_equal(s0_prev, restart)  # sub-env 0 starts from its reset
        np.testing.assert_array_equal(s1_prev, last[1])  # sub-env 1 goes on where it was
        assert not np.array_equal(restart, last[0])
    finally:
        envs.close()
