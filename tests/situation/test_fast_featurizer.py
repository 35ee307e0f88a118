"""The vectorised featurizer and the tracker's hot path give exactly the old vectors."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

import sa_envs
from sa_agents.situation import TransitionFeaturizer
from sa_agents.situation.tracker import SituationTracker, action_vector
from sa_envs.core.control import checked_action

PLATFORMS = (
    "sa_envs/UGV-Terrain-D1-v0",
    "sa_envs/QuadX-GatesWind-E3-v0",
    "sa_envs/ASV-LakeWaves-v0",
)


def _reference(feat: TransitionFeaturizer, s: np.ndarray) -> np.ndarray:
    """The featurizer as it was: a Python loop over the state entries."""
    pos = set(feat.layout.position) - set(feat.layout.indices(*feat.keep_positions))
    ang = set(feat.layout.angles)
    out = []
    for i in range(feat.layout.size):
        if i in ang:
            out += [np.sin(s[i]), np.cos(s[i])]
        elif i not in pos:
            out.append(s[i])
    return np.array(out, dtype=np.float64)


@pytest.mark.parametrize("env_id", PLATFORMS)
@pytest.mark.parametrize("keep", [(), ("z",)])
def test_vectorised_features_equal_the_loop_bit_for_bit(env_id, keep):
    p = sa_envs.platform_for(env_id)
    feat = TransitionFeaturizer(p.state_layout, p.action_dim, keep_positions=keep)
    rng = np.random.default_rng(0)
    for _ in range(300):
        s1, s2 = (rng.normal(size=p.state_layout.size) * 10 ** rng.uniform(-4, 3) for _ in "ab")
        a = rng.normal(size=p.action_dim)
        want = np.concatenate([_reference(feat, s1), a, _reference(feat, s2)])
        got = feat(s1, a, s2)
        assert got.dtype == np.float64 and got.shape == (feat.dim,)
        assert np.array_equal(got, want)
        assert np.array_equal(feat.state_features(s2), _reference(feat, s2))


def test_featurizer_still_validates_its_input():
    p = sa_envs.platform_for(PLATFORMS[1])
    feat = TransitionFeaturizer(p.state_layout, p.action_dim)
    s = np.zeros(p.state_layout.size)
    with pytest.raises(ValueError, match="non-finite"):
        feat(s, np.zeros(p.action_dim), np.full_like(s, np.nan))
    with pytest.raises(ValueError, match="shape"):
        feat(s[:-1], np.zeros(p.action_dim), s)
    with pytest.raises(ValueError, match="action must have length"):
        feat(s, np.zeros(p.action_dim + 1), s)
    with pytest.raises(ValueError, match="non-finite"):
        feat(s, np.full(p.action_dim, np.inf), s)


class _Recorder:
    """An identifier stand-in that records the vectors it is given."""

    def __init__(self, dim: int):
        self.dim, self.symbol_dim, self.xs = dim, 1, []

    def step(self, x):
        from sa_agents.situation.tracker import no_situation

        self.xs.append(np.array(x))
        return no_situation(np.zeros(1))

    def end_run(self):
        return None

    def symbol_of(self, situation_id):
        return np.zeros(1)


def test_tracker_hot_path_gives_the_featurizers_vectors():
    p = sa_envs.platform_for(PLATFORMS[1])
    feat = TransitionFeaturizer(p.state_layout, p.action_dim)
    space = spaces.Box(-1.0, 1.0, (p.action_dim,), dtype=np.float32)
    rec = _Recorder(feat.dim)
    tr = SituationTracker(feat, rec, action_space=space)
    rng = np.random.default_rng(1)
    states = rng.normal(size=(40, p.state_layout.size))
    actions = rng.normal(size=(40, p.action_dim)) * 2  # some outside the box: clipped
    want = []
    tr.reset(states[0])
    for t in range(1, 40):
        if t == 20:  # a new episode: the cached features are not reused across it
            tr.reset(states[t])
            continue
        prev = states[t - 1]
        tr.step(actions[t], states[t], prev_state=prev if t % 7 == 0 else None)
        want.append(feat(prev, checked_action(actions[t], space), states[t]))
    assert len(rec.xs) == len(want)
    for got, w in zip(rec.xs, want, strict=True):
        assert np.array_equal(got, w)


def test_tracker_rejects_bad_actions_like_the_env():
    p = sa_envs.platform_for(PLATFORMS[1])
    feat = TransitionFeaturizer(p.state_layout, p.action_dim)
    space = spaces.Box(-1.0, 1.0, (p.action_dim,), dtype=np.float32)
    tr = SituationTracker(feat, _Recorder(feat.dim), action_space=space)
    s = np.zeros(p.state_layout.size)
    tr.reset(s)
    for bad, msg in ((np.full(p.action_dim, np.nan), "finite"), (np.zeros(3), "shape"),
                     (0.5, "shape")):  # fmt: skip
        with pytest.raises(ValueError, match=msg):
            tr.step(bad, s)
        with pytest.raises(ValueError, match=msg):
            action_vector(bad, space)
    # a finite action outside the box is clipped, as the env applies it
    a = np.array([5.0, -5.0, 0.25, 0.0])
    assert np.array_equal(action_vector(a, space), np.clip(a, -1, 1))


def test_tracker_hot_path_with_the_ground_robots_regressors_gives_the_same_vectors():
    """The UGV default featurizer (inverse-dynamics regressors, which need the raw states)
    is on the hot path too: each state featurized once, the vectors bit-identical."""
    from sa_agents.situation.config import FilterConfig
    from sa_agents.situation.regressor_features import RegressorFeaturizer

    p = sa_envs.platform_for(PLATFORMS[0])
    feat = FilterConfig(inputs="regressors").featurizer(p)
    assert type(feat) is RegressorFeaturizer
    space = spaces.Box(-1.0, 1.0, (p.action_dim,), dtype=np.float32)
    rec = _Recorder(feat.dim)
    tr = SituationTracker(feat, rec, action_space=space)
    assert tr._fast
    rng = np.random.default_rng(2)
    states = rng.normal(size=(60, p.state_layout.size))
    actions = rng.normal(size=(60, p.action_dim)) * 2
    want = []
    tr.reset(states[0])
    for t in range(1, 60):
        if t == 30:
            tr.reset(states[t])
            continue
        prev = states[t - 1]
        tr.step(actions[t], states[t], prev_state=prev if t % 7 == 0 else None)
        want.append(feat(prev, checked_action(actions[t], space), states[t]))
    assert len(rec.xs) == len(want) == 58
    for got, w in zip(rec.xs, want, strict=True):
        assert np.array_equal(got, w)
    with pytest.raises(ValueError, match="non-finite"):
        tr.step(actions[1], np.full(p.state_layout.size, np.nan))
