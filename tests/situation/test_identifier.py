"""Situation identification (Algorithm 2), the symbol, freezing and persistence."""

import numpy as np
import pytest

from sa_agents.situation import NormalWishart, SituationIdentifier
from sa_agents.situation.metrics import normalized_mutual_information
from sa_agents.situation.synthetic import switching_stream

D = 26


@pytest.fixture
def trained():
    """An identifier trained on a seeded 4-situation stream, and a test stream of the same ones.

    Built per test: the tests step it (its run-length posterior and open run change even when
    frozen), so a shared one made each test depend on those before it. Not a deep copy of a
    shared one either: a deep-copied MultivariateBOCD loses the memory its numpy and torch
    views of the run statistics share, and diverges."""
    train = switching_stream(d=D, seed=0, n_segments=16)
    test = switching_stream(d=D, seed=0, n_segments=12, sequence_seed=99)
    ident = SituationIdentifier(D, tau=8.0, min_support=40)
    for x in train.X:
        ident.step(x)
    ident.end_run()
    return ident, train, test


def test_library_discovers_each_situation_once(trained):
    ident, train, _ = trained
    assert len(ident.library) == 4
    assert all(s.support >= 40 for s in ident.library)
    # every true situation mean is closest to a different library entry
    nearest = ident.library.distances(train.means).argmin(axis=1)
    assert sorted(nearest.tolist()) == [0, 1, 2, 3]


def test_frozen_library_identifies_known_situations_on_new_data(trained):
    ident, _, test = trained
    ident.set_training(False)
    try:
        n = len(ident.library)
        ids = [ident.step(x).id for x in test.X]
        assert len(ident.library) == n  # nothing created at test time
        assert normalized_mutual_information(test.labels, ids) >= 0.8
        with pytest.raises(RuntimeError, match="frozen"):
            ident.library.add_run(test.X[:50])
    finally:
        ident.end_run()
        ident.set_training(True)


def test_minimum_support_blocks_short_runs():
    s = switching_stream(d=D, seed=1, segment_length=(60, 90))
    ident = SituationIdentifier(D, tau=8.0, min_support=500)
    out = [ident.step(x) for x in s.X]
    assert len(ident.library) == 0
    assert any(o.changepoint for o in out)  # changes are seen, runs are just too short
    assert all(o.id == -1 and np.all(o.symbol == 0) for o in out)
    assert ident.end_run() is None


def test_high_tau_keeps_one_situation():
    s = switching_stream(d=D, seed=2)
    ident = SituationIdentifier(D, tau=1e6, min_support=40)
    for x in s.X:
        ident.step(x)
    assert len(ident.library) == 1  # the first closed run; nothing is ever far enough


def test_window_is_split_where_the_new_segment_began():
    s = switching_stream(d=D, seed=3)
    ident = SituationIdentifier(D, tau=8.0, min_support=40)
    for t, x in enumerate(s.X):
        out = ident.step(x)
        if out.changepoint:
            assert out.run_length == t - out.changepoint_at + 1
    assert ident.detector.segment_start > 0


def test_symbol_is_the_log_mgf_of_the_situation(trained):
    ident, _, _ = trained
    sit = ident.library[1]
    theta = ident.symbol_of(1)
    assert theta.shape == (1,)
    t = np.full(D, 0.1)
    # independent check of the identity log E[exp(t^T X)] = t^T mu + t^T Sigma t / 2
    rng = np.random.default_rng(0)
    Xs = rng.multivariate_normal(sit.mean, sit.covariance, size=200_000)
    assert theta[0] == pytest.approx(np.log(np.mean(np.exp(Xs @ t))), abs=0.02)
    assert theta[0] == pytest.approx(t @ sit.mean + 0.5 * t @ sit.covariance @ t, rel=1e-12)


@pytest.mark.parametrize("encoding, dim", [("logmgf_multi", 4), ("onehot", 16)])
def test_richer_encodings(trained, encoding, dim):
    base, train, _ = trained
    ident = SituationIdentifier(D, tau=8.0, min_support=40, symbol=encoding)
    for x in train.X[:400]:
        out = ident.step(x)
    assert ident.symbol_dim == dim and out.symbol.shape == (dim,)
    if encoding == "onehot":
        assert out.symbol.sum() == 1.0 and out.symbol[out.id] == 1.0
    else:
        syms = np.array([ident.symbol_of(i) for i in range(len(ident.library))])
        assert np.linalg.matrix_rank(syms) == min(syms.shape)  # directions separate situations
    with pytest.raises(ValueError, match="unknown symbol encoding"):
        SituationIdentifier(D, symbol="fourier")


def test_save_load_round_trip(tmp_path, trained):
    ident, _, test = trained
    path = ident.save(tmp_path / "lib.npz")
    loaded = SituationIdentifier.load(path)
    assert not loaded.training and loaded.library.frozen
    assert len(loaded.library) == len(ident.library)
    for a, b in zip(ident.library, loaded.library, strict=True):
        np.testing.assert_array_equal(a.mean, b.mean)
        np.testing.assert_array_equal(a.covariance, b.covariance)
    ident.set_training(False)
    try:
        for x in test.X[:300]:
            a, b = ident.step(x), loaded.step(x)
            assert (a.id, a.changepoint) == (b.id, b.changepoint)
            np.testing.assert_array_equal(a.symbol, b.symbol)
    finally:
        ident.end_run()
        ident.set_training(True)
    assert not list(tmp_path.glob("*.tmp"))  # atomic write leaves no temp file


def test_bad_input_and_warmup():
    ident = SituationIdentifier(4, warmup=10)
    with pytest.raises(ValueError, match="length 4"):
        ident.step(np.zeros(5))
    with pytest.raises(ValueError, match="non-finite"):
        ident.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(RuntimeError, match="warming up"):
        ident.save("/tmp/never.npz")
    rng = np.random.default_rng(0)
    for x in rng.normal(size=(10, 4)):
        ident.step(x)
    assert isinstance(ident.prior, NormalWishart) and ident.detector.t == 10
    with pytest.raises(ValueError, match="dimension"):
        SituationIdentifier(3, prior=ident.prior)
