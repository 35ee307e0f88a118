"""Rendering on every platform: headless frames, a QuadX camera that shows the scene, no
crash for ``render_mode="human"`` without a display, and the episode-recording example."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet
import pytest
from PIL import Image

import sa_envs  # noqa: F401  (registers the IDs)
from sa_envs.core.display import gui_for, has_display
from sa_envs.quadx.explorer import HOVER_THRUST

ROOT = Path(__file__).resolve().parents[2]
QUADX = "sa_envs/QuadX-GatesWind-E1-v0"
HOVER = np.array([0.0, 0.0, 0.0, HOVER_THRUST], dtype=np.float32)


def _no_display(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("sys.platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)


def test_gui_only_for_human_with_a_display(monkeypatch):
    _no_display(monkeypatch)
    assert not has_display()
    assert gui_for(None) is False and gui_for("rgb_array") is False
    with pytest.warns(RuntimeWarning, match="needs a display"):
        assert gui_for("human", "X") is False
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert has_display() and gui_for("human") is True
    monkeypatch.delenv("WAYLAND_DISPLAY")
    monkeypatch.setattr("sys.platform", "darwin")  # no X needed there
    assert has_display()


@pytest.mark.parametrize(
    "env_id, shape",
    [
        ("sa_envs/UGV-Terrain-D1-v0", (240, 320, 3)),
        (QUADX, (480, 480, 3)),
        ("sa_envs/ASV-LakeWaves-v0", (240, 320, 3)),
    ],
)
def test_rgb_array_frame_on_every_platform(env_id, shape):
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        obs, info = env.reset(seed=0)
        env.step(HOVER if "QuadX" in env_id else np.zeros(2, dtype=np.float32))
        frame = env.render()
    finally:
        env.close()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8 and frame.shape == shape
    assert frame.std() > 5.0


def _green(frame: np.ndarray) -> np.ndarray:
    """Pixels of PyFlyt's next-gate colour (pure green, shaded)."""
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    return (g > 100) & (g > 2 * r) & (g > 2 * b)


def test_quadx_frame_shows_the_drone_and_the_next_gate():
    """PyFlyt's frame came from the drone's own camera and showed only the floor."""
    env = gym.make(QUADX, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        for _ in range(5):
            env.step(HOVER)
        frame = env.render()
        assert _green(frame).sum() > 50  # the next gate is in view
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # not a two-tone floor
        # move the drone's body away without stepping: the camera (from the last state)
        # stays put, so the pixels that change are the drone's
        aviary = env.unwrapped.env
        drone = aviary.drones[0].Id
        aviary.resetBasePositionAndOrientation(drone, [50.0, 50.0, 50.0], [0, 0, 0, 1])
        without = env.render()
    finally:
        env.close()
    changed = np.any(frame != without, axis=-1)
    assert changed.sum() > 100
    rows, cols = np.nonzero(changed)
    h, w = changed.shape
    assert rows.min() > 0.2 * h and cols.min() > 0.2 * w and cols.max() < 0.8 * w  # centred


def test_quadx_render_is_none_without_a_frame_mode():
    env = gym.make(QUADX)
    try:
        assert env.unwrapped.render() is None  # before reset
        env.reset(seed=0)
        assert env.unwrapped.render() is None
    finally:
        env.close()


def test_quadx_human_without_a_display_warns_and_runs_headless(monkeypatch):
    """pybullet's GUI without a display killed Python (or hung) in gymnasium's check_env,
    whose render check makes a "human" env. GUI connections are turned into DIRECT ones
    here, so a regression fails this test (the Aviary asked for a GUI) instead of killing
    the test session."""
    from gymnasium.utils.env_checker import check_env

    _no_display(monkeypatch)
    monkeypatch.setattr(pybullet, "GUI", pybullet.DIRECT)
    with pytest.warns(RuntimeWarning, match="needs a display"):
        env = gym.make(QUADX, render_mode="human")
    try:
        env.reset(seed=0)
        assert env.unwrapped.env.render is False  # PyFlyt's Aviary was not asked for a GUI
        assert env.render() is None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(env.unwrapped)  # render check included: makes "human" and "rgb_array"
    finally:
        env.close()


def _render_episode_module():
    path = ROOT / "examples" / "render_episode.py"
    spec = importlib.util.spec_from_file_location("render_episode", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_render_episode_writes_a_gif_and_a_png(tmp_path, capsys):
    script = _render_episode_module()
    out, png = tmp_path / "asv.gif", tmp_path / "img" / "asv.png"
    args = ["--env", "sa_envs/ASV-LakeWaves-v0", "--steps", "4", "--out", str(out)]
    assert script.main([*args, "--png", str(png)]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == 5 and gif.size == (320, 240)
        assert gif.info["duration"] == 100  # the ASV's 10 Hz control rate
    with Image.open(png) as img:
        assert img.size == (320, 240)
    assert "5 frames 320x240 (4 env steps, 0.4 s)" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="unknown env"):
        script.main(["--env", "nope", "--out", str(out)])
    with pytest.raises(SystemExit, match="gif or .mp4"):
        script.main([*args[:2], "--out", str(tmp_path / "a.avi")])


def test_gif_keeps_real_time_with_whole_hundredths():
    stride = _render_episode_module().gif_stride
    assert stride(0.1) == 1  # ground robot, boat: 10 Hz
    assert stride(0.025) == 2  # quadrotor: 40 Hz -> 20 fps at 50 ms
    assert stride(0.005) == 4
    assert stride(1 / 30) * (1 / 30) >= 0.02


def test_rgb_array_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        env = gym.make(QUADX, render_mode="rgb_array")
        env.close()
