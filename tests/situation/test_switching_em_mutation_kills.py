"""Behaviour of ``sa_agents.situation.switching_em`` that its mutation run found unpinned.

Independent references: ``_gaussian_loglik`` against ``scipy.stats.multivariate_normal``;
``_m_step`` against a weighted least squares in plain numpy (one row per (step, regime) pair,
weighted by the responsibility, with the ridge as extra rows: tied and untied slopes, free
inputs, the covariance prior); whole EM iterations of ``fit_switching_regression`` against a
reference EM whose E-step enumerates every regime path of a 6-step, 2-regime problem (no
forward-backward recursion at all); the BIC parameter count by hand;
``smoothed_residual_labels``' smoothed residuals against a loop over windows;
``select_regimes``' choice on hand-made BIC tables (a stub fit). Mutant numbers refer to
``x_<function>__mutmut_N``.
"""

from __future__ import annotations

import itertools
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.cluster.vq import kmeans2 as real_kmeans2
from scipy.stats import multivariate_normal

from sa_agents.situation import switching_em as swem
from sa_agents.situation.hmm import sticky_transition
from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW
from sa_agents.situation.switching_em import (
    _gaussian_loglik,
    _m_step,
    fit_switching_regression,
    select_regimes,
    smoothed_residual_labels,
)


def _raises(message: str):
    """``pytest.raises(ValueError)`` matching the whole ``message`` exactly."""
    return pytest.raises(ValueError, match="^" + re.escape(message) + "$")


# --- references ------------------------------------------------------------------------------


def _ref_m_step(Z, Y, gamma, tied, ridge, prior_scatter, prior_n, free=()):
    """Weighted least squares over one row per (step, regime), weight ``gamma[t, k]``, the
    ridge as ``sqrt(reg) * I`` rows; covariances from the weighted residual scatter plus the
    prior scatter over (regime weight + prior rows)."""
    n, p = Z.shape
    K, q = gamma.shape[1], Y.shape[1]
    coefs = np.zeros((K, p, q))
    if tied:
        ps = p - 1
        cols = list(free) + [ps]
        m = len(cols)
        rows, targets = [], []
        for t in range(n):
            for k in range(K):
                w = math.sqrt(gamma[t, k])
                row = np.zeros(ps + K * m)
                row[:ps] = Z[t, :ps]
                row[ps + k * m : ps + (k + 1) * m] = Z[t, cols]
                rows.append(w * row)
                targets.append(w * Y[t])
        reg = ridge * np.mean(np.sum(Z[:, :ps] ** 2, axis=0))
        A = np.vstack([np.array(rows), math.sqrt(reg) * np.eye(ps + K * m)])
        b = np.vstack([np.array(targets), np.zeros((ps + K * m, q))])
        theta = np.linalg.lstsq(A, b, rcond=None)[0]
        for k in range(K):
            coefs[k, :ps] = theta[:ps]
            own = theta[ps + k * m : ps + (k + 1) * m]
            for j, c in enumerate(cols):
                coefs[k, c] += own[j]
    else:
        for k in range(K):
            w = np.sqrt(gamma[:, k])[:, None]
            reg = ridge * np.mean(np.sum(gamma[:, k : k + 1] * Z**2, axis=0))
            A = np.vstack([w * Z, math.sqrt(reg) * np.eye(p)])
            b = np.vstack([w * Y, np.zeros((p, q))])
            coefs[k] = np.linalg.lstsq(A, b, rcond=None)[0]
    covs = np.zeros((K, q, q))
    for k in range(K):
        S = np.array(prior_scatter, dtype=float).copy()
        for t in range(n):
            r = Y[t] - Z[t] @ coefs[k]
            S += gamma[t, k] * np.outer(r, r)
        covs[k] = S / (gamma[:, k].sum() + prior_n)
    return coefs, covs


def _ref_loglik(Z, Y, coefs, covs):
    return np.column_stack(
        [
            multivariate_normal(np.zeros(Y.shape[1]), c).logpdf(Y - Z @ b)
            for b, c in zip(coefs, covs, strict=True)
        ]
    ).reshape(len(Y), len(coefs))


def _ref_smoother(L, A, pi, starts):
    """Posterior marginals, expected within-episode transition counts and log evidence by
    summing over every regime path (tiny problems only)."""
    n, K = L.shape
    lik = np.exp(L)
    gamma = np.zeros((n, K))
    xi = np.zeros((K, K))
    total = 0.0
    for path in itertools.product(range(K), repeat=n):
        w = 1.0
        for t, k in enumerate(path):
            w *= (pi[k] if starts[t] else A[path[t - 1], k]) * lik[t, k]
        total += w
        for t, k in enumerate(path):
            gamma[t, k] += w
            if t and not starts[t]:
                xi[path[t - 1], k] += w
    return gamma / total, xi / total, math.log(total)


def _ref_em(X, n_inputs, K, init_labels, episodes, iterations, free=(), tied=True):
    """The EM of the module's docstring with its documented defaults (switch_prob 0.03,
    stickiness 100, ridge 1e-3, prior from_data(strength=1), covariance prior worth 2q rows
    of its expected noise), written independently."""
    Z = np.hstack([X[:, :n_inputs], np.ones((len(X), 1))])
    Y = X[:, n_inputs:]
    n, q = Y.shape
    prior = MNIW.from_data(X, n_inputs, strength=1.0)
    noise0 = prior.Psi / (prior.nu - q - 1.0)
    prior_n = 2.0 * q
    if episodes is None:
        starts = np.r_[True, np.zeros(n - 1, bool)]
    else:
        starts = np.r_[True, np.asarray(episodes)[1:] != np.asarray(episodes)[:-1]]
    gamma = np.full((n, K), 0.02 / K)
    gamma[np.arange(n), init_labels] += 0.98
    A = np.full((K, K), 0.03 / (K - 1))
    np.fill_diagonal(A, 0.97)
    pi = np.full(K, 1.0 / K)
    ll = -np.inf
    for _ in range(iterations):
        coefs, covs = _ref_m_step(Z, Y, gamma, tied, 1e-3, prior_n * noise0, prior_n, free)
        L = _ref_loglik(Z, Y, coefs, covs)
        gamma, xi, ll = _ref_smoother(L, A, pi, starts)
        counts = xi + 100.0 * np.eye(K) + 1.0
        A = counts / counts.sum(axis=1, keepdims=True)
        pi = (gamma[starts].sum(axis=0) + 1.0) / (starts.sum() + K)
    coefs, covs = _ref_m_step(Z, Y, gamma, tied, 1e-3, prior_n * noise0, prior_n, free)
    entries = []
    for k in range(K):
        w = gamma[:, k]
        V = np.linalg.inv(np.linalg.inv(prior.V) + Z.T @ (w[:, None] * Z))
        nu = prior.nu + w.sum()
        entries.append((coefs[k], V, nu, covs[k] * (nu - q - 1.0)))
    return SimpleNamespace(
        gamma=gamma, A=A, ll=ll, entries=entries, prior=prior, supports=gamma.sum(axis=0)
    )


def _six_steps():
    """6 rows of (u, y1, y2): slope [0.8, -0.5] on u, intercepts (0, 0) then (1.5, -1)."""
    rng = np.random.default_rng(3)
    u = rng.normal(size=6)
    off = np.array([[0.0, 0.0]] * 3 + [[1.5, -1.0]] * 3)
    y = np.outer(u, [0.8, -0.5]) + off + 0.3 * rng.normal(size=(6, 2))
    return np.column_stack([u, y])


def _assert_matches_reference(fit, ref, n_params, n):
    np.testing.assert_allclose(fit.responsibilities, ref.gamma, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(fit.transition, ref.A, rtol=1e-9)
    assert fit.log_likelihood == pytest.approx(ref.ll, rel=1e-10)
    assert fit.bic == pytest.approx(-2 * ref.ll + n_params * math.log(n), rel=1e-10)
    lib = fit.library
    np.testing.assert_allclose(lib.prior.V, ref.prior.V, rtol=1e-12)
    np.testing.assert_allclose(lib.prior.Psi, ref.prior.Psi, rtol=1e-12)
    np.testing.assert_allclose(lib.supports, ref.supports, rtol=1e-9)
    assert len(lib.entries) == len(ref.entries)
    for e, (M, V, nu, Psi) in zip(lib.entries, ref.entries, strict=True):
        np.testing.assert_allclose(e.M, M, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(e.V, V, rtol=1e-9, atol=1e-12)
        assert e.nu == pytest.approx(nu, rel=1e-12)
        np.testing.assert_allclose(e.Psi, Psi, rtol=1e-7, atol=1e-10)


def _episodic(n_episodes=6, length=4, seed=1):
    """Episodes of ``length`` rows of (u, y1, y2), the regime alternating by episode (its
    intercept (0, 0) or (1.2, -0.8)); shared slopes [0.8, -0.5]."""
    rng = np.random.default_rng(seed)
    n = n_episodes * length
    u = rng.normal(size=n)
    ep = np.repeat(np.arange(n_episodes), length)
    regime = ep % 2
    off = np.array([[0.0, 0.0], [1.2, -0.8]])[regime]
    y = np.outer(u, [0.8, -0.5]) + off + 0.3 * rng.normal(size=(n, 2))
    return np.column_stack([u, y]), ep, regime


# --- _gaussian_loglik ------------------------------------------------------------------------


def test_gaussian_loglik_matches_scipy_multivariate_normal():
    """_gaussian_loglik 14, 15, 18, 27, 28, 29, 31, 32 (every term of the log density, q=3)."""
    rng = np.random.default_rng(0)
    Z = np.column_stack([rng.normal(size=(5, 2)), np.ones(5)])
    Y = rng.normal(size=(5, 3))
    coefs = rng.normal(size=(2, 3, 3))
    B = rng.normal(size=(2, 3, 3))
    covs = B @ np.transpose(B, (0, 2, 1)) + 0.5 * np.eye(3)
    out = _gaussian_loglik(Z, Y, coefs, covs)
    want = np.column_stack(
        [
            [multivariate_normal(Z[t] @ coefs[k], covs[k]).logpdf(Y[t]) for t in range(5)]
            for k in range(2)
        ]
    )
    assert out.shape == (5, 2)
    np.testing.assert_allclose(out, want, rtol=1e-12)


# --- _m_step ---------------------------------------------------------------------------------


def _m_step_case(n=6, n_inputs=3, K=2, seed=0):
    """Small inputs (so the mean diagonal of the Gram matrices is below 1: the ridge floor
    is then visible), responsibilities that sum to 1 per row with some exact zeros."""
    rng = np.random.default_rng(seed)
    Z = np.column_stack([0.2 * rng.normal(size=(n, n_inputs)), np.ones(n)])
    Y = rng.normal(size=(n, 2))
    gamma = rng.dirichlet(np.ones(K), size=n)
    gamma[0] = 0.0
    gamma[0, 0] = 1.0
    gamma[1] = 0.0
    gamma[1, K - 1] = 1.0
    B = rng.normal(size=(2, 2))
    return Z, Y, gamma, B @ B.T + 0.1 * np.eye(2)


@pytest.mark.parametrize("free", [(), (1,), (0, 2)])
def test_m_step_tied_slopes_is_the_weighted_least_squares_with_per_regime_free_columns(free):
    """_m_step 11 (free inputs cast), 49 (block slices), 56 (weights), 61, 69 (ridge scale and
    floor: mean diagonal of the shared Gram below 1), 71 (ridge sign), 90, 91, 92, 93 (free
    slopes = shared + own, two free inputs)."""
    Z, Y, gamma, scatter = _m_step_case()
    assert np.mean(np.sum(Z[:, :-1] ** 2, axis=0)) < 1.0
    coefs, covs = _m_step(Z, Y, gamma, True, 0.1, scatter, 3.0, free)
    want_c, want_s = _ref_m_step(Z, Y, gamma, True, 0.1, scatter, 3.0, free)
    assert coefs.shape == (2, 4, 2) and covs.shape == (2, 2, 2)
    np.testing.assert_allclose(coefs, want_c, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(covs, want_s, rtol=1e-9, atol=1e-12)
    fixed = [j for j in range(3) if j not in free]
    for j in fixed:  # the slopes of the other inputs are shared
        np.testing.assert_array_equal(coefs[0, j], coefs[1, j])


def test_m_step_untied_slopes_is_one_weighted_least_squares_per_regime():
    """_m_step 105, 113 (ridge scale and floor: mean diagonal of each weighted Gram below 1),
    119 (ridge sign)."""
    Z, Y, gamma, scatter = _m_step_case(n=5, K=3, seed=1)
    for k in range(3):
        assert np.mean(np.sum(gamma[:, k : k + 1] * Z**2, axis=0)) < 1.0
    coefs, covs = _m_step(Z, Y, gamma, False, 0.1, scatter, 3.0)
    want_c, want_s = _ref_m_step(Z, Y, gamma, False, 0.1, scatter, 3.0)
    np.testing.assert_allclose(coefs, want_c, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(covs, want_s, rtol=1e-9, atol=1e-12)


def test_m_step_a_regime_with_no_weight_and_no_prior_rows_gets_the_scatter_over_1e_minus_12():
    """_m_step 6: the regime weight is padded by +1e-12 (not -1e-12), so an empty regime with
    no prior rows gets a huge positive covariance, not a negative one."""
    Z, Y, gamma, _ = _m_step_case()
    gamma[:, 0], gamma[:, 1] = 1.0, 0.0
    _, covs = _m_step(Z, Y, gamma, True, 1e-3, np.eye(2), 0.0)
    np.testing.assert_allclose(covs[1], 1e12 * np.eye(2), rtol=1e-9)


# --- fit_switching_regression: whole EM iterations against the reference ---------------------

#: BIC parameters of a tied 2-regime fit with one input and q = 2: shared slopes 1*2, per
#: regime intercepts 2*2 and covariances 2*3, transitions 2*1 and initial probabilities 1
TIED_PARAMS = 2 + 4 + 6 + 2 + 1


@pytest.mark.parametrize("episodes", [None, np.array([0, 0, 0, 1, 1, 1])])
@pytest.mark.parametrize("iterations", [1, 2])
def test_fit_with_default_settings_matches_a_path_enumerating_reference_em(episodes, iterations):
    """Defaults tied_slopes 1, stickiness 3, ridge 6, the default prior 35, 36, its noise
    38, 39, 40, 41 worth 2q rows 43, 44; initial responsibilities 70, 74, 75, 76; the loop
    runs exactly ``iterations`` E-steps 95, 97; tied M-step 106, 180; episode starts 131;
    learned initial distribution 132, 136, 152, 155, 162; transition pseudo-count 142; the
    BIC count 215, 261-265; _entry 23, 26, 27, 28 (its V and Psi)."""
    X = _six_steps()
    init = np.array([0, 0, 1, 1, 1, 0])
    fit = fit_switching_regression(
        X, 1, 2, episodes=episodes, init_labels=init, iterations=iterations, tol=0.0
    )
    ref = _ref_em(X, 1, 2, init, episodes, iterations)
    assert fit.iterations == iterations
    _assert_matches_reference(fit, ref, TIED_PARAMS, 6)


def test_fit_with_free_inputs_matches_the_reference_em():
    """fit_switching_regression 118, 192 (free inputs reach both M-steps) and the BIC count
    of free slopes (one per extra regime and output): 2 + 1*1*2 more parameters."""
    X = _six_steps()
    ep = np.array([0, 0, 0, 1, 1, 1])
    init = np.array([0, 0, 1, 1, 1, 0])
    fit = fit_switching_regression(
        X, 1, 2, episodes=ep, init_labels=init, iterations=2, tol=0.0, free_inputs=(0,)
    )
    ref = _ref_em(X, 1, 2, init, ep, 2, free=(0,))
    _assert_matches_reference(fit, ref, TIED_PARAMS + 2, 6)
    assert not np.allclose(fit.library.entries[0].M[0], fit.library.entries[1].M[0])


def test_fit_with_untied_slopes_matches_the_reference_em():
    """fit_switching_regression 216 (untied BIC count: K slope matrices) and the untied
    M-step through the public API."""
    X = _six_steps()
    ep = np.array([0, 0, 0, 1, 1, 1])
    init = np.array([0, 0, 1, 1, 1, 0])
    fit = fit_switching_regression(
        X, 1, 2, episodes=ep, init_labels=init, iterations=2, tol=0.0, tied_slopes=False
    )
    ref = _ref_em(X, 1, 2, init, ep, 2, tied=False)
    _assert_matches_reference(fit, ref, TIED_PARAMS + 2, 6)


@pytest.mark.parametrize(
    "tied, n_params",
    [
        # shared slopes (3 + 2 free * 2 extra regimes) * 2 outputs = 14, intercepts 3*2,
        # covariances 3*3, transitions 3*2, initial 2
        (True, 14 + 6 + 9 + 6 + 2),
        # slopes 3 regimes * 3 inputs * 2 outputs = 18, then as above
        (False, 18 + 6 + 9 + 6 + 2),
    ],
)
def test_bic_counts_parameters_by_hand_for_three_regimes_three_inputs(tied, n_params):
    """fit_switching_regression 215, 216 (tied or untied count), 217-229 (slope counts),
    231-246 (the other terms), 261-265 (BIC = -2 ll + n_params log n)."""
    rng = np.random.default_rng(4)
    X = np.column_stack([rng.normal(size=(12, 3)), rng.normal(size=(12, 2))])
    init = np.arange(12) % 3
    fit = fit_switching_regression(
        X, 3, 3, init_labels=init, iterations=1, tied_slopes=tied, free_inputs=(0, 2)
    )
    assert math.isfinite(fit.log_likelihood) and fit.log_likelihood != 0.0
    assert fit.bic == pytest.approx(-2 * fit.log_likelihood + n_params * math.log(12), rel=1e-12)


# --- fit_switching_regression: defaults, loop control, errors --------------------------------


def test_fit_runs_30_iterations_by_default_when_tol_never_stops_it():
    """fit_switching_regression 4 (iterations=30), 171 (``<``: with tol 0 even an unchanged
    likelihood, reached here after 8 iterations, does not stop the loop)."""
    X, ep, _ = _episodic()
    fit = fit_switching_regression(X, 1, 2, episodes=ep, tol=0.0)
    assert fit.iterations == 30


def test_default_tol_stops_at_the_first_relative_change_below_1e_minus_4():
    """fit_switching_regression 5 (tol=1e-4), 170 (the change is ll - prev_ll), 172 (relative
    to |ll|): the relative changes of this path are inf, 0.13, 6.4e-4, 2.2e-6, so the
    default stops after 4 iterations (1e-4 * |ll| = 1.03e-3 > |change| = 2.28e-5 there)."""
    X, ep, _ = _episodic()
    lls = [
        fit_switching_regression(X, 1, 2, episodes=ep, iterations=j, tol=0.0).log_likelihood
        for j in range(1, 6)
    ]
    change = np.abs(np.diff(lls)) / np.abs(lls[1:])
    assert change[1] > 5e-4 and change[2] < 1e-5  # iteration 3 goes on, 4 stops, by far
    fit = fit_switching_regression(X, 1, 2, episodes=ep)
    assert fit.iterations == 4
    assert fit.log_likelihood == pytest.approx(lls[3], rel=1e-12)


def test_one_regime_stops_after_its_likelihood_repeats_but_not_with_tol_zero():
    """fit_switching_regression 170, 171: one regime gives the same likelihood every
    iteration; the default tol stops at the second, tol 0 runs them all."""
    X, _, _ = _episodic()
    assert fit_switching_regression(X, 1, 1).iterations == 2
    assert fit_switching_regression(X, 1, 1, tol=0.0, iterations=5).iterations == 5


def test_zero_iterations_returns_the_initial_state():
    """fit_switching_regression 70, 74, 75, 76 (initial responsibilities 0.98 one-hot + 0.02/K),
    91 (log likelihood starts at -inf), 92 (iteration count starts at 0), 95 (no loop)."""
    X, ep, _ = _episodic()
    init = np.arange(len(X)) % 3
    fit = fit_switching_regression(X, 1, 3, episodes=ep, init_labels=init, iterations=0)
    assert fit.iterations == 0
    assert fit.log_likelihood == -np.inf and fit.bic == np.inf
    want = np.full((len(X), 3), 0.02 / 3)
    want[np.arange(len(X)), init] += 0.98
    np.testing.assert_allclose(fit.responsibilities, want, rtol=1e-15)
    np.testing.assert_array_equal(fit.transition, sticky_transition(3, 0.03))


def test_default_initialization_is_smoothed_residual_labels_with_episodes_and_seed():
    """fit_switching_regression 7 (seed=0), 55 (n_inputs), 57, 62 (episodes), 63 (seed) reach
    smoothed_residual_labels: seeds 0 and 3 give permuted labels here, the episodes change
    them, and on the small inputs of the residual case regressing on every column would."""
    X, ep, _ = _episodic()
    lab0 = smoothed_residual_labels(X, 1, 2, ep, seed=0)
    lab3 = smoothed_residual_labels(X, 1, 2, ep, seed=3)
    assert not np.array_equal(lab0, lab3)
    assert not np.array_equal(lab0, smoothed_residual_labels(X, 1, 2, None, seed=0))
    for seed, lab in ((None, lab0), (3, lab3)):
        kw = {} if seed is None else {"seed": seed}
        got = fit_switching_regression(X, 1, 2, episodes=ep, iterations=1, **kw)
        want = fit_switching_regression(X, 1, 2, episodes=ep, iterations=1, init_labels=lab)
        np.testing.assert_allclose(
            got.responsibilities, want.responsibilities, rtol=1e-12, atol=1e-15
        )
        assert got.log_likelihood == pytest.approx(want.log_likelihood, rel=1e-12)
    # small inputs: residuals on the inputs only, not on every column, make the labels
    X, ep = _residual_case()
    lab = smoothed_residual_labels(X, 2, 2, ep)
    got = fit_switching_regression(X, 2, 2, episodes=ep, iterations=1)
    want = fit_switching_regression(X, 2, 2, episodes=ep, iterations=1, init_labels=lab)
    np.testing.assert_allclose(got.responsibilities, want.responsibilities, rtol=1e-12, atol=1e-15)


def test_fit_error_messages_name_the_argument_and_value():
    """fit_switching_regression 10, 14, 15 (as_matrix names X)."""
    with _raises("X must be 2-D, got shape (4,)"):
        fit_switching_regression(np.zeros(4), 1, 2)
    with _raises("X has non-finite entries (NaN or inf)"):
        fit_switching_regression(np.full((4, 2), np.nan), 1, 2)
    X, _, _ = _episodic()
    with _raises("n_regimes must be >= 1, got 0"):
        fit_switching_regression(X, 1, 0)


def test_golden_fit_on_a_seeded_episodic_problem():
    """Pins the exact EM path of the default fit (labels, iterations, likelihood, BIC,
    transition, coefficients), computed once from the current code and written as literals:
    any change to initialization, E-step, M-step or stopping shows here."""
    X, ep, regime = _episodic()
    fit = fit_switching_regression(X, 1, 2, episodes=ep)
    want = [1, 1, 1, 1, 0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 0, 1, 1, 1, 1, 0, 0, 0, 0]
    np.testing.assert_array_equal(fit.labels, want)
    np.testing.assert_array_equal(fit.labels, 1 - regime)  # the truth, relabelled
    assert fit.iterations == 4
    assert fit.log_likelihood == pytest.approx(-10.287972712831813, rel=1e-9)
    assert fit.bic == pytest.approx(68.24675288088281, rel=1e-9)
    np.testing.assert_allclose(
        fit.transition,
        [[0.9909907054728415, 0.009009294527158491], [0.009017454040324646, 0.9909825459596753]],
        rtol=1e-9,
    )
    np.testing.assert_allclose(
        fit.library.entries[0].M,
        [[0.6280925134683886, -0.4334543528651535], [1.298336966529308, -0.816138169274076]],
        rtol=1e-8,
    )
    np.testing.assert_allclose(
        fit.library.entries[1].M,
        [[0.6280925134683886, -0.4334543528651535], [-0.07740722520432472, -0.16096392640455895]],
        rtol=1e-8,
    )
    np.testing.assert_allclose(
        fit.library.supports, [11.999807584455834, 12.000192415544166], rtol=1e-9
    )


# --- select_regimes (stub fits with hand-made BIC) -------------------------------------------


def _stub_fits(monkeypatch, bic):
    """Replace the fit by a stub that records (K, seed, episodes, extra keywords) and returns
    an object with ``bic(K, seed)``."""
    calls = []

    def fake(X, n_inputs, K, episodes=None, seed=0, **kw):
        calls.append((K, seed, episodes, kw))
        return SimpleNamespace(bic=bic(K, seed), K=K, seed=seed)

    monkeypatch.setattr(swem, "fit_switching_regression", fake)
    return calls


def test_select_regimes_default_candidates_restarts_and_seeds(monkeypatch):
    """select_regimes 1 (restarts=2), 5, 6, 8, 9, 10 (one fit for K = 1 only), 24, 26
    (seed + 1000 r + K)."""
    calls = _stub_fits(monkeypatch, lambda K, s: float(K))
    best = select_regimes(np.zeros((4, 2)), 1)
    want = [(1, 1)] + [(K, s) for K in range(2, 7) for s in (K, 1000 + K)]
    assert [(K, s) for K, s, _, _ in calls] == want
    assert (best.K, best.seed) == (1, 1)
    calls.clear()
    select_regimes(np.zeros((4, 2)), 1, candidates=(1, 2), restarts=3, seed=10)
    assert [(K, s) for K, s, _, _ in calls] == [(1, 11), (2, 12), (2, 1012), (2, 2012)]


def test_select_regimes_passes_episodes_and_fit_keywords_through(monkeypatch):
    """select_regimes 22 (``**kw`` reaches the fit)."""
    calls = _stub_fits(monkeypatch, lambda K, s: 0.0)
    ep = np.array([0, 0, 1, 1])
    select_regimes(np.zeros((4, 2)), 1, (2,), ep, 1, 7, iterations=3, tol=0.5)
    assert len(calls) == 1
    K, s, e, kw = calls[0]
    assert (K, s, kw) == (2, 9, {"iterations": 3, "tol": 0.5})
    assert e is ep


def test_select_regimes_keeps_the_first_of_equal_bics_and_takes_a_strictly_lower_one(monkeypatch):
    """select_regimes 29 (``<``: a tie keeps the earlier fit)."""
    table = {(1, 1): 5.0, (2, 2): 3.0, (2, 1002): 3.0, (3, 3): 3.0, (3, 1003): 3.0}
    _stub_fits(monkeypatch, lambda K, s: table[(K, s)])
    best = select_regimes(np.zeros((4, 2)), 1, candidates=(1, 2, 3))
    assert (best.K, best.seed) == (2, 2)
    table[(3, 1003)] = np.nextafter(3.0, -np.inf)
    best = select_regimes(np.zeros((4, 2)), 1, candidates=(1, 2, 3))
    assert (best.K, best.seed) == (3, 1003)
    inf = {(1, 1): np.inf, (2, 2): np.inf, (2, 1002): np.inf}
    _stub_fits(monkeypatch, lambda K, s: inf[(K, s)])
    best = select_regimes(np.zeros((4, 2)), 1, candidates=(1, 2))
    assert (best.K, best.seed) == (1, 1)


# --- smoothed_residual_labels ----------------------------------------------------------------


def _spy_kmeans(monkeypatch):
    """Record what reaches k-means (data, k, keywords, the generator's state before use)."""
    seen = []

    def spy(data, k, **kw):
        seen.append((np.array(data), k, dict(kw), kw["seed"].bit_generator.state))
        return real_kmeans2(data, k, **kw)

    monkeypatch.setattr(swem, "kmeans2", spy)
    return seen


def _residual_case():
    """Two episodes (7 and 5 rows) of 2 small inputs and 2 outputs of unequal noise, an
    offset on the last rows of each: residual standard deviations below 1, the ridge
    1e-6 n comparable to the inputs' Gram."""
    rng = np.random.default_rng(5)
    n = 12
    U = 2e-3 * rng.normal(size=(n, 2))
    off = np.zeros((n, 2))
    off[[4, 5, 6, 10, 11]] = [0.3, -0.4]
    Y = U @ np.array([[50.0, -20.0], [10.0, 30.0]]) + off
    Y += rng.normal(size=(n, 2)) * [0.05, 0.2]
    return np.column_stack([U, Y]), np.repeat([4, 9], [7, 5])


def _ref_smoothed(X, n_inputs, episodes, window):
    Z = np.column_stack([X[:, :n_inputs], np.ones(len(X))])
    Y = X[:, n_inputs:]
    lam = 1e-6 * len(X)
    A = np.vstack([Z, math.sqrt(lam) * np.eye(Z.shape[1])])
    B = np.linalg.lstsq(A, np.vstack([Y, np.zeros((Z.shape[1], Y.shape[1]))]), rcond=None)[0]
    R = Y - Z @ B
    R = R / R.std(axis=0)
    ep = np.zeros(len(X)) if episodes is None else episodes
    S = np.zeros_like(R)
    h = window // 2
    for e in set(ep.tolist()):
        idx = [i for i in range(len(X)) if ep[i] == e]
        for j, i in enumerate(idx):
            S[i] = R[idx[max(0, j - h) : min(len(idx), j + h + 1)]].mean(axis=0)
    return S


@pytest.mark.parametrize("episodes", [None, "two"])
def test_smoothed_residuals_reaching_kmeans_match_a_window_loop(monkeypatch, episodes):
    """smoothed_residual_labels 1 (window=7), 2 (seed=0), 5 (n_inputs), 9, 11, 12 (ridge
    1e-6 n), 16 (residual sign), 22, 27, 29 (per-column standardization, floor), 30-33, 37,
    38, 50, 52, 53 (episodes), 48 (half window), 57, 63 (cumulative sums), 66, 73, 81, 84
    (window clipping), 87, 88 (window mean), 99 (k-means++)."""
    X, ep = _residual_case()
    ep = ep if episodes else None
    seen = _spy_kmeans(monkeypatch)
    labels = smoothed_residual_labels(X, 2, 2, ep)
    assert labels.dtype == np.int64 and labels.shape == (12,)
    ((S, k, kw, state),) = seen
    np.testing.assert_allclose(S, _ref_smoothed(X, 2, ep, 7), rtol=1e-9, atol=1e-12)
    assert k == 2 and set(kw) == {"minit", "seed"} and kw["minit"] == "++"
    assert state == np.random.default_rng(0).bit_generator.state


def test_window_one_is_no_smoothing_and_the_seed_reaches_kmeans(monkeypatch):
    """smoothed_residual_labels 49 (half window 0 for window 1)."""
    X, ep = _residual_case()
    seen = _spy_kmeans(monkeypatch)
    smoothed_residual_labels(X, 2, 3, ep, window=1, seed=11)
    ((S, k, _, state),) = seen
    np.testing.assert_allclose(S, _ref_smoothed(X, 2, ep, 1), rtol=1e-9, atol=1e-12)
    assert k == 3 and state == np.random.default_rng(11).bit_generator.state


def test_smoothed_residual_labels_exact_on_a_tiny_case():
    """The labels themselves (computed once from the current code). With a 3-step window the
    offset rows of each episode (4-6 and 10-11) are exactly one cluster; the default 7-step
    window spans most of these short episodes and blurs them."""
    X, ep = _residual_case()
    np.testing.assert_array_equal(
        smoothed_residual_labels(X, 2, 2, ep, window=3), [1, 1, 1, 1, 0, 0, 0, 1, 1, 1, 0, 0]
    )
    np.testing.assert_array_equal(
        smoothed_residual_labels(X, 2, 2, ep), [1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    )


@pytest.mark.parametrize("nu", [2.5, 3.0])
def test_a_prior_without_a_noise_mean_is_refused_by_name(nu):
    """A prior the MNIW class accepts (nu > q - 1) but whose E[Sigma] does not exist
    (nu <= q + 1) once broke the fit: "Matrix is not positive definite" at 2.5, a division by
    zero at 3.0 (q = 2 here)."""
    X = np.random.default_rng(0).normal(size=(40, 4))
    base = MNIW.from_data(X, 2)
    prior = MNIW(base.M, base.V, nu, base.Psi, 2)
    with _raises(f"prior.nu must exceed q + 1 = 3 (its E[Sigma] is the noise prior), got {nu}"):
        fit_switching_regression(X, 2, 2, prior=prior, iterations=1)


def test_a_prior_just_above_the_bound_is_fitted():
    X = np.random.default_rng(0).normal(size=(40, 4))
    base = MNIW.from_data(X, 2)
    prior = MNIW(base.M, base.V, 3.5, base.Psi, 2)  # q + 1 < 3.5 <= q + 2
    fit = fit_switching_regression(X, 2, 2, prior=prior, iterations=1)
    assert len(fit.labels) == 40
