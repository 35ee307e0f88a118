"""Record a short episode of any ``sa_envs`` ID as an animated GIF (or MP4), headless.

The robot is driven by its platform's exploratory policy (``env.unwrapped.platform``), so it
moves the way data collection moves it; frames come from ``render_mode="rgb_array"``
(pybullet's TinyRenderer, no display needed) and play at the env's control rate. GIFs are
written with Pillow (a matplotlib dependency, so nothing extra to install); ``.mp4`` needs
``imageio`` with its ffmpeg plugin.

    python examples/render_episode.py --env sa_envs/QuadX-GatesWind-E1-v0 [--steps 120]
        [--seed 0] [--out results/videos/quadx.gif] [--png docs/img/quadx.png]
"""

from __future__ import annotations

import argparse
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


def write_video(frames: list[np.ndarray], frame_s: float, out: Path) -> None:
    """GIF through Pillow, MP4 through imageio (``ValueError`` for any other suffix)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    if suffix == ".gif":
        images = [Image.fromarray(f) for f in frames]
        duration = max(20, round(frame_s * 1000))  # ms; most viewers treat < 20 ms as 100 ms
        images[0].save(out, save_all=True, append_images=images[1:], duration=duration, loop=0)
    elif suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise SystemExit("writing .mp4 needs `pip install imageio[ffmpeg]`; use .gif") from None
        imageio.mimwrite(out, frames, fps=1.0 / frame_s)
    else:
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
    write_video(frames, frame_s, out)
    if args.png:
        Path(args.png).parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(frames[len(frames) // 2]).save(args.png)
    h, w, _ = frames[0].shape
    print(
        f"{out}: {len(frames)} frames {w}x{h}, {len(frames) * frame_s:.1f} s of simulation, "
        f"{out.stat().st_size / 1e6:.2f} MB, {time.perf_counter() - t0:.1f} s to make"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
