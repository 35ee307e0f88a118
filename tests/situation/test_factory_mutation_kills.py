"""Exact behaviour of ``sa_agents.situation.factory`` that its mutation run found unpinned.

``make_identifier`` builds the class its ``kind`` names with the settings given; ``_kind``
rejects an unknown kind by a message naming the choices; ``load_identifier`` dispatches a file
by the format its header names (to the loader whose version check then applies), passes
``training=`` and the expected metadata on, and says a corrupt file or one of another kind
is not an identifier; ``symbol_dim_of`` gives the exact symbol width of each
kind and symbol, and the exact messages where it cannot.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.situation.dynamics_identifier import FORMAT as FILTER_FORMAT
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.factory import load_identifier, make_identifier, symbol_dim_of
from sa_agents.situation.identifier import FORMAT as PAPER_FORMAT
from sa_agents.situation.identifier import SituationIdentifier
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.util import save_npz_atomic

BAD_KIND = "kind must be one of ('paper', 'filter'), got 'bogus'"
BIAS_NEEDS = "the 'bias' symbol's size needs select= and n_inputs="
MEAN_NEEDS = (
    "the 'mean' symbol is as long as the situation vector: pass dim= (or a featurizer "
    "with a .dim attribute)"
)
PLATFORM_MISMATCH = (
    "the saved library was learned with platform='ground', this env has 'quad': "
    "a library does not transfer across platforms"
)


def _saved_paper(tmp_path) -> str:
    """A 2-D paper identifier with its prior given (no warm-up), saved."""
    X = np.random.default_rng(0).normal(size=(20, 2))
    ident = SituationIdentifier(
        2, prior=NormalWishart.from_data(X), tau=50.0, metadata={"platform": "ground"}
    )
    return ident.save(tmp_path / "paper.npz")


def _saved_filter(tmp_path) -> str:
    """A 3-entry filter identifier (2 regressors) whose prior exists after 4 vectors, saved."""
    ident = DynamicsIdentifier(
        3, 2, warmup=4, refit_every=0, max_situations=5, metadata={"platform": "ground"}
    )
    for r in np.random.default_rng(2).normal(size=(10, 3)):
        ident.step(r)
    return ident.save(tmp_path / "filter.npz")


# ------------------------------------------------------------------ make_identifier / _kind
def test_make_identifier_builds_the_paper_identifier_by_default_with_the_settings():
    """make_identifier 1, 2, 3, 4, 10, 11, 12."""
    ident = make_identifier(3, tau=50.0)
    assert type(ident) is SituationIdentifier
    assert ident.dim == 3
    assert ident.config["tau"] == 50.0
    assert ident.symbol_dim == 1
    assert type(make_identifier(2, kind="paper")) is SituationIdentifier


def test_make_identifier_builds_the_filter_identifier_with_the_settings():
    """make_identifier 5, 6, 7, 8, 9."""
    ident = make_identifier(4, kind="filter", n_inputs=2, max_situations=5)
    assert type(ident) is DynamicsIdentifier
    assert ident.dim == 4
    assert ident.n_inputs == 2
    assert ident.max_situations == 5
    assert ident.symbol_dim == 5


def test_an_unknown_kind_is_rejected_naming_the_choices():
    """_kind 11."""
    with pytest.raises(ValueError, match=f"^{re.escape(BAD_KIND)}$"):
        make_identifier(3, kind="bogus")
    with pytest.raises(ValueError, match=f"^{re.escape(BAD_KIND)}$"):
        symbol_dim_of({"kind": "bogus"})


# ------------------------------------------------------------------ load_identifier
def test_load_identifier_loads_a_paper_file_frozen_or_training_as_asked(tmp_path):
    """load_identifier 12, 13, 14, 15."""
    path = _saved_paper(tmp_path)
    ident = load_identifier(path)
    assert type(ident) is SituationIdentifier
    assert ident.dim == 2
    assert ident.config["tau"] == 50.0
    assert ident.training is False
    assert load_identifier(path, training=True).training is True
    assert load_identifier(path, training=False).training is False


def test_load_identifier_checks_the_expected_metadata_of_either_kind(tmp_path):
    """load_identifier 16 (paper), 21 (filter)."""
    for path in (_saved_paper(tmp_path), _saved_filter(tmp_path)):
        assert load_identifier(path, platform="ground").metadata == {"platform": "ground"}
        with pytest.raises(ValueError, match=f"^{re.escape(PLATFORM_MISMATCH)}$"):
            load_identifier(path, platform="quad")


def test_load_identifier_checks_the_featurizer_dim_of_a_paper_file(tmp_path):
    """load_identifier 16."""
    path = _saved_paper(tmp_path)
    assert load_identifier(path, featurizer_dim=2).dim == 2
    msg = f"{path} holds an identifier for 2-D vectors, this env builds 7-D ones"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        load_identifier(path, featurizer_dim=7)


def test_load_identifier_loads_a_filter_file_as_the_filter_identifier(tmp_path):
    path = _saved_filter(tmp_path)
    ident = load_identifier(path, training=True)
    assert type(ident) is DynamicsIdentifier
    assert (ident.dim, ident.n_inputs, ident.max_situations) == (3, 2, 5)
    assert ident.training is True
    assert load_identifier(path).training is False


@pytest.mark.parametrize("version", [2, 100, 10**6 + 1])
def test_a_filter_file_of_any_version_goes_to_the_filter_loader(tmp_path, version):
    """The file's format name picks the loader, whose version check then names the format
    (a version over 10**6 once sent a filter file to the paper loader, which said "holds
    'sa_agents.dynamics_identifier', expected 'sa_agents.situation_identifier'")."""
    path = save_npz_atomic(tmp_path / "f.npz", {"format": FILTER_FORMAT, "version": version}, {})
    msg = f"{path} has {FILTER_FORMAT} version {version}; this code reads <= 1"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        load_identifier(path)


def test_a_paper_file_of_a_newer_version_goes_to_the_paper_loader(tmp_path):
    path = save_npz_atomic(tmp_path / "p.npz", {"format": PAPER_FORMAT, "version": 99}, {})
    with pytest.raises(ValueError, match=f"^{re.escape(f'{path} has {PAPER_FORMAT} version 99')}"):
        load_identifier(path)


@pytest.mark.parametrize("fmt", ["sa_agents.situation_library", None])
def test_a_file_of_another_kind_names_both_identifier_formats(tmp_path, fmt):
    path = save_npz_atomic(tmp_path / "o.npz", {"format": fmt, "version": 1}, {})
    msg = (
        f"{path} holds {fmt!r}, expected a situation identifier "
        f"({PAPER_FORMAT!r} or {FILTER_FORMAT!r})"
    )
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        load_identifier(path)


def test_a_corrupt_file_is_reported_as_not_an_identifier_file(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_bytes(b"not a zip at all")
    msg = (
        f"{path} is not a situation identifier file (corrupt or wrong type): not an .npz "
        "archive (no zip signature; 16 bytes, starting b'not a zi')"
    )
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        load_identifier(path)
    with pytest.raises(FileNotFoundError):
        load_identifier(tmp_path / "missing.npz")


# ------------------------------------------------------------------ symbol_dim_of
@pytest.mark.parametrize("settings", [{}, {"kind": "paper"}, {"symbol_kwargs": None}])
def test_the_paper_identifier_symbol_defaults_to_one_logmgf_entry(settings):
    """symbol_dim_of 50, 52, 55, 56."""
    assert symbol_dim_of(settings) == 1


def test_the_paper_mean_symbol_needs_the_vector_length():
    """symbol_dim_of 58, 59, 60, 61, 62, 63, 64."""
    with pytest.raises(ValueError, match=f"^{re.escape(MEAN_NEEDS)}$"):
        symbol_dim_of({"symbol": "mean"})
    with pytest.raises(ValueError, match=f"^{re.escape(MEAN_NEEDS)}$"):
        symbol_dim_of({"kind": "paper", "symbol": "mean"})


def test_the_filter_posterior_and_onehot_symbols_are_max_situations_long():
    assert symbol_dim_of({"kind": "filter"}) == 8
    assert symbol_dim_of({"kind": "filter", "symbol": "posterior", "max_situations": 3}) == 3
    assert symbol_dim_of({"kind": "filter", "symbol": "onehot", "max_situations": 5}) == 5


def test_the_filter_logmgf_symbol_is_one_entry_whatever_max_situations():
    """symbol_dim_of 8, 12, 13, 29, 30, 31, 32."""
    assert symbol_dim_of({"kind": "filter", "symbol": "logmgf"}) == 1
    assert symbol_dim_of({"kind": "filter", "symbol": "logmgf", "max_situations": 3}) == 1


def test_the_filter_bias_symbol_is_as_long_as_the_targets():
    """symbol_dim_of 29, 33, 34, 35, 36, 37, 38, 39, 41, 42, 46, 47."""
    bias = {"kind": "filter", "symbol": "bias"}
    assert symbol_dim_of({**bias, "select": [0, 1, 2, 3, 4], "n_inputs": 2}) == 3
    assert symbol_dim_of({**bias, "select": (4, 0), "n_inputs": 1}) == 1


@pytest.mark.parametrize(
    "given",
    [{}, {"select": [0, 1, 2]}, {"n_inputs": 1}, {"select": None, "n_inputs": 1}],
    ids=["neither", "select only", "n_inputs only", "select None"],
)
def test_the_filter_bias_symbol_size_needs_select_and_n_inputs(given):
    """symbol_dim_of 40, 43, 44, 45."""
    with pytest.raises(ValueError, match=f"^{re.escape(BIAS_NEEDS)}$"):
        symbol_dim_of({"kind": "filter", "symbol": "bias", **given})


def test_symbol_dim_of_leaves_the_callers_settings_alone():
    settings = {"kind": "filter", "symbol": "onehot", "max_situations": 4}
    assert symbol_dim_of(settings) == 4
    assert settings == {"kind": "filter", "symbol": "onehot", "max_situations": 4}


@pytest.mark.parametrize(
    "dim, settings, want",
    [
        (5, {}, 1),
        (5, {"symbol": "logmgf_multi", "symbol_kwargs": {"n_directions": 3}}, 3),
        (5, {"symbol": "onehot", "symbol_kwargs": {"max_situations": 6}}, 6),
        (4, {"kind": "filter", "n_inputs": 2}, 8),
        (4, {"kind": "filter", "n_inputs": 2, "symbol": "onehot", "max_situations": 3}, 3),
        (4, {"kind": "filter", "n_inputs": 2, "symbol": "logmgf", "max_situations": 3}, 1),
        (6, {"kind": "filter", "n_inputs": 2, "symbol": "bias", "select": [0, 1, 2, 3, 5]}, 3),
    ],
)
def test_symbol_dim_of_matches_the_identifier_it_describes(dim, settings, want):
    """symbol_dim_of 8, 12, 13, 29-32, 46."""
    assert symbol_dim_of(settings) == want
    assert make_identifier(dim, **settings).symbol_dim == want
