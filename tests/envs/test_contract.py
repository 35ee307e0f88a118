"""The environment contract every registered ``sa_envs`` ID must keep (the wrapper relies on it)."""

import re

import gymnasium as gym
import numpy as np
import pytest

import sa_envs
from sa_agents import SituationObservationWrapper
from sa_envs.core import StateLayout


def test_ids_are_registered():
    assert len(sa_envs.ENV_IDS) == len(set(sa_envs.ENV_IDS)) > 0
    for env_id in sa_envs.ENV_IDS:
        assert env_id.startswith("sa_envs/") and env_id in gym.registry


@pytest.mark.parametrize("env_id", sa_envs.ENV_IDS)
def test_state_latent_contract_and_wrapper(env_id):
    env = gym.make(env_id)
    try:
        layout = env.unwrapped.state_layout
        # the 12 pose and velocity entries every platform has; the ground robot adds its
        # four motor readings after them
        assert isinstance(layout, StateLayout) and layout.size == (16 if "UGV" in env_id else 12)
        assert len(layout.position) == 3 and len(layout.angles) == 3
        obs, info = env.reset(seed=0)
        env.action_space.seed(0)
        assert env.observation_space.contains(obs)
        for _ in range(5):
            obs, _, term, trunc, info = env.step(env.action_space.sample())
            s = info["state"]
            assert isinstance(s, np.ndarray) and s.shape == (layout.size,)
            assert s.dtype == np.float64
            assert isinstance(info["latent"], int) and isinstance(info["latent_name"], str)
            if term or trunc:
                break
    finally:
        env.close()
    wrapped = SituationObservationWrapper(gym.make(env_id), preset="paper", warmup=3)
    try:
        obs, info = wrapped.reset(seed=0)
        wrapped.action_space.seed(0)
        assert obs.shape == (wrapped.env.observation_space.shape[0] + 1,)
        for _ in range(5):
            obs, _, term, trunc, info = wrapped.step(wrapped.action_space.sample())
            assert wrapped.observation_space.contains(obs)
            assert info["situation"]["run_length"] >= 1
            if term or trunc:
                break
    finally:
        wrapped.close()


_PLATFORM_NAMES = {"UGV": "ugv", "QuadX": "quadx", "ASV": "asv"}


@pytest.mark.parametrize("env_id", sa_envs.ENV_IDS)
def test_every_id_keeps_the_published_contract(env_id):
    """``sa_envs.check_env``: descriptor, state, latent and the uniform info keys."""
    env = gym.make(env_id)
    try:
        sa_envs.check_env(env, steps=8)
        p = env.unwrapped.platform
        assert p is sa_envs.platform_for(env_id) or p == sa_envs.platform_for(env_id)
        assert sa_envs.platform_for(env) is p and sa_envs.platform_for(p) is p
        family = env_id.split("/")[1].split("-")[0]
        assert p.name == _PLATFORM_NAMES[family]
        assert p.state_layout is env.unwrapped.state_layout
        assert p.control_dt == {"ugv": 0.1, "quadx": 0.025, "asv": 0.1}[p.name]
    finally:
        env.close()


class _NoPlatform(gym.Env):
    observation_space = gym.spaces.Box(-1, 1, (2,))
    action_space = gym.spaces.Box(-1, 1, (2,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(2, np.float32), {}

    def step(self, action):
        return np.zeros(2, np.float32), 0.0, False, False, {}


def test_check_env_names_the_broken_promise():
    with pytest.raises(AssertionError, match="no platform descriptor"):
        sa_envs.check_env(_NoPlatform())
    with pytest.raises(TypeError, match="no platform descriptor"):
        sa_envs.platform_of(_NoPlatform())
    env = gym.make("sa_envs/ASV-LakeWaves-v0")
    try:
        inner = env.unwrapped
        real_info = inner._info

        def without_crashed(*a, **kw):
            info = real_info(*a, **kw)
            info.pop("crashed")
            return info

        inner._info = without_crashed
        with pytest.raises(AssertionError, match="reset: info lacks 'crashed'"):
            sa_envs.check_env(env)
    finally:
        env.close()


def test_platform_descriptor_rejects_bad_fields():
    from sa_envs.ugv.platform import UGV

    with pytest.raises(ValueError, match="control_dt"):
        UGV.with_(control_dt=0.0)
    with pytest.raises(ValueError, match="does not apply to platform 'quadx'"):
        sa_envs.platform_for("sa_envs/QuadX-GatesWind-E1-v0").model("pe_y")


def test_identifier_presets_are_checked_against_the_platform():
    """A platform's identifier presets (registered in sa_agents, by platform name) need a
    'paper' preset, typed configs, and only state entries the platform has; a platform's
    presets are not replaced by accident. Checked on a renamed copy of the ground robot, so
    its own presets stay."""
    from sa_agents.situation.config import FilterConfig, PaperConfig
    from sa_agents.situation.presets import identifier_presets, register_identifier_presets
    from sa_envs.ugv.platform import UGV

    before = dict(identifier_presets(UGV))
    copy = UGV.with_(name="ugv-preset-checks")
    msg = "ugv-preset-checks: identifier presets need a 'paper' preset"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier_presets(copy, {"dynamics": PaperConfig()})
    msg = "ugv-preset-checks: paper: paper preset names unknown state entry 'vq'"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier_presets(copy, {"paper": PaperConfig(targets=("vq",))})
    msg = "ugv-preset-checks: f: filter preset names unknown state entry 'vq'"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier_presets(
            copy, {"paper": PaperConfig(), "f": FilterConfig(state_entries=("vx", "vq"))}
        )
    msg = "ugv-preset-checks: preset 'paper' must be an IdentifierConfig"
    with pytest.raises(TypeError, match=f"^{re.escape(msg)}$"):
        register_identifier_presets(copy, {"paper": {"tau": 80.0}})
    with pytest.raises(TypeError, match="^platform must be a Platform, got str$"):
        register_identifier_presets("ugv", {"paper": PaperConfig()})
    # none of those registered anything: an unknown platform has the paper's defaults only
    assert dict(identifier_presets(copy)) == {"paper": PaperConfig()}
    msg = "platform 'ugv' has presets already (replace=True)"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        register_identifier_presets(UGV, {"paper": PaperConfig()})
    assert dict(identifier_presets(UGV)) == before
    assert set(before) == {"paper", "filter", "dynamics"}
