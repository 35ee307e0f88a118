"""The identification ceiling: situation models fitted on the true labels, then the same filter.

The unsupervised identifier has to find its situations; the oracle is told them. It fits one
conditional dynamics model per true condition (``info["latent"]``) on training data, the same
kind of entry the identifier learns (:class:`.dynamics_library.DynamicsLibrary`),
and runs the same sticky-HMM forward filter over them (:mod:`sa_agents.situation.hmm`). What
the oracle reaches on held-out data bounds what any identifier built on these entries can: if
it is low, the conditions are not identifiable from these features, whatever the learning.

Rows ``X`` are situation vectors ``[inputs..., targets...]``: the output of
:class:`~sa_agents.situation.features.TransitionFeaturizer`, ``[f(s_prev); a; f(s)]``, with
``n_inputs = featurizer.input_dim``, optionally reduced to the targets the hidden condition
acts on with :meth:`TransitionFeaturizer.dynamics_selection` (for example the quadrotor's
``vx, vy, vz``: ``X = x[:, sel]``, the same selection the identifier's platform defaults use).

    oracle = fit_oracle(X_train, latents_train, n_inputs)
    res = oracle.filter(X_test, episodes=episodes_test)     # res.ids, res.posterior
    report = ceiling_report(X_train, lat_train, X_test, lat_test, n_inputs,
                            train_episodes=ep_train, test_episodes=ep_test)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.dynamics_library import DynamicsLibrary
from sa_agents.situation.hmm import (
    FilterResult,
    episode_starts_of,
    forward_filter,
    sticky_transition,
)
from sa_agents.situation.metrics import normalized_mutual_information
from sa_agents.situation.regression import MatrixNormalInverseWishart
from sa_agents.situation.validation import as_matrix


def switch_rate(labels: np.ndarray, episodes: np.ndarray | None = None) -> float:
    """Fraction of within-episode steps at which the label changes (clipped to [1e-3, 0.5]):
    the sticky filter's switch probability, about 1 / the mean segment length."""
    labels = np.asarray(labels)
    if labels.ndim != 1 or labels.size == 0:
        raise ValueError(f"labels must be a non-empty 1-D array, got shape {labels.shape}")
    same_ep = np.ones(len(labels) - 1, dtype=bool)
    if episodes is not None:
        e = np.asarray(episodes)
        if e.shape != labels.shape:
            raise ValueError(f"episodes must have the labels' shape {labels.shape}, got {e.shape}")
        same_ep = e[1:] == e[:-1]
    n = int(same_ep.sum())
    if n == 0:
        return 1e-3
    changes = int(np.sum((labels[1:] != labels[:-1]) & same_ep))
    return float(np.clip(changes / n, 1e-3, 0.5))


class OracleIdentifier:
    """One conditional dynamics model per true label and a sticky forward filter over them.

    ``labels`` holds the label value of each entry (entry k models label ``labels[k]``);
    filter ids are reported as label values. ``pooled`` is one model fitted on all training
    rows, the "no situation" reference.
    """

    def __init__(
        self,
        library: DynamicsLibrary,
        labels: np.ndarray,
        switch_prob: float,
        pooled: MatrixNormalInverseWishart,
    ):
        self.library = library
        self.labels = np.asarray(labels)
        self.switch_prob = float(switch_prob)
        self.transition = sticky_transition(len(self.labels), self.switch_prob)
        self.pooled = pooled

    @property
    def n_inputs(self) -> int:
        return self.library.n_inputs

    def loglik(self, X: np.ndarray) -> np.ndarray:
        """(T, K) one-step log likelihood of every row under every label's model."""
        return self.library.loglik(as_matrix(X, self.library.dim, "X"))

    def filter(self, X: np.ndarray, episodes: np.ndarray | None = None) -> FilterResult:
        """Online (forward) filter over rows ``X``; the belief resets where ``episodes``
        changes. ``ids`` are label values."""
        X = as_matrix(X, self.library.dim, "X")
        res = forward_filter(self.loglik(X), self.transition, episode_starts_of(episodes, len(X)))
        return FilterResult(
            self.labels[res.ids], res.posterior, res.predicted, res.map_prob, res.log_evidence
        )

    def predict(self, X: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """Predicted targets (T, q): the pooled model (``weights=None``), or the mixture of
        the label models with per-row weights (T, K) (e.g. ``FilterResult.predicted``)."""
        X = as_matrix(X, self.library.dim, "X")
        if weights is None:
            Z = np.hstack([X[:, : self.n_inputs], np.ones((len(X), 1))])
            return Z @ self.pooled.M
        return np.einsum("nk,nkq->nq", weights, self.library.predict_mean(X))

    def one_hot(self, labels: np.ndarray) -> np.ndarray:
        """(T, K) indicator of the entry of each label value."""
        idx = np.searchsorted(self.labels, labels)
        if (idx >= len(self.labels)).any() or (
            self.labels[np.minimum(idx, len(self.labels) - 1)] != labels
        ).any():
            raise ValueError("labels outside those the oracle was fitted on")
        out = np.zeros((len(labels), len(self.labels)))
        out[np.arange(len(labels)), idx] = 1.0
        return out


def fit_oracle(
    X: np.ndarray,
    labels: np.ndarray,
    n_inputs: int,
    episodes: np.ndarray | None = None,
    switch_prob: float | None = None,
    strength: float = 1.0,
) -> OracleIdentifier:
    """Fit one dynamics model per label value on rows ``X`` (n, n_inputs + q).

    Each entry is the MNIW posterior from a weak prior (the pooled least-squares dynamics
    with ``strength`` pseudo-observations) and that label's rows. ``switch_prob`` defaults
    to the labels' own switch rate within ``episodes`` (:func:`switch_rate`).
    """
    X = as_matrix(X, None, "X")
    labels = np.asarray(labels)
    if labels.shape != (len(X),):
        raise ValueError(f"labels must have length {len(X)}, got shape {labels.shape}")
    prior = MatrixNormalInverseWishart.from_data(X, n_inputs, strength=strength)
    values = np.unique(labels)
    lib = DynamicsLibrary(prior)
    for v in values:
        lib.add_run(X[labels == v])
    h = switch_rate(labels, episodes) if switch_prob is None else float(switch_prob)
    return OracleIdentifier(lib, values, h, prior.update_batch(X))


def steps_to_identify(
    ids: np.ndarray, labels: np.ndarray, episodes: np.ndarray | None = None
) -> np.ndarray:
    """For each true switch within an episode: steps from the switch until the MAP id first
    equals the new label, within the new segment (NaN if it never does)."""
    ids, labels = np.asarray(ids), np.asarray(labels)
    T = len(labels)
    starts = episode_starts_of(episodes, T)
    starts = np.zeros(T, dtype=bool) if starts is None else starts
    switch = np.zeros(T, dtype=bool)
    switch[1:] = (labels[1:] != labels[:-1]) & ~starts[1:]
    out = []
    for t0 in np.flatnonzero(switch):
        t, lag = t0, np.nan
        while t < T and labels[t] == labels[t0] and (t == t0 or not starts[t]):
            if ids[t] == labels[t0]:
                lag = float(t - t0)
                break
            t += 1
        out.append(lag)
    return np.array(out, dtype=float)


def normalized_mse(pred: np.ndarray, target: np.ndarray, variance: np.ndarray) -> float:
    """Mean over target dims of MSE / variance (1.0: as good as predicting the mean)."""
    return float(np.mean(np.mean((pred - target) ** 2, axis=0) / variance))


def ceiling_report(
    train_X: np.ndarray,
    train_labels: np.ndarray,
    test_X: np.ndarray,
    test_labels: np.ndarray,
    n_inputs: int,
    train_episodes: np.ndarray | None = None,
    test_episodes: np.ndarray | None = None,
    target_previous: list[int] | None = None,
    **fit_kw,
) -> dict:
    """What the oracle reaches on held-out rows.

    ``accuracy`` and ``nmi`` of the filtered MAP ids against the test labels;
    ``steps_to_identify`` the median of :func:`steps_to_identify` (``identified`` the
    fraction of switches identified within their segment); one-step MSE of the targets, each
    divided by that target's test variance and averaged: ``mse_pooled`` (one model for all),
    ``mse_filtered`` (the label models mixed by the *predicted* belief, from steps before t
    only: causal), ``mse_true`` (the true label's model).
    """
    oracle = fit_oracle(train_X, train_labels, n_inputs, episodes=train_episodes, **fit_kw)
    test_X = as_matrix(test_X, oracle.library.dim, "test_X")
    test_labels = np.asarray(test_labels)
    res = oracle.filter(test_X, test_episodes)
    Y = test_X[:, n_inputs:]
    if target_previous is None:
        var = np.maximum(Y.var(axis=0), 1e-12)
    else:
        given = np.asarray(target_previous)
        prev = given.astype(np.int64) if given.dtype.kind in "iuf" else given
        if (
            prev.shape != (Y.shape[1],)
            or prev.dtype.kind not in "iu"
            or not np.array_equal(prev, given)  # 0.5 is no column (not truncated to 0)
            or (prev < 0).any()
            or (prev >= n_inputs).any()
        ):
            raise ValueError(f"target_previous must hold {Y.shape[1]} input column indices")
        var = np.maximum((Y - test_X[:, prev]).var(axis=0), 1e-12)
    lags = steps_to_identify(res.ids, test_labels, test_episodes)
    known = np.isin(test_labels, oracle.labels)
    truth = np.zeros((len(test_X), len(oracle.labels)))
    truth[known] = oracle.one_hot(test_labels[known])
    truth[~known] = res.predicted[~known]  # a label never seen in training: no true model
    return {
        "accuracy": float(np.mean(res.ids == test_labels)),
        "nmi": normalized_mutual_information(res.ids, test_labels),
        "steps_to_identify": float(np.nanmedian(lags)) if np.isfinite(lags).any() else None,
        "identified": float(np.mean(np.isfinite(lags))) if len(lags) else None,
        "switches": int(len(lags)),
        "mse_pooled": normalized_mse(oracle.predict(test_X), Y, var),
        "mse_filtered": normalized_mse(oracle.predict(test_X, res.predicted), Y, var),
        "mse_true": normalized_mse(oracle.predict(test_X, truth), Y, var),
        "switch_prob": oracle.switch_prob,
        "conditions": int(len(oracle.labels)),
    }


class OracleDynamicsIdentifier(DynamicsIdentifier):
    """A :class:`~.dynamics_identifier.DynamicsIdentifier` whose entries are the true labels'
    models (:func:`oracle_identifier`): it only filters. :meth:`set_training` keeps it frozen
    whatever it is asked (an agent switches its identifier to training before every training
    episode and passive fit; growth or an EM refit would replace the label models). Saved, it
    is a plain dynamics-identifier file (loaded frozen)."""

    def set_training(self, training: bool) -> None:
        super().set_training(False)


def oracle_identifier(
    X: np.ndarray,
    labels: np.ndarray,
    dim: int,
    n_inputs: int,
    select: list[int] | None = None,
    episodes: np.ndarray | None = None,
    **settings,
) -> OracleDynamicsIdentifier:
    """A frozen :class:`~.dynamics_identifier.DynamicsIdentifier` whose entries are fitted on
    the true labels: the oracle with the identifier's own filter, changepoint rule, symbol
    and API (a drop-in for an env wrapper or an agent; it stays frozen,
    :class:`OracleDynamicsIdentifier`). ``X``: full situation vectors (n, dim); ``select``
    and ``n_inputs`` as the identifier's; entry ``k`` models ``np.unique(labels)[k]``."""
    from sa_agents.situation.regression import MatrixNormalInverseWishart as MNIW

    X = as_matrix(X, dim, "X")
    labels = np.asarray(labels)
    if labels.shape != (len(X),):
        raise ValueError(f"labels must have length {len(X)}, got shape {labels.shape}")
    sel = list(range(dim)) if select is None else list(select)
    Xs = X[:, sel]
    values = np.unique(labels)
    # the entries are the labels: nothing is refitted, and the symbol keeps the preset's size
    settings = {**settings, "n_situations": None}
    settings["max_situations"] = max(len(values), int(settings.get("max_situations", 8)))
    ident = OracleDynamicsIdentifier(dim, n_inputs, select=sel, training=False, **settings)
    ident.prior = MNIW.from_data(Xs, n_inputs, strength=ident.config.prior_strength)
    lib = DynamicsLibrary(ident.prior)
    for v in values:
        lib.add_run(Xs[labels == v])
    ident.library = lib
    ident.detector = ident._make_detector(ident.prior)
    ident.set_training(False)
    return ident


def oracle_identifier_for(env_id: str, data: Any) -> OracleDynamicsIdentifier:
    """The "filter" preset's identifier for ``env_id`` (its featurizer, settings and metadata,
    as :class:`~sa_agents.wrappers.SituationObservationWrapper` builds them) with one entry
    per true condition, fitted on ``data.latents`` (a
    :class:`~sa_agents.pets.buffer.TransitionDataset` of ``env_id``, e.g. an exploratory
    stream), frozen (:func:`oracle_identifier`). ``ValueError`` for fewer than 2
    transitions, a step without ``info["latent"]`` or an env without a "filter" preset."""
    import gymnasium as gym

    from sa_agents.wrappers import SituationObservationWrapper

    if len(data) < 2:
        raise ValueError(f"the oracle needs at least 2 labelled transitions, got {len(data)}")
    if (data.latents < 0).any():
        raise ValueError(
            f"{env_id} does not report info['latent'] on every step: the oracle fits its "
            "entries on those labels"
        )
    probe = SituationObservationWrapper(gym.make(env_id), preset="filter")
    try:
        feat, cfg = probe.featurizer, probe.identifier.config.own_settings()
        meta = probe.identifier.metadata
    finally:
        probe.close()
    rows = zip(data.states, data.actions, data.next_states, strict=True)
    X = np.array([feat(s, a, s2) for s, a, s2 in rows])
    sel, ni = cfg.pop("select"), cfg.pop("n_inputs")
    return oracle_identifier(
        X, data.latents, X.shape[1], ni, select=sel, episodes=data.episodes, metadata=meta, **cfg
    )
