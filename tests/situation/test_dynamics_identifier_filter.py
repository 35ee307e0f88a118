"""The unsupervised dynamics identifier: recovery, persistence, settings, symbols."""

import numpy as np
import pytest

from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.identifier import SituationIdentifier
from sa_agents.situation.metrics import normalized_mutual_information
from sa_agents.situation.stream import feed_stream
from sa_agents.situation.switching_em import fit_switching_regression
from sa_agents.situation.synthetic import switching_linear_system


def _feed(ident, sysm):
    out = feed_stream(ident, sysm.X, sysm.episodes)
    return out.ids, out.located.tolist()


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    train = switching_linear_system(n=3000, seed=0)
    ident = DynamicsIdentifier(
        train.X.shape[1], train.n_inputs, hazard_lambda=60.0, warmup=100, refit_every=800,
        refit_min=800, max_situations=6, seed=0,
        metadata={"platform": "synthetic", "featurizer_dim": train.X.shape[1]},
    )  # fmt: skip
    ids, _ = _feed(ident, train)
    path = ident.save(tmp_path_factory.mktemp("lib") / "lib.npz")
    return ident, path, ids, train


def test_unsupervised_identifier_recovers_the_regimes_on_held_out_data(trained):
    ident, path, _, _ = trained
    frozen = DynamicsIdentifier.load(path)
    assert not frozen.training and 3 <= len(frozen) <= 6
    test = switching_linear_system(n=1500, seed=1)
    ids, cps = _feed(frozen, test)
    assert normalized_mutual_information(ids, test.labels) >= 0.9
    true = np.flatnonzero((test.labels[1:] != test.labels[:-1]) & (np.diff(test.episodes) == 0))
    hits = sum(any(abs(c - (t + 1)) <= 10 for c in cps) for t in true)
    assert hits >= 0.8 * len(true) and len(cps) <= 1.5 * len(true)
    assert len(frozen) == len(DynamicsIdentifier.load(path))  # frozen: nothing grew


def test_em_alone_recovers_the_regimes():
    sysm = switching_linear_system(n=3000, seed=2)
    fit = fit_switching_regression(sysm.X, sysm.n_inputs, 3, episodes=sysm.episodes)
    assert normalized_mutual_information(fit.labels, sysm.labels) >= 0.9
    assert fit.switch_prob == pytest.approx(1 / 60, rel=0.5)


def test_save_load_round_trip_is_exact_and_bad_files_are_rejected(trained, tmp_path):
    ident, path, _, train = trained
    a, b = DynamicsIdentifier.load(path), DynamicsIdentifier.load(path)
    for x in train.X[:200]:
        ra, rb = a.step(x), b.step(x)
        assert ra.id == rb.id and np.array_equal(ra.posterior, rb.posterior)
    np.testing.assert_allclose(ra.posterior.sum(), 1.0)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file at all")
    with pytest.raises(ValueError, match="corrupt"):
        DynamicsIdentifier.load(bad)
    old = SituationIdentifier(train.X.shape[1], warmup=60)
    for x in train.X[:80]:
        old.step(x)
    with pytest.raises(ValueError, match="expected 'sa_agents.dynamics_identifier'"):
        DynamicsIdentifier.load(old.save(tmp_path / "old.npz"))
    with pytest.raises(ValueError, match="platform"):
        DynamicsIdentifier.load(path, platform="quadx")
    with pytest.raises(ValueError, match="featurizer_dim"):
        DynamicsIdentifier.load(path, featurizer_dim=28)


def test_symbols_have_a_fixed_size_and_reset_has_the_step_keys(trained):
    _, path, _, train = trained
    for symbol, size in (("posterior", 6), ("onehot", 6), ("bias", 2), ("logmgf", 1)):
        ident = DynamicsIdentifier.load(path)
        ident.config = ident.config.replace(symbol=symbol)
        assert ident.symbol_dim == size
        start = ident.reset_step()
        out = ident.step(train.X[0])
        assert out.symbol.shape == (size,) == start.symbol.shape
        assert start.as_info().keys() == out.as_info().keys()
        assert out.posterior.shape == (7,) and out.posterior.sum() == pytest.approx(1.0)
        if symbol == "posterior":
            np.testing.assert_allclose(out.symbol, out.posterior[:-1])
        assert np.array_equal(ident.symbol_of(-1), np.zeros(size))


def test_a_huge_vector_does_not_poison_the_identifier(trained):
    _, path, _, train = trained
    ident = DynamicsIdentifier.load(path)
    X = train.X[:300].copy()
    X[150] = 1e10
    for x in X:
        out = ident.step(x)
        assert np.all(np.isfinite(out.posterior))


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"hazard_lambda": 0}, "hazard_lambda"),
        ({"hazard_lambda": float("nan")}, "hazard_lambda"),
        ({"max_run_length": 0}, "max_run_length"),
        ({"confirm": 0}, "confirm"),
        ({"warmup": 1}, "warmup"),
        ({"max_situations": 0}, "max_situations"),
        ({"n_situations": 9}, "n_situations"),
        ({"symbol": "colour"}, "symbol"),
        ({"select": [0, 0, 1]}, "select"),
        ({"n_inputs": 6}, "n_inputs"),
        ({"prune_mass": 0.5}, "prune_mass"),
    ],
)
def test_bad_settings_fail_at_construction(kw, match):
    args = {"dim": 6, "n_inputs": 4, **kw}
    with pytest.raises(ValueError, match=match):
        DynamicsIdentifier(**args)


@pytest.mark.parametrize(
    "kw",
    [
        {"hazard_lambda": 0},
        {"max_run_length": 0},
        {"confirm": 0},
        {"warmup": 1},
        {"tau": float("nan")},
        {"shrinkage": -5},
    ],
)
def test_paper_identifier_checks_its_settings_at_construction(kw):
    name = next(iter(kw))
    with pytest.raises(ValueError, match=name):
        SituationIdentifier(26, **kw)


def test_paper_library_refuses_another_platform(tmp_path):
    rng = np.random.default_rng(0)
    ident = SituationIdentifier(
        4, warmup=20, metadata={"platform": "ugv", "featurizer_dim": 4,
                                "state_layout": ["a", "b"]},
    )  # fmt: skip
    for x in rng.normal(size=(30, 4)):
        ident.step(x)
    path = ident.save(tmp_path / "lib.npz")
    assert SituationIdentifier.load(path, platform="ugv").metadata["platform"] == "ugv"
    with pytest.raises(ValueError, match="platform='ugv'.*'quadx'"):
        SituationIdentifier.load(path, platform="quadx")
    with pytest.raises(ValueError, match="state_layout"):
        SituationIdentifier.load(path, state_layout=("x", "y"))


def test_filter_preset_in_the_wrapper_round_trips_and_refuses_another_platform(tmp_path):
    from sa_agents import make_situation_env

    env = make_situation_env(
        "sa_envs/QuadX-GatesWind-E3-v0", preset="filter", warmup=40, refit_min=60,
        refit_every=60,
    )  # fmt: skip
    try:
        obs, info = env.reset(seed=0)
        env.action_space.seed(0)
        keys = info["situation"].keys()
        assert info["situation"]["posterior"].shape == (9,)  # fixed: 8 situations + unknown
        assert obs.shape == env.observation_space.shape
        assert env.observation_space.shape[0] == env.env.observation_space.shape[0] + 8
        for t in range(120):
            obs, *_, term, trunc, info = env.step(env.action_space.sample())
            assert info["situation"].keys() == keys and obs.shape == env.observation_space.shape
            if term or trunc:
                env.reset(seed=t + 1)
        env.reset(seed=7)
        assert isinstance(env.identifier, DynamicsIdentifier) and len(env.identifier) >= 1
        path = env.identifier.save(tmp_path / "quad.npz")
    finally:
        env.close()
    again = make_situation_env("sa_envs/QuadX-GatesWind-E2-v0", library=path)
    assert isinstance(again.identifier, DynamicsIdentifier) and not again.identifier.training
    again.close()
    with pytest.raises(ValueError, match="platform='quadx'"):
        make_situation_env("sa_envs/ASV-LakeWaves-v0", library=path)


def test_sapets_agent_saves_and_loads_a_filter_identifier(tmp_path):
    import gymnasium as gym

    from sa_agents.pets import AgentConfig, SAPETSAgent
    from sa_agents.pets.model import ModelSpec
    from sa_agents.wrappers import identifier_defaults

    env = gym.make("sa_envs/QuadX-GatesWind-E3-v0")
    try:
        ident = identifier_defaults(env, "filter").replace(warmup=50)
        agent = SAPETSAgent(env, AgentConfig(model=ModelSpec.preset("quadx_sa"), identifier=ident))
        assert isinstance(agent.identifier, DynamicsIdentifier)
        fresh = SAPETSAgent.load(agent.save(tmp_path / "warm.npz"), env)  # before warm-up
        assert isinstance(fresh.identifier, DynamicsIdentifier) and fresh.identifier.prior is None
        rng = np.random.default_rng(0)
        for _ in range(80):
            agent.identifier.step(rng.normal(size=agent.identifier.dim))
        back = SAPETSAgent.load(agent.save(tmp_path / "agent.npz"), env)
        assert back.identifier.symbol_dim == 8 and back.identifier.prior is not None
    finally:
        env.close()


def test_filter_preset_env_passes_gymnasium_and_sb3_checks():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    from sa_agents import make_situation_env

    env = make_situation_env("sa_envs/ASV-LakeWaves-v0", preset="filter", warmup=40)
    try:
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=False)
        assert env.observation_space.shape[0] == env.env.observation_space.shape[0] + 8
    finally:
        env.close()
