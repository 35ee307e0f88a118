"""The dynamics identifier across a vector env: one shared library, a filter per sub-env."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from sa_agents import SituationObservationWrapper, SituationVecEnvWrapper
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.features import TransitionFeaturizer
from sa_envs.core.state import GROUND_STATE_LAYOUT
from tests.situation.test_vec_wrapper import EpisodeSeededDrag, _actions

STEPS = 450
FEAT = TransitionFeaturizer(GROUND_STATE_LAYOUT, 2)
FILTER = {
    "kind": "filter", "n_inputs": FEAT.input_dim, "warmup": 60, "refit_every": 200,
    "refit_min": 200, "hazard_lambda": 40.0, "min_support": 15,
}  # fmt: skip


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """A filter library learned on one toy stream (600 steps), saved."""
    env = SituationObservationWrapper(EpisodeSeededDrag(100), **FILTER)
    env.reset()
    rng = np.random.default_rng(3)
    for _ in range(600):
        _, _, term, trunc, _ = env.step(rng.uniform([-1, -1.5], [1, 1.5]).astype(np.float32))
        if term or trunc:
            env.reset()
    env.identifier.set_training(False)
    assert len(env.identifier) >= 2
    return env.identifier.save(tmp_path_factory.mktemp("lib") / "filter.npz")


def _vectors(offset: int, n: int = 300) -> tuple[np.ndarray, np.ndarray]:
    env = EpisodeSeededDrag(offset)
    s, _ = env.reset()
    rng = np.random.default_rng(offset)
    X, ep, e = [], [], 0
    state = env._info()["state"]
    for _ in range(n):
        a = rng.uniform([-1, -1.5], [1, 1.5])
        _, _, term, trunc, info = env.step(a.astype(np.float32))
        X.append(
            FEAT(state, np.clip(a, env.action_space.low, env.action_space.high), info["state"])
        )
        ep.append(e)
        state = info["state"]
        if term or trunc:
            env.reset()
            state, e = env._info()["state"], e + 1
    return np.array(X), np.array(ep)


def _ids(ident, X, ep):
    out = []
    for t, x in enumerate(X):
        if t and ep[t] != ep[t - 1]:
            ident.end_run()
        r = ident.step(x)
        out.append((r.id, r.changepoint, r.probability))
    return out


def test_a_fork_shares_prior_and_library_and_filters_on_its_own(library):
    with pytest.raises(RuntimeError, match="prior"):
        DynamicsIdentifier(FEAT.dim, FEAT.input_dim).fork()
    root = DynamicsIdentifier.load(library)
    fork = root.fork()
    assert fork.prior is root.prior and fork.library is root.library
    assert fork.detector is not root.detector and fork.config == root.config
    assert not fork.training and fork.symbol_dim == root.symbol_dim
    Xa, ea = _vectors(0)
    Xb, eb = _vectors(7)
    # interleaved streams: each gives exactly what a lone identifier gives on it
    got_a, got_b = [], []
    for t in range(len(Xa)):
        for ident, X, ep, got in ((root, Xa, ea, got_a), (fork, Xb, eb, got_b)):
            if t and ep[t] != ep[t - 1]:
                ident.end_run()
            r = ident.step(X[t])
            got.append((r.id, r.changepoint, r.probability))
    assert got_a == _ids(DynamicsIdentifier.load(library), Xa, ea)
    assert got_b == _ids(DynamicsIdentifier.load(library), Xb, eb)
    assert len({g[0] for g in got_b}) >= 2  # the fork identifies, not a constant


def test_forks_feed_the_shared_buffer_and_only_the_shared_identifier_refits(library):
    root = DynamicsIdentifier.load(library, training=True)
    fork = root.fork()
    assert fork.training
    X, ep = _vectors(11, 120)
    n0, since0, gen0 = len(root._buffer), root._since_refit, root.library.generation
    first = ep == 0
    for x in X[first]:
        fork.step(x)
    assert len(root._buffer) == n0  # the episode is handed over whole, at its end
    fork.end_run()  # due (>= refit_every rows), but a fork never refits
    assert root.library.generation == gen0
    assert len(root._buffer) == n0 + first.sum() and root._since_refit == since0 + first.sum()
    np.testing.assert_array_equal(root._buffer[n0:], X[first])
    assert set(root._buffer_episodes[n0:]) == {-1}  # an episode of its own
    fork.step(X[~first][0])
    fork.end_run()
    assert set(root._buffer_episodes[n0 + first.sum() :]) == {-2}
    # the shared identifier's refit renumbers the entries: the fork's belief restarts
    for x in X:  # 101 + 120 buffered rows >= refit_min
        root.step(x)
    root.end_run()
    assert root.library.generation == gen0 + 1
    fork._log_belief = np.log(np.r_[np.full(len(fork.library), 0.9 / len(fork.library)), 0.1])
    r = fork.step(X[5])
    assert fork._generation == root.library.generation and not r.changepoint
    assert r.posterior[: len(fork.library) + 1].sum() == pytest.approx(1.0)


def _vec(library, offsets, training=False):
    return SituationVecEnvWrapper(
        DummyVecEnv([lambda o=o: EpisodeSeededDrag(o) for o in offsets]),
        library=str(library), training=training,
    )  # fmt: skip


def test_vector_env_with_a_filter_library_matches_one_wrapped_env_per_sub_env(library):
    venv = _vec(library, [0, 0])
    single = SituationObservationWrapper(EpisodeSeededDrag(0), library=str(library), training=False)
    try:
        assert isinstance(venv.identifier, DynamicsIdentifier) and not venv.identifier.training
        venv.reset()
        single.reset()
        ids, ref, probs = [], [], []
        for a in _actions(2, True):
            _, _, _, infos = venv.step(a.astype(np.float32))
            ids.append([i["situation"]["id"] for i in infos])
            probs.append([i["situation"]["probability"] for i in infos])
            _, _, term, trunc, info = single.step(a[0].astype(np.float32))
            ref.append(info["situation"]["id"])
            assert set(infos[1]["situation"]) == set(info["situation"])
            if term or trunc:
                single.reset()
        ids, ref = np.array(ids), np.array(ref)
        assert len(set(ref[ref >= 0])) >= 2
        np.testing.assert_array_equal(ids[:, 0], ref)
        np.testing.assert_array_equal(ids[:, 1], ref)
        np.testing.assert_array_equal(np.array(probs)[:, 1], np.array(probs)[:, 0])
    finally:
        venv.close()
        single.close()


def test_vector_env_trains_one_filter_library_from_every_sub_env():
    venv = SituationVecEnvWrapper(
        DummyVecEnv([lambda o=o: EpisodeSeededDrag(o) for o in (0, 500)]), **FILTER
    )
    try:
        ident = venv.identifier
        assert isinstance(ident, DynamicsIdentifier) and ident.training
        venv.reset()
        keys = set(venv.reset_infos[1]["situation"])
        ids = []
        for a in _actions(2, False):
            _, _, _, infos = venv.step(a.astype(np.float32))
            assert set(infos[1]["situation"]) == keys  # warm-up answers have the same keys
            ids.append([i["situation"]["id"] for i in infos])
        ids = np.array(ids)
        assert (ids[:, 1] >= 0).any() and ids.max() < len(ident)
        run = venv.trackers[1].identifier.run
        assert run.library is ident.library and run._root is ident
        assert (np.array(ident._buffer_episodes) < 0).sum() == 4 * 100  # sub-env 1's episodes
        venv.set_training(False)
        assert ident.library.frozen and not venv.trackers[1].identifier.shared.training
    finally:
        venv.close()
