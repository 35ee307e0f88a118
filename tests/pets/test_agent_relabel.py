"""Active SA-PETS with the dynamics filter retrains on symbols of the current library.

The filter's EM refits renumber its entries while it learns, so the symbol recorded with a
transition stops meaning what it meant; before every retraining the agent relabels its
buffer under the library as it is (frozen, nothing learned), as the passive mode does.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import sa_envs  # noqa: F401  (registers the IDs)
from sa_agents.pets.agent import FORMAT, VERSION, SAPETSAgent
from sa_agents.pets.buffer import annotate_situations
from sa_agents.situation import TransitionFeaturizer
from sa_agents.situation.dynamics_identifier import DynamicsIdentifier
from sa_agents.util import load_npz_checked, save_npz_atomic
from sa_envs.core.state import UGV_STATE_LAYOUT
from tests.pets.test_agent import UGV, tiny_config


def _filter_settings() -> dict:
    feat = TransitionFeaturizer(UGV_STATE_LAYOUT, 2)
    return {
        "kind": "filter",
        "select": feat.dynamics_selection(("vx", "vy", "wz")),
        "n_inputs": feat.input_dim,
        "n_situations": 2,
        "warmup": 60,
        "refit_min": 100,
        "refit_every": 100,  # a refit about every episode: the ids move under the buffer
    }


@pytest.fixture
def trained():
    """An agent after three active episodes of 120 steps (the first at random)."""
    env = gym.make(UGV)
    agent = SAPETSAgent(env, tiny_config(identifier=_filter_settings()))
    recorded: list[np.ndarray] = []
    fit = agent.model.fit

    def spy(*args, **kw):  # the symbols each retraining is given
        recorded.append(np.array(kw["symbols"]))
        return fit(*args, **kw)

    relabels: list[tuple[np.ndarray, np.ndarray]] = []  # the buffer's symbols around each
    relabel = agent.relabel_buffer

    def spy_relabel():
        before = agent.buffer.symbols.copy()
        relabel()
        relabels.append((before, agent.buffer.symbols.copy()))

    agent.model.fit = spy
    agent.relabel_buffer = spy_relabel
    agent.train(episodes=3, seed=5, max_steps=120)
    yield agent, recorded, relabels
    env.close()


def _frozen_pass(agent: SAPETSAgent):
    """The reference: a frozen copy of the identifier run over the buffer, episode by
    episode, and its MAP segmentation."""
    twin = agent.identifier.frozen_copy()
    feat = agent.tracker.featurizer
    online, _ = annotate_situations(agent.buffer, agent.layout, twin, feat)
    seg, _ = annotate_situations(agent.buffer, agent.layout, twin, feat, labels="segment")
    return online.symbols, seg.situation_ids


def test_retraining_relabels_the_buffer_under_the_current_library(trained):
    agent, fits, relabels = trained
    assert isinstance(agent.identifier, DynamicsIdentifier) and len(agent.identifier.library)
    # two retrainings (before episodes 1 and 2), each on the relabelled buffer
    assert len(fits) == len(relabels) == 2
    for fitted, (_, after) in zip(fits, relabels, strict=True):
        np.testing.assert_array_equal(fitted, after)
    # the random first episode's first 60 rows (the warm-up) were recorded before any
    # situation existed (zeros); relabelled, they carry a belief over the entries
    before, after = relabels[0]
    warm = slice(0, _filter_settings()["warmup"])
    np.testing.assert_array_equal(before[warm], 0.0)
    np.testing.assert_array_equal(after[0], 0.0)  # before an episode's first transition
    assert np.abs(after[1 : warm.stop]).sum(axis=1).min() > 0
    assert np.abs(after - before).max() > 0.1  # and rows after it changed meaning too
    agent.tracker.reset()  # close the last run now (the retraining would, first)
    lib = [e.M.copy() for e in agent.identifier.library.entries]
    agent.train_model()
    want_symbols, want_ids = _frozen_pass(agent)
    np.testing.assert_array_equal(agent.buffer.symbols, want_symbols)
    np.testing.assert_array_equal(agent.buffer.situation_ids, want_ids)
    np.testing.assert_array_equal(fits[-1], want_symbols)  # what the model was fitted on
    # the identifier itself learned nothing from the relabelling
    assert agent.identifier.training
    after = [e.M for e in agent.identifier.library.entries]
    assert len(after) == len(lib) and all(
        np.array_equal(a, b) for a, b in zip(after, lib, strict=True)
    )


def test_relabel_off_keeps_the_recorded_symbols():
    env = gym.make(UGV)
    agent = SAPETSAgent(env, tiny_config(identifier=_filter_settings(), relabel=False))
    agent.train(episodes=3, seed=5, max_steps=120)
    before = agent.buffer.symbols.copy()
    agent.train_model()
    env.close()
    np.testing.assert_array_equal(agent.buffer.symbols, before)


def test_relabel_needs_a_dynamics_identifier():
    env = gym.make(UGV)
    agent = SAPETSAgent(env, tiny_config())  # the paper's identifier
    with pytest.raises(TypeError, match="relabel_buffer needs a DynamicsIdentifier, got "):
        agent.relabel_buffer()
    env.close()


def test_frozen_copy_steps_without_touching_the_original(trained):
    agent, _, _ = trained
    ident = agent.identifier
    state = (ident.training, len(ident._buffer), ident._episode, ident._since_refit)
    entries = [e.M.copy() for e in ident.library.entries]
    twin = ident.frozen_copy()
    assert not twin.training and twin.library.frozen and not ident.library.frozen
    assert [e.M.tolist() for e in twin.library.entries] == [m.tolist() for m in entries]
    feat = agent.tracker.featurizer
    b = agent.buffer
    for t in range(50):
        twin.step(feat(b.states[t], b.actions[t], b.next_states[t]))
    twin.end_run()
    assert (ident.training, len(ident._buffer), ident._episode, ident._since_refit) == state
    assert all(np.array_equal(e.M, m) for e, m in zip(ident.library.entries, entries, strict=True))


def _rewrite_config(src, dst, **changes):
    """A copy of a saved agent with its header's config changed (``None``: key removed)."""
    header, arrays = load_npz_checked(src, FORMAT, VERSION)
    for k, v in changes.items():
        if v is None:
            header["config"].pop(k)
        else:
            header["config"][k] = v
    return save_npz_atomic(dst, header, arrays)


def test_the_relabel_setting_is_saved_and_checked(tmp_path):
    env = gym.make(UGV)
    agent = SAPETSAgent(env, tiny_config(identifier=_filter_settings(), relabel=False))
    saved = agent.save(tmp_path / "agent.npz")
    assert SAPETSAgent.load(saved, env).config.relabel is False
    old = _rewrite_config(saved, tmp_path / "old.npz", relabel=None)  # a file from before it
    assert SAPETSAgent.load(old, env).config.relabel is True
    bad = _rewrite_config(saved, tmp_path / "bad.npz", relabel="no")
    with pytest.raises(ValueError, match=r"config\['relabel'\] must be true or false, got 'no'"):
        SAPETSAgent.load(bad, env)
    env.close()


# ------------------------------------------------------------------------- final fit
def _counting_fits(agent: SAPETSAgent) -> list[int]:
    """Record the buffer size of every fit from now on."""
    sizes: list[int] = []
    fit = agent.model.fit

    def spy(states, *args, **kw):
        sizes.append(len(states))
        return fit(states, *args, **kw)

    agent.model.fit = spy
    return sizes


@pytest.mark.parametrize("identifier", ["filter", "paper"])
def test_the_test_phase_starts_with_a_fit_on_everything_training_collected(identifier):
    env = gym.make(UGV)
    settings = _filter_settings() if identifier == "filter" else None
    agent = SAPETSAgent(env, tiny_config(**({"identifier": settings} if settings else {})))
    agent.train(episodes=3, seed=5, max_steps=120)
    fits = _counting_fits(agent)
    agent.evaluate(episodes=1, max_steps=20)
    # one fit, on all three episodes (the last one's 120 rows included), under the library
    # as the freeze left it (evaluate switches the identifier back to training afterwards)
    assert fits == [360] and len(agent.buffer) == 360
    assert agent.history[-2]["phase"] == "final fit" and agent.history[-2]["steps"] == 360
    if identifier == "filter":
        want_symbols, want_ids = _frozen_pass(agent)
        np.testing.assert_array_equal(agent.buffer.symbols, want_symbols)
        np.testing.assert_array_equal(agent.buffer.situation_ids, want_ids)
    agent.evaluate(episodes=1, max_steps=20)  # nothing new since: no other fit
    assert fits == [360]
    env.close()


def test_no_final_fit_when_turned_off_or_after_loading(tmp_path):
    env = gym.make(UGV)
    agent = SAPETSAgent(env, tiny_config(final_fit=False))
    agent.train(episodes=2, seed=5, max_steps=60)
    fits = _counting_fits(agent)
    agent.evaluate(episodes=1, max_steps=10)
    assert fits == []
    on = SAPETSAgent(env, tiny_config())
    on.train(episodes=2, seed=5, max_steps=60)
    on.evaluate(episodes=1, max_steps=10)  # the final fit, then saved with its buffer
    again = SAPETSAgent.load(on.save(tmp_path / "agent.npz"), env)
    assert again.config.final_fit is True
    fits = _counting_fits(again)
    again.evaluate(episodes=1, max_steps=10)  # the saved model already saw the saved buffer
    assert fits == []
    env.close()


def test_a_wrapped_env_relabels_and_refits_with_the_wrappers_identifier():
    """With SituationObservationWrapper the identifier and its tracker are the wrapper's;
    the agent relabels with them and leaves the wrapper's run to the wrapper."""
    from sa_agents import SituationObservationWrapper

    settings = {k: v for k, v in _filter_settings().items() if k != "kind"}
    wrapped = SituationObservationWrapper(gym.make(UGV), preset="filter", **settings)
    agent = SAPETSAgent(wrapped, tiny_config(identifier=_filter_settings()))
    assert agent.identifier is wrapped.identifier
    assert isinstance(agent.identifier, DynamicsIdentifier)
    agent.train(episodes=3, seed=5, max_steps=120)
    fits = _counting_fits(agent)
    agent.evaluate(episodes=1, max_steps=20)
    assert fits == [360]
    want_symbols, want_ids = _frozen_pass(agent)
    np.testing.assert_array_equal(agent.buffer.symbols, want_symbols)
    np.testing.assert_array_equal(agent.buffer.situation_ids, want_ids)
    wrapped.close()
