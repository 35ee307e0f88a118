"""The dynamics identifier's changepoint flag, regime merging and offline MAP labelling."""

import itertools

import numpy as np
import pytest

from sa_agents.pets.buffer import TransitionDataset, annotate_situations
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier, regime_separation
from sa_agents.situation.hmm import sticky_transition, viterbi
from sa_agents.situation.stream import feed_stream
from sa_agents.situation.synthetic import switching_linear_system


def _brute_force_map(L, A, starts, pi):
    best = None
    for seq in itertools.product(range(L.shape[1]), repeat=len(L)):
        v = sum(
            (np.log(pi[k]) if starts[t] else np.log(A[seq[t - 1], k])) + L[t, k]
            for t, k in enumerate(seq)
        )
        if best is None or v > best[0]:
            best = (v, seq)
    return np.array(best[1])


@pytest.mark.parametrize("trial", range(6))
def test_viterbi_is_the_brute_force_map_path_with_independent_episodes(trial):
    rng = np.random.default_rng(trial)
    L = rng.normal(size=(6, 3)) * 2.0
    A = rng.dirichlet(np.ones(3), size=3)
    pi = rng.dirichlet(np.ones(3))
    starts = np.zeros(6, dtype=bool)
    starts[[0, 3 + trial % 2]] = True
    np.testing.assert_array_equal(viterbi(L, A, starts, pi), _brute_force_map(L, A, starts, pi))


def test_viterbi_sticks_through_a_weak_flicker_and_switches_on_evidence():
    A = sticky_transition(2, 0.01)  # a switch costs log(99) = 4.6 nats
    L = np.zeros((8, 2))
    L[[0, 1, 3, 4], 0] = 3.0
    L[2, 1] = 3.0  # one step favours 1 by 3 nats: not worth two switches
    L[5:, 1] = 3.0  # three steps of 3 nats: worth one switch
    np.testing.assert_array_equal(viterbi(L, A), [0, 0, 0, 0, 0, 1, 1, 1])
    with pytest.raises(ValueError, match="loglik"):
        viterbi(np.full((3, 2), np.nan), A)


def test_regime_separation_is_the_smaller_directed_mean_log_likelihood_ratio():
    L = np.array([[0.0, -1.0], [0.0, -3.0], [-5.0, 0.0]])
    g = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    S = regime_separation(L, g)
    # regime 0's rows prefer it by (1 + 3) / 2 = 2 nats, regime 1's row by 5: min 2
    assert S[0, 1] == S[1, 0] == 2.0
    assert np.isinf(S[0, 0]) and np.isinf(S[1, 1])
    # soft responsibilities weight the rows: row 1 counts 1/4 for regime 0
    g2 = np.array([[1.0, 0.0], [0.25, 0.75], [0.0, 1.0]])
    S2 = regime_separation(L, g2)
    d01 = (1.0 * 1.0 + 0.25 * 3.0) / 1.25
    d10 = (0.75 * -3.0 + 5.0) / 1.75
    assert S2[0, 1] == pytest.approx(min(d01, d10), abs=1e-12)
    with pytest.raises(ValueError, match="must be equal"):
        regime_separation(L, g[:2])


def _flags(ident, posts, starts=()):
    """Drive the filter's changepoint rule with given posteriors (the online step's order:
    flag, then the MAP)."""
    out = []
    ident._reset_run()
    for t, p in enumerate(posts):
        if t in starts:
            ident._reset_run()
        cp, at = ident._filter_change(np.asarray(p, dtype=float), ident._t_ep)
        ident._t_ep += 1
        ident._map = int(np.argmax(p[:-1]))
        out.append(at if cp else None)
    return out


POSTS = [
    [0.9, 0.1, 0.0],  # the episode's first identification: not a change
    [0.3, 0.7, 0.0],  # 1 takes over at episode step 1
    [0.2, 0.8, 0.0],  # held 2 steps, posterior 0.8
    [0.05, 0.95, 0.0],  # held 3 steps, posterior 0.95
    [0.6, 0.4, 0.0],  # flicker back to 0 for one step
    [0.3, 0.7, 0.0],  # 1 again: already the confirmed situation
]


def test_a_change_needs_the_new_map_to_persist_and_to_carry_posterior_mass():
    kw = {"dim": 4, "n_inputs": 2, "warmup": 4, "confirm": 2}
    assert _flags(DynamicsIdentifier(**kw), POSTS) == [None, None, 1, None, None, None]
    held = DynamicsIdentifier(**kw, confirm_prob=0.9)  # 0.8 at step 2 is not enough
    assert _flags(held, POSTS) == [None, None, None, 1, None, None]
    strict = DynamicsIdentifier(**kw, confirm_prob=0.99)  # never reaches 0.99
    assert _flags(strict, POSTS) == [None] * 6
    with pytest.raises(ValueError, match="confirm_prob"):
        DynamicsIdentifier(**kw, confirm_prob=1.0)


def test_each_episode_confirms_its_own_first_situation():
    ident = DynamicsIdentifier(4, 2, warmup=4, confirm=2)
    a, b = [0.9, 0.1, 0.0], [0.1, 0.9, 0.0]
    # episode 1 ends confirmed on 1; episode 2 starts on 0 and switches to 1: a change
    # (the confirmed situation of episode 1 must not hide it), and 0 -> 1 -> 0 in one step
    # of flicker is none
    flags = _flags(ident, [a, b, b, a, b, b, a], starts={3})
    assert flags == [None, None, 1, None, None, 1, None]


def _trained(n_situations, merge_below, seed=0):
    train = switching_linear_system(n=2400, n_regimes=2, seed=seed)
    ident = DynamicsIdentifier(
        train.X.shape[1], train.n_inputs, hazard_lambda=60.0, warmup=100, refit_every=1200,
        refit_min=800, max_situations=6, n_situations=n_situations, merge_below=merge_below,
        seed=0,
    )  # fmt: skip
    feed_stream(ident, train.X, train.episodes)
    ident.set_training(False)
    return ident, train


def _near_duplicates(n=1800, seed=0):
    """Three regimes of y = B^T z + c_k + e: c_0 and c_1 0.05 noise sd apart, c_2 far."""
    rng = np.random.default_rng(seed)
    labels = np.repeat(rng.permutation(np.arange(n // 60) % 3), 60)
    Z = rng.normal(size=(n, 2))
    c = np.array([[0.0, 0.0], [0.01, 0.0], [1.0, 0.0]])
    Y = Z @ np.array([[0.5, -0.2], [0.1, 0.3]]) + c[labels] + 0.2 * rng.normal(size=(n, 2))
    return np.hstack([Z, Y]), labels, np.arange(n) // 600


def test_merging_joins_regimes_the_filter_cannot_tell_apart_and_keeps_the_rest():
    from sa_agents.situation.regression import MatrixNormalInverseWishart

    X, labels, ep = _near_duplicates()
    kw = {"hazard_lambda": 60.0, "warmup": 100, "seed": 0}
    keep = DynamicsIdentifier(4, 2, merge_below=0.0, **kw)
    merge = DynamicsIdentifier(4, 2, merge_below=0.5, **kw)
    for ident in (keep, merge):
        ident.prior = MatrixNormalInverseWishart.from_data(X, 2, strength=20.0)
    fit = keep._em(X, ep, 3, labels)  # EM started from the truth keeps 3 regimes
    S = regime_separation(fit.library.loglik(X), fit.responsibilities)
    assert S[0, 1] < 0.5 < min(S[0, 2], S[1, 2])
    assert len(keep._merge_close(X, ep, fit).library) == 3  # merge_below=0: never
    joined = merge._merge_close(X, ep, fit)
    assert len(joined.library) == 2
    # the merged regime holds the rows of the two near duplicates, the other one regime 2
    far = int(np.argmax(joined.library.biases()[:, 0]))
    assert np.mean((joined.labels == far) == (labels == 2)) >= 0.99


def test_map_labels_is_viterbi_over_the_filters_chain_and_annotates_a_whole_dataset():
    ident, _ = _trained(None, 2.0)
    test = switching_linear_system(n=600, n_regimes=2, seed=5)
    X, ep = test.X, test.episodes
    lib = ident.library
    L = np.column_stack([lib.loglik(X), lib.prior_loglik(X)])
    want = viterbi(L, sticky_transition(len(lib) + 1, 1 / 60.0), np.r_[True, ep[1:] != ep[:-1]])
    want = np.where(want == len(lib), -1, want)
    ids = ident.map_labels(X, ep)
    np.testing.assert_array_equal(ids, want)
    # the MAP path recovers the regimes up to naming, and the changes are its switches
    agree = max(np.mean(ids == test.labels), np.mean(ids == 1 - test.labels))
    assert agree >= 0.97
    cps = ident.segment(X, ep)
    assert cps == [t for t in range(1, len(X)) if ids[t] != ids[t - 1] and ep[t] == ep[t - 1]]
    # a whole dataset labelled by segmentation: ids = map_labels, symbols = symbol_of(id)
    ds = TransitionDataset.from_arrays({
        "states": X[:, :2], "actions": X[:, 2:4], "next_states": X[:, 4:],
        "symbols": np.zeros((len(X), 0)), "situation_ids": np.full(len(X), -1),
        "latents": test.labels, "episodes": ep,
    })  # fmt: skip
    feat = lambda s, a, s2: np.concatenate([s, a, s2])  # noqa: E731 (the rows are x itself)
    out, _ = annotate_situations(ds, None, ident, feat, labels="segment")
    np.testing.assert_array_equal(out.situation_ids, ids)
    np.testing.assert_array_equal(out.symbols, np.array([ident.symbol_of(k) for k in ids]))
    np.testing.assert_array_equal(out.states, ds.states)
    with pytest.raises(ValueError, match="labels must be"):
        annotate_situations(ds, None, ident, feat, labels="smoothed")
    with pytest.raises(ValueError, match="shape"):
        ident.map_labels(X[:, :3])
    bad = X.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ident.map_labels(bad)


def test_segment_labels_need_an_identifier_that_can_segment():
    from sa_agents.situation.identifier import SituationIdentifier

    ds = TransitionDataset.from_arrays({
        "states": np.zeros((3, 2)), "actions": np.zeros((3, 2)), "next_states": np.zeros((3, 2)),
        "symbols": np.zeros((3, 0)), "situation_ids": np.full(3, -1), "latents": np.zeros(3, int),
        "episodes": np.zeros(3, int),
    })  # fmt: skip
    feat = lambda s, a, s2: np.concatenate([s, a, s2])  # noqa: E731
    with pytest.raises(ValueError, match="offline segmentation"):
        annotate_situations(ds, None, SituationIdentifier(6), feat, labels="segment")
    # before its prior exists a dynamics identifier labels nothing
    fresh = DynamicsIdentifier(6, 4, warmup=100)
    out, _ = annotate_situations(ds, None, fresh, feat, labels="segment")
    np.testing.assert_array_equal(out.situation_ids, [-1, -1, -1])
    assert out.symbols.shape == (3, 8) and not out.symbols.any()


def test_new_settings_round_trip_and_files_without_them_load_with_the_defaults(tmp_path):
    import json

    from sa_agents.util import save_npz_atomic

    ident, _ = _trained(None, 2.0)
    ident.config = ident.config.replace(confirm_prob=0.9)
    ident.config = ident.config.replace(em_windows=[7, 31])
    back = DynamicsIdentifier.load(ident.save(tmp_path / "new.npz"))
    assert back.config == ident.config
    assert (back.config.merge_below, back.config.confirm_prob) == (2.0, 0.9)
    # a file written before these settings existed: same format and version, defaults
    with np.load(tmp_path / "new.npz") as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(arrays.pop("__header__").tobytes())
    for k in ("em_windows", "merge_below", "confirm_prob"):
        del header["config"][k]
    old = DynamicsIdentifier.load(save_npz_atomic(tmp_path / "old.npz", header, arrays))
    assert (old.config.em_windows, old.config.merge_below) == ((7,), 0.0)
    assert old.config.confirm_prob == 0.0 and len(old) == len(ident)
    header["config"]["confirm_prob"] = 1.5  # corrupt: a clear error naming the file
    with pytest.raises(ValueError, match="not a valid dynamics identifier file.*confirm_prob"):
        DynamicsIdentifier.load(save_npz_atomic(tmp_path / "bad.npz", header, arrays))
