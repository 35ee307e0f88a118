"""Behaviour of ``sa_agents.situation.oracle`` that the mutation run of that module found
unpinned: the switch rate and identification lags on hand-worked label sequences, the fitted
label models against the closed-form MNIW posterior, the per-label Student-t scores against
scipy, the forward filter against a hand-written 2-state recursion, the indicator matrix,
every value and key of the ceiling report, and the exact error messages.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.stats import multivariate_t

from sa_agents.situation.oracle import (
    OracleDynamicsIdentifier,
    ceiling_report,
    fit_oracle,
    oracle_identifier,
    steps_to_identify,
    switch_rate,
)

# ---------------------------------------------------------------------------- data

LABELS = (3, 7)  # label values that are not entry indices


def _rows_1d(labels, z, rng, noise=0.05):
    """Rows ``[z, y]``: label 3 follows ``y = z``, label 7 ``y = -z + 0.5``."""
    labels, z = np.asarray(labels), np.asarray(z, dtype=float)
    y = np.where(labels == 3, z, -z + 0.5) + noise * rng.normal(size=len(z))
    return np.column_stack([z, y])


def _train_1d():
    """Four episodes of 12 rows: 2 within-episode switches, 1 more across episodes."""
    rng = np.random.default_rng(0)
    labels = np.array([3] * 6 + [7] * 6 + [7] * 12 + [3] * 12 + [3] * 6 + [7] * 6)
    episodes = np.repeat(np.arange(4), 12)
    z = rng.uniform(-1.0, 1.0, len(labels))
    return _rows_1d(labels, z, rng), labels, episodes


def _rows_2d(labels, rng):
    """Rows ``[s0, s1, y0, y1]``: ``y = s + offset(label) + noise`` (q = 2, n_inputs = 2)."""
    labels = np.asarray(labels)
    s = rng.uniform(-1.0, 1.0, size=(len(labels), 2))
    off = np.where((labels == 3)[:, None], [0.1, -0.2], [-0.3, 0.4])
    return np.hstack([s, s + off + rng.normal(size=s.shape) * [0.02, 0.05]])


def _forward_2state(L, h, starts):
    """The sticky forward filter of two states written out: (post, pred, log evidence)."""
    A = np.array([[1.0 - h, h], [h, 1.0 - h]])
    post, pred = np.zeros(L.shape), np.zeros(L.shape)
    ev = 0.0
    for t in range(len(L)):
        prior = np.array([0.5, 0.5]) if t == 0 or starts[t] else post[t - 1] @ A
        m = L[t].max()
        joint = prior * np.exp(L[t] - m)
        ev += np.log(joint.sum()) + m
        pred[t], post[t] = prior, joint / joint.sum()
    return post, pred, ev


def _lags_reference(ids, labels, episodes):
    """Identification lag of each within-episode switch, by scanning its segment."""
    out = []
    for t in range(1, len(labels)):
        if labels[t] == labels[t - 1] or episodes[t] != episodes[t - 1]:
            continue
        end = t
        while end < len(labels) and labels[end] == labels[t] and episodes[end] == episodes[t]:
            end += 1
        hits = [s for s in range(t, end) if ids[s] == labels[t]]
        out.append(float(hits[0] - t) if hits else np.nan)
    return np.array(out)


def _closed_form_posterior(X, n_inputs, strength, rows):
    """The MNIW prior of ``from_data`` (pooled ridge fit, g-prior) updated with ``rows``."""
    Z = np.hstack([X[:, :n_inputs], np.ones((len(X), 1))])
    Y = X[:, n_inputs:]
    n, q = len(X), Y.shape[1]
    G = Z.T @ Z / n
    Gr = G + 1e-3 * np.mean(np.diag(G)) * np.eye(Z.shape[1])
    M0 = np.linalg.solve(Gr, Z.T @ Y / n)
    nu0 = 3.0 * q + 1.0
    Psi0 = np.diag(np.mean((Y - Z @ M0) ** 2, axis=0) + 1e-6) * (nu0 - q - 1)
    P0 = strength * Gr  # V0^-1
    Zr = np.hstack([rows[:, :n_inputs], np.ones((len(rows), 1))])
    Yr = rows[:, n_inputs:]
    Pn = P0 + Zr.T @ Zr
    Mn = np.linalg.solve(Pn, P0 @ M0 + Zr.T @ Yr)
    Psin = Psi0 + Yr.T @ Yr + M0.T @ P0 @ M0 - Mn.T @ Pn @ Mn
    return Mn, np.linalg.inv(Pn), nu0 + len(rows), Psin


def raises_exactly(msg):
    """``pytest.raises(ValueError)`` whose message is ``msg``, all of it."""
    return pytest.raises(ValueError, match="^" + re.escape(msg) + "$")


def _nmi(a, b):
    """Mutual information over the mean of the two entropies (1.0 when both are constant)."""
    n = len(a)
    pa = {u: np.mean(a == u) for u in set(a.tolist())}
    pb = {v: np.mean(b == v) for v in set(b.tolist())}
    mi = 0.0
    for u in pa:
        for v in pb:
            pj = np.mean((a == u) & (b == v))
            mi += pj * np.log(pj / (pa[u] * pb[v])) if pj > 0 else 0.0
    ha = -sum(p * np.log(p) for p in pa.values())
    hb = -sum(p * np.log(p) for p in pb.values())
    assert n > 0
    return 1.0 if ha == hb == 0.0 else 2.0 * mi / (ha + hb)


def _nmse(pred, Y, var):
    return float(np.mean(np.mean((pred - Y) ** 2, axis=0) / var))


# ---------------------------------------------------------------------------- switch_rate


@pytest.mark.parametrize(
    "labels, episodes, want",
    [
        ([0, 0, 0, 0, 1], None, 0.25),  # 1 change in 4 steps
        ([0, 1], None, 0.5),  # a single step that switches: 1/1, clipped to 0.5
        ([0, 1, 0], None, 0.5),  # 2/2 = 1 clipped to the upper bound 0.5
        ([0, 0, 0], None, 1e-3),  # no change: the lower bound
        ([3], None, 1e-3),  # no step at all
        ([0, 1, 2], [0, 1, 2], 1e-3),  # every step crosses an episode: no step within one
        ([0, 1, 1, 0, 0, 0, 0], [0, 0, 0, 1, 1, 1, 1], 0.2),  # the 1 -> 0 is a reset
        ([0, 1, 1, 0, 0, 0, 0], None, 2 / 6),
    ],
)
def test_switch_rate_on_hand_worked_sequences(labels, episodes, want):
    """switch_rate 4 (no episodes: n steps), 16 (episode comparison), 21, 22 (no step),
    33, 34, 40 (the clip to [1e-3, 0.5])."""
    assert switch_rate(np.array(labels), episodes) == pytest.approx(want, rel=1e-12, abs=0)


@pytest.mark.parametrize(
    "labels, episodes, msg",
    [
        ([], None, "labels must be a non-empty 1-D array, got shape (0,)"),
        ([[0, 1]], None, "labels must be a non-empty 1-D array, got shape (1, 2)"),
        ([0, 1, 1], [0, 0], "episodes must have the labels' shape (3,), got (2,)"),
    ],
)
def test_switch_rate_rejects_empty_or_mismatched_input(labels, episodes, msg):
    with raises_exactly(msg):
        switch_rate(np.array(labels), episodes)


# ---------------------------------------------------------------------------- steps_to_identify


@pytest.mark.parametrize(
    "labels, ids, episodes, want",
    [
        ([1, 1, 1], [0, 0, 0], None, []),  # no switch
        ([0, 0, 1, 1, 1, 0, 0], [0, 0, 0, 0, 1, 1, 0], None, [2.0, 1.0]),
        ([0, 0, 1], [0, 0, 1], None, [0.0]),  # a switch on the last step, identified
        ([0, 0, 1], [0, 0, 0], None, [np.nan]),  # ... and never identified
        ([0, 0, 1, 1, 0, 0], [0, 0, 0, 0, 1, 0], None, [np.nan, 1.0]),  # not in a later segment
        ([0, 1, 1, 1, 2, 2], [0, 0, 1, 1, 2, 2], [0, 0, 1, 1, 2, 2], [np.nan]),  # nor episode
        ([0, 1, 1, 1, 2, 2], [0, 0, 1, 1, 2, 2], None, [1.0, 0.0]),
    ],
)
def test_steps_to_identify_on_hand_worked_sequences(labels, ids, episodes, want):
    """steps_to_identify 35 (the search leaves the segment), 37 (runs past the end), 40 (an
    episode start inside the segment ends the search)."""
    lags = steps_to_identify(np.array(ids), np.array(labels), episodes)
    assert lags.dtype == np.float64 and lags.shape == (len(want),)
    np.testing.assert_array_equal(lags, want)


# ---------------------------------------------------------------------------- fit_oracle


@pytest.mark.parametrize("strength", [None, 3.0])
def test_fit_oracle_entries_are_the_closed_form_label_posteriors(strength):
    """fit_oracle 1 (default strength 1.0), 20 (strength reaches the prior)."""
    X, labels, episodes = _train_1d()
    kw = {} if strength is None else {"strength": strength}
    oracle = fit_oracle(X, labels, 1, episodes=episodes, **kw)
    s = 1.0 if strength is None else strength
    np.testing.assert_array_equal(oracle.labels, LABELS)
    assert len(oracle.library) == 2 and oracle.n_inputs == 1
    for entry, v in zip(oracle.library.entries, LABELS, strict=True):
        M, V, nu, Psi = _closed_form_posterior(X, 1, s, X[labels == v])
        np.testing.assert_allclose(entry.M, M, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(entry.V, V, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(entry.Psi, Psi, rtol=1e-9, atol=1e-12)
        assert entry.nu == nu
    M, V, nu, Psi = _closed_form_posterior(X, 1, s, X)
    np.testing.assert_allclose(oracle.pooled.M, M, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(oracle.pooled.Psi, Psi, rtol=1e-9, atol=1e-12)
    assert oracle.pooled.nu == nu


def test_fit_oracle_switch_prob_from_the_labels_within_episodes_or_as_given():
    """fit_oracle 29 (a given switch_prob is kept), 31, 33 (episodes reach switch_rate)."""
    X, labels, episodes = _train_1d()
    assert fit_oracle(X, labels, 1, episodes=episodes).switch_prob == pytest.approx(2 / 44)
    assert fit_oracle(X, labels, 1).switch_prob == pytest.approx(3 / 47)
    given = fit_oracle(X, labels, 1, episodes=episodes, switch_prob=0.2)
    assert given.switch_prob == 0.2
    np.testing.assert_allclose(given.transition, [[0.8, 0.2], [0.2, 0.8]])


def test_fit_oracle_error_messages():
    """fit_oracle 4, 8, 9 (the name in as_matrix's message)."""
    with raises_exactly("X must be 2-D, got shape (4,)"):
        fit_oracle(np.zeros(4), np.zeros(4), 1)
    X, labels, _ = _train_1d()
    with raises_exactly("labels must have length 48, got shape (47,)"):
        fit_oracle(X, labels[:-1], 1)


# ---------------------------------------------------------------------------- OracleIdentifier


def test_loglik_is_each_label_models_student_t_predictive():
    """The (T, K) scores against scipy's multivariate t (q = 2)."""
    rng = np.random.default_rng(1)
    labels = np.repeat([3, 7, 3, 7], 10)
    X = _rows_2d(labels, rng)
    oracle = fit_oracle(X, labels, 2)
    Xt = _rows_2d([3, 7, 7], rng)
    L = oracle.loglik(Xt)
    assert L.shape == (3, 2)
    for k, e in enumerate(oracle.library.entries):
        df = e.nu - 2 + 1.0
        for t, x in enumerate(Xt):
            z = np.append(x[:2], 1.0)
            dist = multivariate_t(loc=e.M.T @ z, shape=e.Psi * (1.0 + z @ e.V @ z) / df, df=df)
            assert L[t, k] == pytest.approx(dist.logpdf(x[2:]), rel=1e-10)


def test_filter_is_the_sticky_forward_recursion_with_episode_resets():
    """OracleIdentifier.filter 13, 16, 18 (episodes reset the belief), 25 (map_prob),
    26 (log_evidence); ids are label values."""
    X, labels, episodes = _train_1d()
    oracle = fit_oracle(X, labels, 1, switch_prob=0.1)
    rng = np.random.default_rng(2)
    tl = np.array([3, 3, 7, 7, 7, 3, 3, 7])
    te = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    Xt = _rows_1d(tl, [0.8, -0.6, 0.7, -0.9, 0.6, 0.9, -0.7, 0.8], rng)
    res = oracle.filter(Xt, episodes=te)
    L = oracle.loglik(Xt)
    starts = np.r_[True, te[1:] != te[:-1]]
    post, pred, ev = _forward_2state(L, 0.1, starts)
    np.testing.assert_allclose(res.posterior, post, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(res.predicted, pred, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(res.map_prob, post.max(axis=1), rtol=1e-12)
    assert res.log_evidence == pytest.approx(ev, rel=1e-10)
    np.testing.assert_array_equal(res.ids, np.array(LABELS)[post.argmax(axis=1)])
    np.testing.assert_array_equal(res.ids, tl)  # well separated: every step identified
    np.testing.assert_array_equal(res.predicted[4], [0.5, 0.5])  # the reset


@pytest.mark.parametrize("method", ["loglik", "filter", "predict"])
def test_row_width_is_checked_with_the_name_X(method):
    """loglik 3, 4, 8, 9; filter 3 (width checked before finiteness); predict 3, 4, 8, 9."""
    X, labels, _ = _train_1d()
    oracle = fit_oracle(X, labels, 1)
    bad = np.array([[0.1, 0.2, np.nan], [0.3, 0.4, 0.5]])
    with raises_exactly("X must have 2 columns, got shape (2, 3)"):
        getattr(oracle, method)(bad)


def test_predict_pooled_and_mixed_by_weights():
    """The pooled model's means, and the per-row mixture of the label models' means."""
    X, labels, _ = _train_1d()
    oracle = fit_oracle(X, labels, 1)
    Xt = np.array([[0.5, 0.0], [-1.0, 0.0], [0.25, 0.0]])
    Z = np.column_stack([Xt[:, 0], np.ones(3)])
    np.testing.assert_allclose(oracle.predict(Xt), Z @ oracle.pooled.M, rtol=1e-12)
    w = np.array([[1.0, 0.0], [0.25, 0.75], [0.5, 0.5]])
    m3, m7 = (Z @ e.M for e in oracle.library.entries)
    np.testing.assert_allclose(oracle.predict(Xt, w), w[:, :1] * m3 + w[:, 1:] * m7, rtol=1e-12)


def test_one_hot_indicator_and_unknown_labels():
    """one_hot 6 (a value between the fitted ones), 15, 16, 17 (the message)."""
    X, labels, _ = _train_1d()
    oracle = fit_oracle(X, labels, 1)
    out = oracle.one_hot(np.array([7, 3, 7]))
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, [[0.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    assert oracle.one_hot(np.array([], dtype=int)).shape == (0, 2)
    msg = "^labels outside those the oracle was fitted on$"
    for bad in ([5], [3, 9], [1]):
        with pytest.raises(ValueError, match=msg):
            oracle.one_hot(np.array(bad))


# ---------------------------------------------------------------------------- ceiling_report

KEYS = {
    "accuracy",
    "nmi",
    "steps_to_identify",
    "identified",
    "switches",
    "mse_pooled",
    "mse_filtered",
    "mse_true",
    "switch_prob",
    "conditions",
}


def _expected_report(oracle, test_X, test_labels, test_episodes, n_inputs, var=None):
    """The report from the fitted oracle's scores, with every step recomputed here."""
    T = len(test_X)
    ep = np.zeros(T, dtype=int) if test_episodes is None else np.asarray(test_episodes)
    starts = np.r_[True, ep[1:] != ep[:-1]]
    post, pred, _ = _forward_2state(oracle.loglik(test_X), oracle.switch_prob, starts)
    ids = np.array(LABELS)[post.argmax(axis=1)]
    Y = test_X[:, n_inputs:]
    var = Y.var(axis=0) if var is None else var
    Z = np.hstack([test_X[:, :n_inputs], np.ones((T, 1))])
    means = np.stack([Z @ e.M for e in oracle.library.entries], axis=1)  # (T, K, q)
    truth = np.array(
        [
            [float(v == lab) for v in LABELS] if lab in LABELS else p
            for lab, p in zip(test_labels, pred, strict=True)
        ]
    )
    lags = _lags_reference(ids, test_labels, ep)
    return (
        ids,
        lags,
        {
            "accuracy": float(np.mean(ids == test_labels)),
            "nmi": _nmi(ids, np.asarray(test_labels)),
            "mse_pooled": _nmse(Z @ oracle.pooled.M, Y, var),
            "mse_filtered": _nmse(np.einsum("nk,nkq->nq", pred, means), Y, var),
            "mse_true": _nmse(np.einsum("nk,nkq->nq", truth, means), Y, var),
            "switch_prob": oracle.switch_prob,
            "conditions": 2,
        },
    )


def _assert_report(rep, want):
    assert set(rep) == KEYS
    for k, v in want.items():
        assert rep[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k


def test_ceiling_report_values_with_train_and_test_episodes():
    """ceiling_report 5, 9 (train episodes), 10 (fit_kw), 25, 27 (test episodes reach the
    filter), 64, 67 (and the lags), 70 (the true one-hot), 98-100, 105, 106, 141-144."""
    X, labels, episodes = _train_1d()
    rng = np.random.default_rng(3)
    tl = np.array([3, 3, 3, 7, 7, 7, 3, 3, 3, 7, 7, 7])  # 7 -> 3 at the reset: no switch
    te = np.repeat([0, 1], 6)
    Xt = _rows_1d(tl, [0.8, -0.7, 0.9, -0.8, 0.7, -0.9, 0.6, -0.8, 0.9, -0.7, 0.8, -0.6], rng)
    rep = ceiling_report(
        X, labels, Xt, tl, 1, train_episodes=episodes, test_episodes=te, strength=3.0
    )
    oracle = fit_oracle(X, labels, 1, episodes=episodes, strength=3.0)
    ids, lags, want = _expected_report(oracle, Xt, tl, te, 1)
    assert rep["switch_prob"] == pytest.approx(2 / 44)
    assert rep["switches"] == 2 and isinstance(rep["switches"], int)
    assert rep["conditions"] == 2 and isinstance(rep["conditions"], int)
    assert np.isfinite(lags).all()
    assert rep["steps_to_identify"] == float(np.median(lags))
    assert rep["identified"] == 1.0
    _assert_report(rep, want)
    assert rep["mse_true"] < rep["mse_filtered"]  # the one-hot truth is not the belief


def test_ceiling_report_without_switches_has_no_lag_statistics():
    """ceiling_report 94, 101 (None, not NaN, when there is no switch)."""
    X, labels, _ = _train_1d()
    rng = np.random.default_rng(4)
    tl = np.array([3, 3, 3, 3])
    Xt = _rows_1d(tl, [0.8, -0.7, 0.9, -0.5], rng)
    rep = ceiling_report(X, labels, Xt, tl, 1)
    assert rep["switches"] == 0
    assert rep["steps_to_identify"] is None and rep["identified"] is None
    _assert_report(rep, _expected_report(fit_oracle(X, labels, 1), Xt, tl, None, 1)[2])


def test_ceiling_report_switch_never_identified():
    """ceiling_report 94 (no finite lag: None), 100 (identified 0.0, not None)."""
    X, labels, episodes = _train_1d()
    tl = np.array([3, 3, 3, 3, 7])
    Xt = np.array([[0.8, 0.8], [-0.7, -0.7], [0.9, 0.9], [-0.5, -0.5], [0.25, 0.25]])
    rep = ceiling_report(X, labels, Xt, tl, 1, train_episodes=episodes)
    assert rep["switches"] == 1
    assert rep["steps_to_identify"] is None and rep["identified"] == 0.0
    oracle = fit_oracle(X, labels, 1, episodes=episodes)
    ids, lags, want = _expected_report(oracle, Xt, tl, None, 1)
    np.testing.assert_array_equal(lags, [np.nan])
    _assert_report(rep, want)


def test_ceiling_report_label_unseen_in_training_takes_the_belief_as_truth():
    """ceiling_report 70, 77 (an unseen label's truth row is the predicted belief)."""
    X, labels, episodes = _train_1d()
    rng = np.random.default_rng(5)
    tl = np.array([3, 3, 9, 9, 7, 7])
    Xt = _rows_1d(np.where(tl == 9, 3, tl), [0.8, -0.7, 0.9, -0.8, 0.7, -0.9], rng)
    rep = ceiling_report(X, labels, Xt, tl, 1, train_episodes=episodes)
    oracle = fit_oracle(X, labels, 1, episodes=episodes)
    _assert_report(rep, _expected_report(oracle, Xt, tl, None, 1)[2])
    assert rep["conditions"] == 2 and np.isfinite(rep["mse_true"])


@pytest.mark.parametrize("prev", [[0, 1], (0, 1), [0.0, 1.0], np.array([0, 1], dtype=np.int32)])
def test_ceiling_report_normalises_by_the_variance_of_the_change(prev):
    """ceiling_report 38-42 (the indices as int64), 45-48 (valid indices accepted, 0 among
    them), 52-60 (per-target variance of y - x[prev], floored at 1e-12 only)."""
    rng = np.random.default_rng(6)
    labels = np.repeat([3, 7, 3, 7], 10)
    X = _rows_2d(labels, rng)
    tl = np.array([3, 3, 3, 7, 7, 7, 3, 3])
    Xt = _rows_2d(tl, rng)
    rep = ceiling_report(X, labels, Xt, tl, 2, target_previous=prev)
    var = (Xt[:, 2:] - Xt[:, :2]).var(axis=0)
    assert var.max() < 0.2 and abs(var[0] - var[1]) > 0.005  # small and unequal
    oracle = fit_oracle(X, labels, 2)
    _assert_report(rep, _expected_report(oracle, Xt, tl, None, 2, var=var)[2])


@pytest.mark.parametrize(
    "prev",
    [[-1, 0], [0, 1, 0], [0, 2], [[0, 1]], [2, 3], [0.5, 1], [0, 1.9], ["0", "1"], [True, False]],
)
def test_ceiling_report_rejects_target_previous_outside_the_inputs(prev):
    """ceiling_report 43 (a negative index), 44 (a wrong length), 49 (index n_inputs),
    50, 51 (the message)."""
    rng = np.random.default_rng(7)
    labels = np.repeat([3, 7], 10)
    X = _rows_2d(labels, rng)
    msg = "target_previous must hold 2 input column indices"
    with raises_exactly(msg):
        ceiling_report(X, labels, X[:6], labels[:6], 2, target_previous=prev)


def test_ceiling_report_checks_test_rows_by_name():
    """ceiling_report 13 (width against the oracle's), 14, 18, 19, 20 (the name test_X)."""
    X, labels, _ = _train_1d()
    with raises_exactly("test_X must have 2 columns, got shape (3, 3)"):
        ceiling_report(X, labels, np.zeros((3, 3)), np.array([3, 3, 7]), 1)
    with raises_exactly("test_X must be 2-D, got shape (3,)"):
        ceiling_report(X, labels, np.zeros(3), np.array([3, 3, 7]), 1)


# ---------------------------------------------------------------------------- oracle_identifier


def test_oracle_identifier_checks_rows_and_uses_the_preset_prior_strength():
    """oracle_identifier 3, 4, 8, 9 (the width check and its name), 59 (prior_strength)."""
    X, labels, _ = _train_1d()
    with raises_exactly("X must have 2 columns, got shape (48, 3)"):
        oracle_identifier(np.hstack([X, X[:, :1]]), labels, 2, 1)
    ident = oracle_identifier(X, labels, 2, 1, prior_strength=2.0)
    assert isinstance(ident, OracleDynamicsIdentifier)
    M, V, _, _ = _closed_form_posterior(X, 1, 2.0, X[:0])
    np.testing.assert_allclose(ident.prior.M, M, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ident.prior.V, V, rtol=1e-9, atol=1e-12)
    assert not ident.training and ident.library.frozen and len(ident) == 2
    ident.set_training(True)
    assert not ident.training and ident.library.frozen


def test_oracle_identifier_refuses_a_training_setting():
    """oracle_identifier 50: it is frozen by construction, so ``training`` is not a setting
    (it collides with the frozen constructor's own ``training=False``)."""
    X, labels, _ = _train_1d()
    with pytest.raises(TypeError, match="multiple values for keyword argument 'training'"):
        oracle_identifier(X, labels, 2, 1, training=True)
