"""Exact behaviour of ``sa_agents.situation.registry`` and of the configs' ``symbol_dim``.

``make_identifier`` builds the class its config's kind names (the paper's by default) with
the settings given; an unknown kind is rejected by a message naming the registered ones;
``load_identifier`` dispatches a file by the format its header names (to the loader whose
version check then applies), passes ``training=`` and the expected metadata on, and says a
corrupt file or one of another kind is not an identifier; ``symbol_dim`` gives the exact
symbol width of each kind and symbol, and the exact messages where it cannot.
``register_identifier`` refuses a taken kind or format and classes that are not a config or
an identifier; a registered kind builds, loads and names itself; configs round-trip
through plain settings and through a saved file.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from sa_agents.situation.base import Identifier
from sa_agents.situation.config import FilterConfig, IdentifierConfig, PaperConfig
from sa_agents.situation.dynamics_identifier import FORMAT as FILTER_FORMAT
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.situation.identifier import FORMAT as PAPER_FORMAT
from sa_agents.situation.identifier import SituationIdentifier
from sa_agents.situation.normal_wishart import NormalWishart
from sa_agents.situation.registry import (
    as_config,
    config_class,
    config_from_dict,
    identifier_class,
    identifier_kinds,
    kind_of,
    load_identifier,
    make_identifier,
    register_identifier,
    unregister_identifier,
)
from sa_agents.util import save_npz_atomic

BAD_KIND = "unknown identifier kind 'bogus'; registered: ['paper', 'filter']"
BIAS_NEEDS = "the 'bias' symbol's size needs select= (or dim=) and n_inputs="
MEAN_NEEDS = (
    "the 'mean' symbol is as long as the situation vector: pass dim= (or a featurizer "
    "with a .dim attribute)"
)
PLATFORM_MISMATCH = (
    "the saved library was learned with platform='ground', this env has 'quad': "
    "a library does not transfer across platforms"
)


def _saved_paper(tmp_path, **settings) -> Path:
    """A 2-D paper identifier with its prior given (no warm-up), saved."""
    X = np.random.default_rng(0).normal(size=(20, 2))
    ident = SituationIdentifier(
        2, prior=NormalWishart.from_data(X), tau=50.0, metadata={"platform": "ground"}, **settings
    )
    return ident.save(tmp_path / "paper.npz")


def _trained_filter(**settings) -> DynamicsIdentifier:
    """A 3-entry filter identifier (2 regressors) whose prior exists after 4 vectors."""
    settings = {"warmup": 4, "refit_every": 0, "max_situations": 5, **settings}
    ident = DynamicsIdentifier(3, 2, metadata={"platform": "ground"}, **settings)
    for r in np.random.default_rng(2).normal(size=(10, 3)):
        ident.step(r)
    return ident


def _saved_filter(tmp_path) -> Path:
    return _trained_filter().save(tmp_path / "filter.npz")


# ------------------------------------------------------------------ make_identifier / kinds
def test_make_identifier_builds_the_paper_identifier_by_default_with_the_settings():
    ident = make_identifier(3, tau=50.0)
    assert type(ident) is SituationIdentifier
    assert ident.dim == 3
    assert ident.config.tau == 50.0
    assert ident.symbol_dim == 1
    assert type(make_identifier(2, kind="paper")) is SituationIdentifier
    assert type(make_identifier(2, {"tau": 5.0})) is SituationIdentifier


def test_make_identifier_builds_the_filter_identifier_with_the_settings():
    ident = make_identifier(4, kind="filter", n_inputs=2, max_situations=5)
    assert type(ident) is DynamicsIdentifier
    assert ident.dim == 4
    assert ident.n_inputs == 2
    assert ident.max_situations == 5
    assert ident.symbol_dim == 5
    # a typed config picks the kind; settings change it
    ident = make_identifier(4, FilterConfig(n_inputs=2, max_situations=5), max_situations=3)
    assert type(ident) is DynamicsIdentifier and ident.max_situations == 3
    assert make_identifier(4, {"kind": "filter", "n_inputs": 2}, training=False).training is False


def test_the_built_in_kinds_are_the_paper_and_the_filter_identifiers():
    assert identifier_kinds() == ("paper", "filter")
    assert (config_class("paper"), identifier_class("paper")) == (PaperConfig, SituationIdentifier)
    assert (config_class("filter"), identifier_class("filter")) == (
        FilterConfig,
        DynamicsIdentifier,
    )
    assert kind_of(make_identifier(3)) == "paper"
    assert kind_of(make_identifier(4, kind="filter", n_inputs=2)) == "filter"
    with pytest.raises(ValueError, match="^object is not a registered identifier kind$"):
        kind_of(object())


def test_an_unknown_kind_is_rejected_naming_the_registered_ones():
    for build in (
        lambda: make_identifier(3, kind="bogus"),
        lambda: config_from_dict({"kind": "bogus"}),
        lambda: config_class("bogus"),
        lambda: identifier_class("bogus"),
        lambda: as_config({"kind": "bogus", "tau": 1.0}),
    ):
        with pytest.raises(ValueError, match=f"^{re.escape(BAD_KIND)}$"):
            build()


def test_config_from_dict_defaults_to_the_paper_kind_and_refuses_other_types():
    assert config_from_dict({}) == PaperConfig()
    assert config_from_dict({"tau": 3.0}) == PaperConfig(tau=3.0)
    assert config_from_dict({"kind": "filter", "confirm": 4}) == FilterConfig(confirm=4)
    cfg = FilterConfig(confirm=4)
    assert config_from_dict(cfg) is cfg
    assert as_config() == PaperConfig()
    assert as_config(None, tau=2.0) == PaperConfig(tau=2.0)
    assert as_config(cfg, confirm=2) == FilterConfig(confirm=2) and cfg.confirm == 4
    msg = "identifier settings must be a config or a mapping, got [('tau', 1.0)]"
    with pytest.raises(TypeError, match=f"^{re.escape(msg)}$"):
        config_from_dict([("tau", 1.0)])


def test_building_leaves_the_callers_settings_alone():
    settings = {"kind": "filter", "symbol": "onehot", "max_situations": 4, "n_inputs": 2}
    want = dict(settings)
    assert config_from_dict(settings).symbol_dim() == 4
    assert make_identifier(4, settings).symbol_dim == 4
    assert as_config(settings, max_situations=3).max_situations == 3
    assert make_identifier(4, **settings).symbol_dim == 4
    assert settings == want


# ------------------------------------------------------------------ register_identifier
@pytest.fixture
def toy_kind():
    """A third kind, registered for one test and removed after it."""

    class ToyConfig(IdentifierConfig):
        kind = "toy"

        def symbol_dim(self, dim=None):
            return 2

    class ToyIdentifier(Identifier):
        FORMAT = "tests.toy_identifier"

        def __init__(self, dim, *, config=None, training=True, metadata=None):
            self.dim, self.config = dim, config or ToyConfig()
            self.training, self.metadata = training, dict(metadata or {})

        symbol_dim = property(lambda self: 2)
        n_situations = property(lambda self: 0)

        def step(self, x):
            raise NotImplementedError

        def end_run(self):
            return None

        def symbol_of(self, situation_id):
            return np.zeros(2)

        def set_training(self, training):
            self.training = bool(training)

        def save(self, path):
            return save_npz_atomic(path, {"format": self.FORMAT, "version": 1, "dim": self.dim}, {})

        @classmethod
        def load(cls, path, training=False, **expected):
            with np.load(path):
                pass
            return cls(5, training=training, metadata=expected)

    register_identifier(ToyConfig, ToyIdentifier)
    try:
        yield ToyConfig, ToyIdentifier
    finally:
        unregister_identifier("toy")


def test_a_registered_kind_builds_loads_and_names_itself(tmp_path, toy_kind):
    ToyConfig, ToyIdentifier = toy_kind
    assert identifier_kinds() == ("paper", "filter", "toy")
    ident = make_identifier(5, kind="toy", training=False)
    assert type(ident) is ToyIdentifier and ident.training is False
    assert type(ToyConfig().build(3)) is ToyIdentifier and kind_of(ident) == "toy"
    assert config_from_dict({"kind": "toy", "n_inputs": 2}) == ToyConfig(n_inputs=2)
    loaded = load_identifier(ident.save(tmp_path / "toy.npz"), training=True, platform="p")
    assert type(loaded) is ToyIdentifier and loaded.training is True
    assert loaded.metadata == {"platform": "p"}
    register_identifier(ToyConfig, ToyIdentifier)  # the same pair again: nothing changes
    assert identifier_kinds() == ("paper", "filter", "toy")


def test_register_identifier_refuses_a_taken_kind_or_format(toy_kind):
    ToyConfig, ToyIdentifier = toy_kind

    class PaperAgain(PaperConfig):
        pass

    class SameFormat(ToyIdentifier):
        FORMAT = PAPER_FORMAT

    class OtherConfig(IdentifierConfig):
        kind = "other"

    msg = f"kind 'paper' / format {PAPER_FORMAT!r} is already registered as 'paper'"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier(PaperAgain, SituationIdentifier)
    msg = f"kind 'toy' / format {FILTER_FORMAT!r} is already registered as 'filter'"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier(ToyConfig, DynamicsIdentifier)
    msg = f"kind 'other' / format {PAPER_FORMAT!r} is already registered as 'paper'"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier(OtherConfig, SameFormat)
    msg = "kind 'other' / format 'tests.toy_identifier' is already registered as 'toy'"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier(OtherConfig, ToyIdentifier)
    assert identifier_kinds() == ("paper", "filter", "toy")
    assert identifier_class("paper") is SituationIdentifier and PaperConfig().build(2).dim == 2


def test_register_identifier_refuses_classes_that_are_not_a_config_and_an_identifier():
    with pytest.raises(TypeError, match="^config_cls must subclass IdentifierConfig, got "):
        register_identifier(dict, SituationIdentifier)
    with pytest.raises(TypeError, match="^config_cls must subclass IdentifierConfig, got "):
        register_identifier(PaperConfig(), SituationIdentifier)
    with pytest.raises(TypeError, match="^identifier_cls must subclass Identifier, got "):
        register_identifier(PaperConfig, NormalWishart)

    class Nameless(IdentifierConfig):
        pass

    msg = "a kind needs config_cls.kind and identifier_cls.FORMAT"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier(Nameless, SituationIdentifier)
    assert identifier_kinds() == ("paper", "filter")


def test_the_built_in_kinds_cannot_be_unregistered():
    for kind in ("paper", "filter"):
        with pytest.raises(ValueError, match=f"^the built-in kind '{kind}' cannot be removed$"):
            unregister_identifier(kind)
    with pytest.raises(ValueError, match=f"^{re.escape(BAD_KIND)}$"):
        unregister_identifier("bogus")
    assert identifier_kinds() == ("paper", "filter")


# ------------------------------------------------------------------ configs as plain settings
@pytest.mark.parametrize(
    "cfg",
    [
        PaperConfig(
            targets=("vx", "wz"), state_entries=("vx", "wz", "x"), select=(0, 2, 3),
            n_inputs=1, tau=3.5, symbol="onehot", symbol_kwargs={"max_situations": 6},
            detector="conditional", prior_kwargs={"kappa0": 0.5},
        ),
        FilterConfig(
            targets=("vx",), inputs="regressors", select=(4, 0, 1), n_inputs=2,
            em_windows=(7, 31), n_situations=3, symbol="bias", tied_slopes=False,
        ),
    ],
    ids=["paper", "filter"],
)  # fmt: skip
def test_a_config_round_trips_through_plain_settings(cfg):
    d = cfg.to_dict()
    assert d["kind"] == cfg.kind and d["select"] == list(cfg.select)
    assert d["targets"] == list(cfg.targets)
    assert all(not isinstance(v, tuple) for v in d.values())  # JSON-able: lists, not tuples
    back = config_from_dict(d)
    assert type(back) is type(cfg) and back == cfg
    assert type(cfg).from_dict({k: v for k, v in d.items() if k != "kind"}) == cfg
    own = cfg.own_settings()
    assert set(own) == set(d) - {"kind", "targets", "state_entries", "inputs"}
    assert all(own[k] == d[k] for k in own)


def test_the_filter_settings_normalise_sequences_to_tuples():
    d = FilterConfig(em_windows=[7, 31], select=[2, 0], n_inputs=1).to_dict()
    assert (d["em_windows"], d["select"]) == ([7, 31], [2, 0])
    back = config_from_dict(d)
    assert (back.em_windows, back.select) == ((7, 31), (2, 0))


@pytest.mark.parametrize("cls", [PaperConfig, FilterConfig])
def test_replace_and_from_dict_name_the_unknown_settings(cls):
    kind = cls.kind
    prefix = f"unknown {kind!r} identifier settings ['bogus', 'taux']; it has ["
    with pytest.raises(ValueError, match=f"^{re.escape(prefix)}") as e:
        cls().replace(taux=1.0, bogus=2, hazard_lambda=10.0)
    assert f"{sorted(cls.field_names())}" in str(e.value)
    with pytest.raises(ValueError, match=f"^{re.escape(prefix)}"):
        cls.from_dict({"taux": 1.0, "bogus": 2})
    with pytest.raises(ValueError, match=f"^{re.escape(prefix)}"):
        config_from_dict({"kind": kind, "taux": 1.0, "bogus": 2})
    assert cls().replace(hazard_lambda=10.0).hazard_lambda == 10.0


def test_replace_validates_the_new_value():
    with pytest.raises(ValueError, match=r"^tau must be finite > 0.0, got -1.0$"):
        PaperConfig().replace(tau=-1.0)
    with pytest.raises(ValueError, match=r"^confirm_prob must be in \[0, 1\), got 1.0$"):
        FilterConfig().replace(confirm_prob=1.0)


# ------------------------------------------------------------------ load_identifier
def test_load_identifier_loads_a_paper_file_frozen_or_training_as_asked(tmp_path):
    path = _saved_paper(tmp_path)
    ident = load_identifier(path)
    assert type(ident) is SituationIdentifier
    assert ident.dim == 2
    assert ident.config.tau == 50.0
    assert ident.training is False
    assert load_identifier(path, training=True).training is True
    assert load_identifier(path, training=False).training is False


def test_a_saved_paper_file_loads_with_the_config_it_was_saved_with(tmp_path):
    """All but the named entries (not saved: the selection they resolved to is)."""
    settings = dict(
        targets=("a",), state_entries=("a", "b"), tau=7.0, min_support=9, confirm=3,
        symbol="logmgf_multi", symbol_kwargs={"n_directions": 3}, shrinkage=0.3,
        match_window=12, max_run_length=None,
    )  # fmt: skip
    original = SituationIdentifier(2, prior=NormalWishart.from_data(np.eye(2)), **settings)
    loaded = load_identifier(original.save(tmp_path / "p.npz"))
    assert loaded.config == original.config.replace(targets=None, state_entries=None)
    assert loaded.config.warmup == 50 and loaded.config.max_run_length is None
    assert loaded.symbol_dim == original.symbol_dim == 3
    # the symbol's defaults too (an identifier built from them and from None is the same)
    plain = SituationIdentifier(2, prior=NormalWishart.from_data(np.eye(2)), tau=7.0)
    assert load_identifier(plain.save(tmp_path / "plain.npz")).config == plain.config


def test_a_saved_filter_file_loads_with_the_config_it_was_saved_with(tmp_path):
    original = _trained_filter(
        targets=("vx",), inputs="regressors", hazard_lambda=12.0, n_situations=2,
        em_windows=(5, 9), merge_below=0.5, symbol="bias", confirm_prob=0.25, seed=3,
    )  # fmt: skip
    loaded = load_identifier(original.save(tmp_path / "f.npz"))
    assert loaded.config.select == (0, 1, 2) and loaded.config.em_windows == (5, 9)
    assert loaded.config == original.config.replace(targets=None, inputs="state")
    assert loaded.symbol_dim == original.symbol_dim == 1


def test_load_identifier_checks_the_expected_metadata_of_either_kind(tmp_path):
    for path in (_saved_paper(tmp_path), _saved_filter(tmp_path)):
        assert load_identifier(path, platform="ground").metadata == {"platform": "ground"}
        with pytest.raises(ValueError, match=f"^{re.escape(PLATFORM_MISMATCH)}$"):
            load_identifier(path, platform="quad")


def test_load_identifier_checks_the_featurizer_dim_of_a_paper_file(tmp_path):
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
    msg = f"{path} has {PAPER_FORMAT} version 99; this code reads <= 1"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        load_identifier(path)


@pytest.mark.parametrize("fmt", ["sa_agents.situation_library", None])
def test_a_file_of_another_kind_names_both_identifier_formats(tmp_path, fmt):
    path = save_npz_atomic(tmp_path / "o.npz", {"format": fmt, "version": 1}, {})
    msg = (
        f"{path} holds {fmt!r}, expected a situation identifier "
        f"(one of [{PAPER_FORMAT!r}, {FILTER_FORMAT!r}])"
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


# ------------------------------------------------------------------ symbol_dim
@pytest.mark.parametrize("settings", [{}, {"kind": "paper"}, {"symbol_kwargs": None}])
def test_the_paper_identifier_symbol_defaults_to_one_logmgf_entry(settings):
    assert config_from_dict(settings).symbol_dim() == 1
    assert config_from_dict(settings).symbol_dim(9) == 1


def test_the_paper_mean_symbol_needs_the_vector_length():
    with pytest.raises(ValueError, match=f"^{re.escape(MEAN_NEEDS)}$"):
        config_from_dict({"symbol": "mean"}).symbol_dim()
    with pytest.raises(ValueError, match=f"^{re.escape(MEAN_NEEDS)}$"):
        config_from_dict({"kind": "paper", "symbol": "mean"}).symbol_dim()


def test_the_paper_mean_symbol_is_as_long_as_the_modelled_entries():
    assert PaperConfig(symbol="mean").symbol_dim(7) == 7
    assert PaperConfig(symbol="mean", select=(0, 3, 4)).symbol_dim(7) == 3
    residual = dict(detector="conditional", library_model="residual", n_inputs=2)
    assert PaperConfig(symbol="mean", select=(0, 3, 4, 6), **residual).symbol_dim(7) == 2
    assert PaperConfig(symbol="mean", **residual).symbol_dim(7) == 5


def test_the_filter_posterior_and_onehot_symbols_are_max_situations_long():
    assert config_from_dict({"kind": "filter"}).symbol_dim() == 8
    assert FilterConfig(symbol="posterior", max_situations=3).symbol_dim() == 3
    assert FilterConfig(symbol="onehot", max_situations=5).symbol_dim(40) == 5


def test_the_filter_logmgf_symbol_is_one_entry_whatever_max_situations():
    assert FilterConfig(symbol="logmgf").symbol_dim() == 1
    assert FilterConfig(symbol="logmgf", max_situations=3).symbol_dim(9) == 1


def test_the_filter_bias_symbol_is_as_long_as_the_targets():
    assert FilterConfig(symbol="bias", select=[0, 1, 2, 3, 4], n_inputs=2).symbol_dim() == 3
    assert FilterConfig(symbol="bias", select=(4, 0), n_inputs=1).symbol_dim() == 1
    # without a selection every entry is kept: the vector length minus the regressors
    assert FilterConfig(symbol="bias", n_inputs=2).symbol_dim(6) == 4
    assert FilterConfig(symbol="bias", select=(4, 0, 1), n_inputs=1).symbol_dim(9) == 2


@pytest.mark.parametrize(
    "given",
    [{}, {"select": [0, 1, 2]}, {"n_inputs": 1}, {"select": None, "n_inputs": 1}],
    ids=["neither", "select only", "n_inputs only", "select None"],
)
def test_the_filter_bias_symbol_size_needs_select_and_n_inputs(given):
    with pytest.raises(ValueError, match=f"^{re.escape(BIAS_NEEDS)}$"):
        config_from_dict({"kind": "filter", "symbol": "bias", **given}).symbol_dim()


@pytest.mark.parametrize(
    "dim, settings, want",
    [
        (5, {}, 1),
        (5, {"symbol": "logmgf_multi", "symbol_kwargs": {"n_directions": 3}}, 3),
        (5, {"symbol": "onehot", "symbol_kwargs": {"max_situations": 6}}, 6),
        (5, {"symbol": "mean"}, 5),
        (4, {"kind": "filter", "n_inputs": 2}, 8),
        (4, {"kind": "filter", "n_inputs": 2, "symbol": "onehot", "max_situations": 3}, 3),
        (4, {"kind": "filter", "n_inputs": 2, "symbol": "logmgf", "max_situations": 3}, 1),
        (6, {"kind": "filter", "n_inputs": 2, "symbol": "bias", "select": [0, 1, 2, 3, 5]}, 3),
        (6, {"kind": "filter", "n_inputs": 2, "symbol": "bias"}, 4),
    ],
)
def test_symbol_dim_matches_the_identifier_it_describes(dim, settings, want):
    assert config_from_dict(settings).symbol_dim(dim) == want
    assert make_identifier(dim, **settings).symbol_dim == want
    assert make_identifier(dim, settings).symbol_dim == want
