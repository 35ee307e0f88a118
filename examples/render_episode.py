"""Record a short episode of any ``sa_envs`` ID as an animated GIF (or MP4), headless.

The robot is driven by its platform's exploratory policy (``env.unwrapped.platform``), so it
moves the way data collection moves it; frames come from ``render_mode="rgb_array"``
(pybullet's TinyRenderer, no display needed) and play in real time. GIFs are written with
Pillow (a matplotlib dependency, so nothing extra to install); GIF delays are whole
hundredths of a second, so a 40 Hz env keeps every second frame (20 fps) rather than play
25% fast. ``.mp4`` needs ``imageio`` with its ffmpeg plugin and keeps every frame.

    python examples/render_episode.py --env sa_envs/QuadX-GatesWind-E1-v0 [--steps 120]
        [--seed 0] [--out results/videos/quadx.gif] [--png docs/img/quadx.png]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import Image

import sa_envs
from sa_envs.core.platform import platform_of


def record(env_id: str, steps: int, seed: int) -> tuple[list[np.ndarray], float]:
    """Frames of one episode (at most ``steps`` steps after the reset) and seconds per frame."""
    if env_id not in sa_envs.ENV_IDS:
        raise SystemExit(f"unknown env {env_id!r}; choose from {', '.join(sa_envs.ENV_IDS)}")
    if steps < 1:
        raise SystemExit(f"--steps must be >= 1, got {steps}")
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        platform = platform_of(env)
        policy = platform.explorer()
        policy.reset()
        rng = np.random.default_rng(seed)
        obs, info = env.reset(seed=seed)
        frames = [env.render()]
        for _ in range(steps):
            action = np.asarray(policy(obs, info, rng), dtype=np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            frames.append(env.render())
            if terminated or truncated:
                break
    finally:
        env.close()
    return frames, platform.control_dt


def gif_stride(frame_s: float) -> int:
    """Keep every k-th frame, k the smallest (up to 10) that makes ``k * frame_s`` a whole
    number of hundredths of a second and at least 0.02 s (viewers play faster GIFs at 0.1 s)."""
    for k in range(1, 11):
        cs = k * frame_s * 100
        if cs >= 2 - 1e-9 and abs(cs - round(cs)) < 1e-6:
            return k
    return max(1, math.ceil(0.02 / frame_s))


def write_video(frames: list[np.ndarray], frame_s: float, out: Path) -> int:
    """Write a GIF (Pillow) or MP4 (imageio); returns the number of frames written."""
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    if suffix == ".gif":
        k = gif_stride(frame_s)
        images = [Image.fromarray(f) for f in frames[::k]]
        delay_ms = round(k * frame_s * 1000)
        images[0].save(out, save_all=True, append_images=images[1:], duration=delay_ms, loop=0)
        return len(images)
    if suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise SystemExit("writing .mp4 needs `pip install imageio[ffmpeg]`; use .gif") from None
        imageio.mimwrite(out, frames, fps=1.0 / frame_s)
        return len(frames)
    raise SystemExit(f"--out must end in .gif or .mp4, got {out}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", required=True, help="an ID from sa_envs.ENV_IDS")
    ap.add_argument("--steps", type=int, default=100, help="env steps to record (default 100)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="output .gif or .mp4 (default: results/videos/<env>.gif)")
    ap.add_argument("--png", help="also save the middle frame as a PNG here")
    args = ap.parse_args(argv)
    name = args.env.replace("sa_envs/", "").replace("/", "_")
    out = Path(args.out or f"results/videos/{name}.gif")
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise SystemExit(f"--out must end in .gif or .mp4, got {out}")
    t0 = time.perf_counter()
    frames, frame_s = record(args.env, args.steps, args.seed)
    written = write_video(frames, frame_s, out)
    if args.png:
        Path(args.png).parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(frames[len(frames) // 2]).save(args.png)
    h, w, _ = frames[0].shape
    seconds = (len(frames) - 1) * frame_s
    print(
        f"{out}: {written} frames {w}x{h} ({len(frames) - 1} env steps, {seconds:.1f} s), "
        f"{out.stat().st_size / 1e6:.2f} MB, {time.perf_counter() - t0:.1f} s to make"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
