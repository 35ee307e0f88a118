"""Identification on the dynamics: feature selection, conditional and residual libraries,
pooling runs into entries, the differenced prior, the run symbol, and the platform preset."""

import gymnasium as gym
import numpy as np
import pytest

import sa_envs
from sa_agents.situation import SituationIdentifier, SituationLibrary, TransitionFeaturizer
from sa_agents.situation.config import PaperConfig
from sa_agents.situation.metrics import normalized_mutual_information as nmi
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW
from sa_agents.situation.synthetic import dynamics_stream
from sa_agents.wrappers import identifier_defaults
from sa_envs.core.state import GROUND_STATE_LAYOUT, QUADX_STATE_LAYOUT

#: regressors z (4) and the two targets; the last, pure-noise entry is left out
DYN = {
    "select": [0, 1, 2, 3, 4, 5],
    "n_inputs": 4,
    "detector": "conditional",
    "refine": True,
    "tau": 2.0,
    "min_support": 30,
    "warmup": 200,
    "prior_kwargs": {"differences": True},
}
RESIDUAL = {**DYN, "library_model": "residual", "library_floor": 1.0, "symbol": "mean"}
CONDITIONAL = {**DYN, "library_model": "conditional", "match": "likelihood"}


def _run(ident: SituationIdentifier, X: np.ndarray) -> np.ndarray:
    ids = np.array([ident.step(x).id for x in X])
    ident.end_run()
    return ids


@pytest.fixture(scope="module")
def streams():
    return dynamics_stream(seed=0), dynamics_stream(seed=1)


@pytest.mark.parametrize("cfg", [RESIDUAL, CONDITIONAL], ids=["residual", "conditional"])
def test_dynamics_library_finds_what_the_joint_one_misses(streams, cfg):
    train, test = streams
    ident = SituationIdentifier(train.X.shape[1], **cfg)
    _run(ident, train.X)
    ident.set_training(False)
    ids = _run(ident, test.X)
    # the policy changes every 15-40 steps: those are not situations
    assert 3 <= len(ident.library) <= 5
    assert nmi(test.labels, ids) >= 0.6
    paper = SituationIdentifier(train.X.shape[1], tau=8.0, min_support=40)
    _run(paper, train.X)
    paper.set_training(False)
    assert nmi(test.labels, _run(paper, test.X)) <= 0.2


def test_differenced_prior_is_not_fooled_by_offsets_under_few_commands(streams):
    train, _ = streams
    X = train.X[:200, :6]  # warm-up sized: two situations, a handful of commands each
    pooled = MNIW.from_data(X, 4).M[:-1]
    diffed = MNIW.from_data(X, 4, differences=True).M[:-1]
    err = lambda M: float(np.abs(M - train.coef).max())  # noqa: E731
    assert err(diffed) < 0.3 * err(pooled)  # measured: 0.11 against 0.40


def test_merge_run_pools_runs_exactly():
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(40, 6)), rng.normal(loc=0.5, size=(30, 6))
    prior = MNIW.from_data(np.vstack([A, B]), 4)
    floor = 0.2 * np.eye(6)
    lib = SituationLibrary(6, floor=floor)
    lib.add_run(A)
    sit = lib.merge_run(0, B)
    within = ((A - A.mean(0)).T @ (A - A.mean(0)) + (B - B.mean(0)).T @ (B - B.mean(0))) / 70
    expected = 0.9 * within + 0.1 * np.diag(np.diag(within)) + 1e-6 * np.eye(6) + floor
    assert sit.support == 70 and sit.id == 0
    np.testing.assert_allclose(sit.mean, np.vstack([A, B]).mean(0), atol=1e-12)
    np.testing.assert_allclose(sit.covariance, expected, atol=1e-10)
    np.testing.assert_allclose(lib.distances(B)[:, 0], _maha(B, sit.mean, expected), rtol=1e-9)

    cond = SituationLibrary(6, regression_prior=prior)
    cond.add_run(A)
    merged = cond.merge_run(0, B).regression
    batch = prior.update_batch(np.vstack([A, B]))
    for a, b in ((merged.M, batch.M), (merged.V, batch.V), (merged.Psi, batch.Psi)):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-10)
    cond.freeze()
    with pytest.raises(RuntimeError, match="frozen"):
        cond.merge_run(0, A)


def _maha(X: np.ndarray, mu: np.ndarray, cov: np.ndarray) -> np.ndarray:
    D = X - mu
    return np.sqrt(np.einsum("ni,ij,nj->n", D, np.linalg.inv(cov), D))


def test_conditional_library_measures_regression_residuals():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(60, 6))
    prior = MNIW.from_data(X, 4)
    lib = SituationLibrary(6, regression_prior=prior, match="likelihood")
    sit = lib.add_run(X)
    Z = np.hstack([X[:, :4], np.ones((60, 1))])
    E = X[:, 4:] - Z @ sit.coef
    cov = sit.residual_covariance + 1e-6 * np.eye(2)
    d = np.sqrt(np.einsum("ni,ij,nj->n", E, np.linalg.inv(cov), E))
    np.testing.assert_allclose(lib.distances(X)[:, 0], d, rtol=1e-9)
    half_logdet = 0.5 * np.linalg.slogdet(cov)[1]
    np.testing.assert_allclose(lib.scores(X)[:, 0], 0.5 * d**2 + half_logdet, rtol=1e-9)
    back = SituationLibrary.from_arrays(lib.to_arrays(), 6, regression_prior=prior)
    np.testing.assert_allclose(back.distances(X), lib.distances(X), rtol=1e-12)


@pytest.mark.parametrize("cfg", [RESIDUAL, CONDITIONAL], ids=["residual", "conditional"])
def test_new_options_survive_save_and_load(tmp_path, streams, cfg):
    train, test = streams
    ident = SituationIdentifier(train.X.shape[1], **cfg)
    _run(ident, train.X[:800])
    path = ident.save(tmp_path / "ident.npz")
    ident.set_training(False)
    loaded = SituationIdentifier.load(path)
    assert loaded.config == ident.config and len(loaded.library) == len(ident.library)
    for x in test.X[:300]:
        a, b = ident.step(x), loaded.step(x)
        assert a.id == b.id
        np.testing.assert_allclose(a.symbol, b.symbol, rtol=1e-9, atol=1e-12)


def test_run_symbol_is_the_mean_of_the_recent_residuals(streams):
    train, _ = streams
    ident = SituationIdentifier(
        train.X.shape[1], **{**RESIDUAL, "symbol_source": "run", "match_window": 5}
    )
    assert ident.symbol_dim == 2  # the residuals of the two targets
    outs = [ident.step(x) for x in train.X[:400]]
    M = ident.prior.M
    R = train.X[:400, 4:6] - train.X[:400, :4] @ M[:-1] - M[-1]
    last = outs[-1]
    assert last.run_length >= 5
    np.testing.assert_allclose(last.symbol, R[-5:].mean(axis=0), rtol=1e-9, atol=1e-12)


def test_bad_option_combinations_are_refused():
    with pytest.raises(ValueError, match="needs detector='conditional'"):
        SituationIdentifier(7, library_model="residual")
    with pytest.raises(ValueError, match="library_floor"):
        SituationIdentifier(7, detector="conditional", n_inputs=4, library_floor=1.0)
    with pytest.raises(ValueError, match="one-hot"):
        SituationIdentifier(7, symbol="onehot", symbol_source="run")
    with pytest.raises(ValueError, match="select"):
        SituationIdentifier(7, select=[0, 9])
    with pytest.raises(ValueError, match="match_window"):
        SituationIdentifier(7, match_window=0)


def test_dynamics_preset_selects_the_velocities_of_the_quadrotor():
    cfg = identifier_defaults("sa_envs/QuadX-GatesWind-E3-v0", "dynamics")
    feat = TransitionFeaturizer(QUADX_STATE_LAYOUT, 4)
    targets = [feat.names[i] for i in cfg.select[cfg.n_inputs :]]
    assert targets == ["vx", "vy", "vz"]
    assert cfg.select[: cfg.n_inputs] == tuple(range(feat.input_dim))
    ident = SituationIdentifier(feat.dim, config=cfg)
    assert ident.model_dim == feat.input_dim + 3 and ident.symbol_dim == 3
    ugv = identifier_defaults("sa_envs/UGV-Terrain-D4-v0", "paper")
    assert len(ugv.select) == 26  # the paper's 26-D vector of the 12 state entries
    assert ugv.state_entries == GROUND_STATE_LAYOUT.names and len(ugv.state_entries) == 12
    # the paper's table
    paper = PaperConfig(hazard_lambda=60.0, tau=80.0, min_support=60)
    assert ugv.replace(select=None, state_entries=None) == paper
    assert identifier_defaults("sa_envs/QuadX-GatesWind-E1-v0", "paper") == PaperConfig(
        hazard_lambda=60.0, tau=200.0, min_support=40
    )
    for env_id in sa_envs.ENV_IDS:  # no preset named: the filter, on every platform
        assert identifier_defaults(env_id) == identifier_defaults(env_id, "filter")
    with pytest.raises(TypeError, match="platform descriptor"):
        identifier_defaults(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="preset"):
        identifier_defaults("sa_envs/UGV-Terrain-D4-v0", "best")


def test_dynamics_preset_runs_in_the_wrapper():
    from sa_agents import make_situation_env

    env_id = "sa_envs/UGV-Terrain-D1-v0"
    env = make_situation_env(env_id, preset="dynamics")
    try:
        obs, _ = env.reset(seed=0)
        env.action_space.seed(0)
        # residuals of vx, wz and the two wheel torques (the platform's dynamics targets)
        assert env.identifier.symbol_dim == 4
        assert obs.shape == (env.env.observation_space.shape[0] + 4,)
        for _ in range(20):
            obs, *_, info = env.step(env.action_space.sample())
        assert info["situation"]["run_length"] == 20
    finally:
        env.close()
