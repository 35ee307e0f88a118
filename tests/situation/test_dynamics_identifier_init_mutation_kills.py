"""Exact argument checks, defaults and detector of the dynamics identifier's constructor
(issue 14: the survivors of ``DynamicsIdentifier.__init__``, ``_positive_int`` and
``_make_detector`` in the mutation run of ``situation:dynamics_identifier`` at 251644e).

Every refusal is pinned by its whole message, every bound by the smallest accepted and the
largest refused value, every default by the ``config`` of a default-built identifier."""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.situation.bocd import RegressionBOCD
from sa_agents.situation.config import FilterConfig
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier


def _refused(msg: str, *args, **kw) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        DynamicsIdentifier(*args, **kw)


def _rows(rng, n: int) -> np.ndarray:
    """(n, 2) vectors [z, y] of one linear regime, y = 0.5 z + 1 + noise."""
    z = rng.normal(size=n)
    return np.column_stack([z, 0.5 * z + 1.0 + 0.1 * rng.normal(size=n)])


# ------------------------------------------------------------------ defaults
def test_a_default_identifier_has_the_documented_configuration():
    """__init__ 1, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14, 20, 22, 23, 25, 154 (None stays
    None), 162, 163, 194, 195 (the value passed, not 2), 254 (tied_slopes True)."""
    ident = DynamicsIdentifier(4, 2)
    assert ident.config.to_dict() == {
        "kind": "filter",
        "targets": None,
        "state_entries": None,
        "inputs": "state",
        "n_inputs": 2,
        "select": [0, 1, 2, 3],
        "hazard_lambda": 30.0,
        "max_situations": 8,
        "n_situations": None,
        "min_support": 15,
        "novelty": 0.0,
        "warmup": 300,
        "refit_every": 1000,
        "refit_min": 1000,
        "buffer_size": 20000,
        "em_restarts": 2,
        "em_windows": [7],
        "merge_below": 0.0,
        "stickiness": 1000.0,
        "tied_slopes": True,
        "prior_strength": 20.0,
        "max_run_length": 300,
        "prune_mass": 1e-4,
        "symbol": "posterior",
        "changepoint_source": "filter",
        "confirm": 3,
        "confirm_prob": 0.0,
        "keep_belief": False,
        "unknown_penalty": 0.0,
        "seed": 0,
    }
    assert ident.config == FilterConfig(n_inputs=2, select=(0, 1, 2, 3))
    assert (ident.config.select, ident.config.em_windows) == ((0, 1, 2, 3), (7,))
    assert ident.training is True and ident.metadata == {}
    assert ident.dim == 4 and ident.prior is None and ident.detector is None


def test_values_passed_are_stored_as_given():
    """__init__ 154 (n_situations stored), 162, 163, 194, 195 (min_support / refit_min the
    value passed), 301 (keep_belief True)."""
    ident = DynamicsIdentifier(
        4, 2, n_situations=3, min_support=7, refit_min=9, keep_belief=True, tied_slopes=False
    )
    c = ident.config
    assert c.n_situations == 3 and c.min_support == 7 and c.refit_min == 9
    assert c.keep_belief is True and c.tied_slopes is False


# ------------------------------------------------------------------ _positive_int
def test_integer_arguments_refuse_bools_and_fractions_by_name():
    """_positive_int 3 (a bool or a fraction passes with ``and``), 1 (the minimum in the
    message); __init__ 55, 59, 60 (the name)."""
    _refused("n_inputs must be an integer >= 1, got True", 4, True)
    _refused("n_inputs must be an integer >= 1, got 1.5", 4, 1.5)
    _refused("n_inputs must be an integer >= 1, got 0", 4, 0)
    ident = DynamicsIdentifier(4, 2.0, max_situations=3.0)  # integral floats: stored as int
    assert type(ident.config.n_inputs) is int and ident.config.max_situations == 3


def test_count_arguments_accept_one_and_refuse_zero():
    """_positive_int 1 (the default minimum 2); __init__ 82, 88, 92, 93, 99, 103, 104, 272,
    295 (the names in the messages)."""
    ident = DynamicsIdentifier(
        3, 1, max_situations=1, n_situations=1, em_windows=(1,), max_run_length=1, confirm=1
    )
    c = ident.config
    assert (c.n_inputs, c.max_situations, c.n_situations) == (1, 1, 1)
    assert (c.em_windows, c.max_run_length, c.confirm) == ((1,), 1, 1)
    _refused("max_situations must be an integer >= 1, got 0", 4, 2, max_situations=0)
    _refused("n_situations must be an integer >= 1, got 0", 4, 2, n_situations=0)
    _refused("em_windows entry must be an integer >= 1, got 0", 4, 2, em_windows=(7, 0))
    _refused("max_run_length must be an integer >= 1, got 0", 4, 2, max_run_length=0)
    _refused("confirm must be an integer >= 1, got 0", 4, 2, confirm=0)


def test_dim_must_be_at_least_two():
    """__init__ 27, 32, 33, 34 (dim=1 refused by its own name), 35 (dim=2 accepted)."""
    _refused("dim must be an integer >= 2, got 1", 1, 1)
    ident = DynamicsIdentifier(2, 1, warmup=2)
    assert ident.dim == 2 and ident.config.select == (0, 1)


@pytest.mark.parametrize(
    ("name", "low"),
    [("min_support", 2), ("refit_min", 2), ("buffer_size", 2)],
)
def test_counts_of_at_least_two(name, low):
    """__init__ 159, 164, 165, 166, 167 (min_support), 191, 196, 197, 198, 199 (refit_min),
    202, 207, 208, 209, 210 (buffer_size): ``low`` accepted, ``low - 1`` refused."""
    assert getattr(DynamicsIdentifier(4, 2, **{name: low}).config, name) == low
    _refused(f"{name} must be an integer >= {low}, got {low - 1}", 4, 2, **{name: low - 1})


@pytest.mark.parametrize("name", ["refit_every", "em_restarts"])
def test_counts_that_may_be_zero(name):
    """__init__ 180, 186, 187 (refit_every), 213, 219, 220 (em_restarts)."""
    assert getattr(DynamicsIdentifier(4, 2, **{name: 0}).config, name) == 0
    _refused(f"{name} must be an integer >= 0, got -1", 4, 2, **{name: -1})


# ------------------------------------------------------------------ select, sources
def test_select_must_be_distinct_indices_into_the_entries():
    """__init__ 43 (a duplicate, or an index == dim, alone), 44 (a negative index alone),
    45 (an empty selection), 51 (the index dim itself)."""
    _refused("select must be distinct indices into the 4 entries", 4, 1, select=[0, 4])
    _refused("select must be distinct indices, got [0, 1, 1]", 4, 1, select=[0, 1, 1])
    _refused("select entry must be an integer >= 0, got -1", 4, 1, select=[-1, 1, 2])
    _refused("select must name at least one entry", 4, 1, select=[])
    ident = DynamicsIdentifier(4, 1, select=[3, 0])  # the largest index, in any order
    assert ident.config.select == (3, 0) and ident.n_outputs == 1


def test_an_unknown_changepoint_source_is_refused_with_the_choices():
    """__init__ 66."""
    _refused("changepoint_source must be one of ('filter', 'bocd')", 4, 2, changepoint_source="x")


def test_em_windows_must_not_be_empty():
    """__init__ 106, 107, 108."""
    _refused("em_windows must name at least one smoothing window", 4, 2, em_windows=())


def test_confirm_prob_is_at_least_zero():
    """__init__ 110, 118, 119 (the name), 112, 116 (no lower bound)."""
    _refused("confirm_prob must be finite >= 0.0, got -0.5", 4, 2, confirm_prob=-0.5)
    assert DynamicsIdentifier(4, 2, confirm_prob=0.0).config.confirm_prob == 0.0


# ------------------------------------------------------------------ warm-up
def test_warmup_is_at_least_two_and_twice_the_inputs():
    """__init__ 132, 133 (warmup=1 refused by the integer check), 135 (warmup=2 accepted),
    137 (``2 / n_inputs``), 139, 140, 141 (the message)."""
    _refused("warmup must be an integer >= 2, got 1", 4, 1, warmup=1)
    assert DynamicsIdentifier(4, 1, warmup=2).config.warmup == 2
    _refused("warmup=3 must be >= 2 n_inputs = 4 (the prior's fit)", 4, 2, warmup=3)
    assert DynamicsIdentifier(4, 2, warmup=4).config.warmup == 4
    _refused("warmup=5 must be >= 2 n_inputs = 6 (the prior's fit)", 5, 3, warmup=5)


# ------------------------------------------------------------------ prune_mass
def test_prune_mass_is_in_the_open_interval_below_a_tenth():
    """__init__ 276, 282, 283 (the name), 278, 281 (no lower bound), 322 (0.1 itself), 323
    (the bound 1.1)."""
    _refused("prune_mass must be finite > 0.0, got 0.0", 4, 2, prune_mass=0.0)
    _refused("prune_mass must be finite > 0.0, got -0.001", 4, 2, prune_mass=-1e-3)
    _refused("prune_mass must be in (0, 0.1), got 0.1", 4, 2, prune_mass=0.1)
    _refused("prune_mass must be in (0, 0.1), got 0.5", 4, 2, prune_mass=0.5, hazard_lambda=1.5)
    ident = DynamicsIdentifier(4, 2, prune_mass=0.099, hazard_lambda=1.5)
    assert ident.config.prune_mass == 0.099


# ------------------------------------------------------------------ detector, schedule
def test_the_detector_is_built_from_the_prior_and_the_settings():
    """_make_detector 6, 11 (prune_mass dropped), 8 (hazard_lambda dropped: the detector's
    default is 60), 16 (confirm 6)."""
    ident = DynamicsIdentifier(
        2, 1, warmup=10, hazard_lambda=25.0, max_run_length=17, prune_mass=2e-3
    )
    for x in _rows(np.random.default_rng(0), 10):
        ident.step(x)
    det = ident.detector
    assert isinstance(det, RegressionBOCD) and det.prior is ident.prior
    assert det.hazard_lambda == 25.0 and det.max_run_length == 17
    assert det.prune_mass == 2e-3 and det.confirm == 5
    fork = ident.fork()
    assert fork.detector is not det and fork.detector.prune_mass == 2e-3


def test_a_new_identifier_counts_training_vectors_from_zero(monkeypatch):
    """__init__ 348: the refit falls due after exactly ``refit_every`` training vectors
    (the warm-up runs frozen, so nothing is buffered before them)."""
    ident = DynamicsIdentifier(2, 1, warmup=10, refit_every=6, refit_min=2, training=False)
    rng = np.random.default_rng(1)
    for x in _rows(rng, 10):
        ident.step(x)
    ident.end_run()
    ident.set_training(True)
    calls = []
    monkeypatch.setattr(ident, "refit", lambda: calls.append(len(ident._buffer)))
    for x in _rows(rng, 5):
        ident.step(x)
    ident.end_run()
    assert calls == []  # 5 < 6
    ident.step(_rows(rng, 1)[0])
    ident.end_run()
    assert calls == [6]
