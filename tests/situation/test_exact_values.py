"""Exact values of the situation core where the looser tests leave room for a bug.

Each test pins one behaviour to the number it must produce (an index, a sum, a variance,
a table entry), so that an off-by-one or a dropped term fails instead of staying inside a
tolerance band.
"""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from scipy import stats
from scipy.special import logsumexp

from sa_agents.situation import MultivariateBOCD, NormalWishart, SituationIdentifier
from sa_agents.situation.config import PaperConfig
from sa_agents.situation.evaluation import DetectionLog
from sa_agents.situation.presets import preset_config
from sa_agents.situation.synthetic import switching_stream
from sa_envs.asv.platform import ASV
from sa_envs.quadx.platform import QUADX
from sa_envs.ugv.platform import UGV


# ----------------------------------------------------------------- changepoint location
def test_outlier_stream_change_is_located_at_exactly_its_true_index():
    rng = np.random.default_rng(5)
    d = 26
    X = rng.normal(size=(400, d))
    X[120] += 12.0 * rng.choice([-1.0, 1.0], size=d)  # single outliers: no change
    X[250, :5] -= 25.0
    X[330:] += 1.5  # the one sustained change: its first vector is row 330
    det = MultivariateBOCD(NormalWishart.from_data(X[:60]), hazard_lambda=60.0)
    steps = [det.update(x) for x in X]
    located = [s.changepoint_at for s in steps if s.changepoint]
    assert located == [330]
    assert det.segment_start == 330


def test_nine_in_ten_located_changes_are_exact_on_d26_streams():
    exact = total = 0
    for seed in range(6):
        s = switching_stream(d=26, seed=seed, separation=1.0)
        det = MultivariateBOCD(NormalWishart.from_data(s.X[:52]), hazard_lambda=60.0)
        located = [st.changepoint_at for st in map(det.update, s.X) if st.changepoint]
        truth = set(s.changepoints.tolist())
        exact += sum(c in truth for c in located)
        total += len(located)
    assert total >= 60  # the streams hold 66 true changes
    assert exact / total >= 0.9, (exact, total)


# ------------------------------------------------------------------ run-length cap
def _capped_reference(prior: NormalWishart, X: np.ndarray, hazard: float, cap: int):
    """The capped BOCD recursion written out: run ``cap + 1`` folds into run ``cap``, whose
    predictive uses the last ``cap`` observations (scipy densities)."""
    logp, out = np.array([0.0]), []
    for t, x in enumerate(X):
        pred = []
        for k in range(len(logp)):
            post = prior.update_batch(X[t - k : t]) if k else prior
            df, loc, shape = post.predictive()
            pred.append(stats.multivariate_t(loc=loc, shape=shape, df=df).logpdf(x))
        joint = logp + np.array(pred)
        new = np.concatenate([[np.log(hazard) + logsumexp(joint)], joint + np.log1p(-hazard)])
        if len(new) > cap + 1:  # the tail fold: P(r = cap) + P(r = cap + 1)
            new = np.concatenate([new[:cap], [np.logaddexp(new[cap], new[cap + 1])]])
        logp = new - logsumexp(new)
        out.append(np.exp(logp))
    return out


def test_capped_posterior_tail_equals_the_sum_it_folds():
    rng = np.random.default_rng(3)
    X = np.vstack([rng.normal(size=(12, 3)), rng.normal(2.5, 0.4, size=(12, 3))])
    prior = NormalWishart(np.zeros(3), kappa=1.0, nu=5.0, scale=np.eye(3))
    cap, hazard = 6, 1 / 8
    capped = MultivariateBOCD(prior, hazard_lambda=8.0, max_run_length=cap)
    full = MultivariateBOCD(prior, hazard_lambda=8.0, max_run_length=None)
    refs = _capped_reference(prior, X, hazard, cap)
    for t, (x, ref) in enumerate(zip(X, refs, strict=True)):
        b = capped.update(x).run_length_posterior
        a = full.update(x).run_length_posterior
        if t == cap:  # the first fold: the mass of runs cap and cap + 1 of the uncapped model
            assert b[-1] == pytest.approx(a[cap] + a[cap + 1], abs=1e-12)
            assert b[-1] > a[cap] + 1e-3  # the folded run carries real mass here
        np.testing.assert_allclose(b, ref, atol=1e-10)


# ------------------------------------------------------------------ data-driven prior
@pytest.mark.parametrize("scale_from", ["differences", "sample"])
def test_from_data_expected_variance_is_the_true_variance(scale_from):
    rng = np.random.default_rng(11)
    var = np.array([0.01, 1.0, 4.0])
    X = rng.normal(size=(20_000, 3)) * np.sqrt(var) + np.array([3.0, -1.0, 0.5])
    prior = NormalWishart.from_data(X, scale_from=scale_from)
    est = np.diag(prior.expected_covariance())
    np.testing.assert_allclose(est, var, rtol=0.03)
    np.testing.assert_allclose(prior.mu, [3.0, -1.0, 0.5], atol=0.05)


# ------------------------------------------------------------------ stream scoring
def _sit(sid: int, changepoint: bool = False, run_length: int = 1) -> dict:
    return {"id": sid, "changepoint": changepoint, "run_length": run_length}


def test_detection_log_locates_the_first_step_of_the_new_run():
    log = DetectionLog()
    for t in range(40):
        # declared at t = 23 with a run of 4 steps (20, 21, 22, 23): it began at step 20
        log.step(0 if t < 20 else 1, _sit(0, changepoint=t == 23, run_length=4))
    assert log.true_cps == [20]
    assert log.located == [20]
    assert log.declared == [23]
    assert log.scores(margin=0)["f1"] == 1.0  # exact location scores even with no margin


def test_detection_log_located_equals_the_identifiers_changepoint_at():
    s = switching_stream(d=26, seed=3, n_segments=5)
    ident = SituationIdentifier(26, tau=8.0, min_support=40)
    log = DetectionLog()
    expected = []
    for t, (x, lab) in enumerate(zip(s.X, s.labels, strict=True)):
        out = ident.step(x)
        if out.changepoint:
            expected.append(out.changepoint_at)
        log.step(int(lab), out.as_info())
        assert log.t == t + 1
    assert len(expected) >= 3
    assert log.located == expected
    assert log.true_cps == s.changepoints.tolist()


# ------------------------------------------------------------------ paper defaults
def test_paper_identifier_defaults_in_the_platform_presets():
    def paper(platform) -> dict:
        cfg = preset_config(platform, "paper")
        return {k: getattr(cfg, k) for k in ("hazard_lambda", "tau", "min_support")}

    # the paper's hyperparameter table: lambda 60, tau 80 ground / 200 quadrotor,
    # minimum support 60 ground / 40 quadrotor; the boat keeps the constructor's defaults
    assert paper(UGV) == {"hazard_lambda": 60.0, "tau": 80.0, "min_support": 60}
    assert paper(QUADX) == {"hazard_lambda": 60.0, "tau": 200.0, "min_support": 40}
    assert paper(ASV) == {"hazard_lambda": 60.0, "tau": 80.0, "min_support": 60}
    defaults = inspect.signature(PaperConfig).parameters
    assert [defaults[k].default for k in ("hazard_lambda", "tau", "min_support")] == [60, 80, 60]
    ident = SituationIdentifier(3)
    assert (ident.config.hazard_lambda, ident.tau, ident.config.min_support) == (60, 80, 60)
