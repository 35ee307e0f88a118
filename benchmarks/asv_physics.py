"""The boat's physics checks and effects for ``sa_envs/ASV-LakeWaves-v0``: still-water draft
against Archimedes, the significant wave height each sea state's components reproduce, the
boat's motion statistics per sea state under one fixed action, and env steps per second (no
rendering). The physics tests (tests/envs/test_asv_*.py) use the same functions, so the
printed numbers are the tested ones.

    python benchmarks/asv_physics.py [--seeds 3] [--steps 150] [--speed-steps 2000] [--out F]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict, dataclass

import numpy as np

from sa_agents.util import write_json_atomic
from sa_envs.asv.env import SEA_STATES, LakeWavesEnv
from sa_envs.asv.waves import SeaState, draw_components, jonswap

#: Long enough that the schedule never switches inside a measurement.
NO_SWITCH = (10_000, 10_000)


@dataclass(frozen=True)
class DraftCheck:
    archimedes: float  # m / (rho A_wp), m
    keel_depth: float  # measured mean keel depth below still water, m
    max_tilt_deg: float  # largest |roll| or |pitch| over the last second
    max_rate: float  # largest |body velocity| (m/s) or |body rate| (rad/s) over the last second


def draft_check(seconds: float = 10.0) -> DraftCheck:
    """Drop the boat 6 cm high with 10 deg roll / 5 deg pitch in calm water; let it settle."""
    env = LakeWavesEnv(switch_interval=NO_SWITCH)
    env.reset(seed=0, options={"sea_state": "calm", "start": (0.0, 0.0, 0.3)})
    c, body = env.sim.client, env._body
    pos, _ = c.getBasePositionAndOrientation(body)
    c.resetBasePositionAndOrientation(
        body, [pos[0], pos[1], pos[2] + 0.06], c.getQuaternionFromEuler([0.17, 0.09, 0.3])
    )
    states = []
    for _ in range(int(round(seconds / env.control_dt))):
        _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
        states.append(info["state"])
    env.close()
    last = np.array(states[-int(round(1.0 / env.control_dt)) :])
    return DraftCheck(
        archimedes=env.hull.spec.static_draft,
        keel_depth=float(np.mean(env.hull.keel_offset - last[:, 2])),
        max_tilt_deg=float(np.rad2deg(np.abs(last[:, 3:5]).max())),
        max_rate=float(np.abs(last[:, 6:12]).max()),
    )


@dataclass(frozen=True)
class HsCheck:
    name: str
    requested: float
    spectrum: float  # 4 sqrt(int S dw) of the analytic spectrum (DNV normalisation)
    components: float  # 4 sqrt(sum a^2 / 2)
    record: float  # 4 std of a 3000 s elevation record at one point


def hs_check(seed: int = 0, n_components: int = 24, record_s: float = 3000.0) -> list[HsCheck]:
    out = []
    for cond in SEA_STATES:
        sea = SeaState(**cond.params)
        if sea.hs == 0:
            continue
        w = np.linspace(0.01, 40 * 2 * np.pi / sea.tp, 400_001)
        m0 = float(np.sum(jonswap(w, sea.hs, sea.tp, sea.gamma)) * (w[1] - w[0]))
        comps = draw_components(sea, np.random.default_rng(seed), n_components)
        t = np.arange(0.0, record_s, 1.0)
        x, y = np.full_like(t, 1.3), np.full_like(t, -0.7)
        ph = (
            comps.k * (x[:, None] * np.cos(comps.direction) + y[:, None] * np.sin(comps.direction))
            - comps.omega * t[:, None]
            + comps.phase
        )
        eta = np.cos(ph) @ comps.amplitude
        out.append(
            HsCheck(cond.name, sea.hs, 4 * np.sqrt(m0), comps.significant_height, 4 * eta.std())
        )
    return out


@dataclass(frozen=True)
class Motion:
    name: str
    heave_std: float  # std of COM height, m
    acc_z_std: float  # std of vertical acceleration from 2nd differences of z at 10 Hz, m/s^2
    roll_std_deg: float
    pitch_std_deg: float
    roll_rate_std: float  # std of body roll rate wx, rad/s
    pitch_rate_std: float  # std of body pitch rate wy, rad/s
    surge_mean: float  # mean body forward speed, m/s
    sway_std: float  # std of body sideways speed vy, m/s
    yaw_rate_std: float  # std of body yaw rate wz, rad/s


def motion(
    name: str,
    seed: int,
    steps: int = 150,
    action: tuple[float, float] = (0.5, 0.0),
    skip: int = 20,
) -> Motion:
    """Motion statistics of one run held in sea state ``name`` under a fixed action."""
    env = LakeWavesEnv(switch_interval=NO_SWITCH)
    _, info = env.reset(seed=seed, options={"sea_state": name})
    a = np.asarray(action, dtype=np.float32)
    states = [info["state"]]
    for _ in range(steps):
        _, _, _, _, info = env.step(a)
        if info["latent_name"] != name:
            raise RuntimeError("the sea state switched during a motion measurement")
        states.append(info["state"])
    env.close()
    s = np.array(states)[skip:]
    acc_z = np.diff(s[:, 2], 2) / env.control_dt**2
    return Motion(
        name,
        float(s[:, 2].std()),
        float(acc_z.std()),
        float(np.rad2deg(s[:, 3].std())),
        float(np.rad2deg(s[:, 4].std())),
        float(s[:, 9].std()),
        float(s[:, 10].std()),
        float(s[:, 6].mean()),
        float(s[:, 7].std()),
        float(s[:, 11].std()),
    )


def motion_table(seeds=(0, 1, 2), steps: int = 150) -> list[Motion]:
    """Per sea state, :func:`motion` averaged over ``seeds``."""
    rows = []
    for name in SEA_STATES.names:
        runs = [motion(name, s, steps) for s in seeds]
        fields = list(Motion.__dataclass_fields__)[1:]
        rows.append(Motion(name, *(float(np.mean([getattr(r, f) for r in runs])) for f in fields)))
    return rows


def steps_per_second(steps: int = 2000, seed: int = 0, **env_kwargs) -> tuple[float, float]:
    """Env steps per second (no rendering) under random actions held for 1 s each.

    Returns (wall-clock rate, CPU-time rate of this process): on a shared machine the second
    is the one that does not depend on what else is running.
    """
    env = LakeWavesEnv(**env_kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    a = np.zeros(2, dtype=np.float32)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        if k % 10 == 0:
            a = rng.uniform(-1, 1, 2).astype(np.float32)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    return steps / wall, steps / cpu


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="motion table: seeds 0..N-1")
    parser.add_argument("--steps", type=int, default=150, help="motion table: steps per run")
    parser.add_argument("--settle-s", type=float, default=10.0, help="draft check: seconds")
    parser.add_argument("--speed-steps", type=int, default=2000)
    parser.add_argument("--out", help="also write the numbers here (JSON)")
    args = parser.parse_args(argv)
    d = draft_check(args.settle_s)
    print(
        f"draft: measured keel depth {d.keel_depth * 1000:.2f} mm, Archimedes "
        f"{d.archimedes * 1000:.2f} mm, max tilt after settling {d.max_tilt_deg:.4f} deg"
    )
    hs = hs_check()
    for h in hs:
        print(
            f"Hs {h.name}: requested {h.requested:.3f} m, spectrum {h.spectrum:.3f}, "
            f"components {h.components:.3f}, 4*std of record {h.record:.3f}"
        )
    print(f"motion, action [0.5, 0], {args.steps} steps, mean of seeds 0-{args.seeds - 1}:")
    print(
        "  sea state    heave_std  acc_z_std  roll_std  pitch_std  wx_std  wy_std  surge"
        "      vy_std  wz_std"
    )
    motions = motion_table(tuple(range(args.seeds)), args.steps)
    for m in motions:
        print(
            f"  {m.name:11s}  {m.heave_std:8.4f}m  {m.acc_z_std:6.3f}m/s2  {m.roll_std_deg:6.2f}deg"
            f"  {m.pitch_std_deg:6.2f}deg  {m.roll_rate_std:6.3f}  {m.pitch_rate_std:6.3f}"
            f"  {m.surge_mean:5.2f}m/s  {m.sway_std:6.3f}  {m.yaw_rate_std:6.3f}"
        )
    wall, cpu = steps_per_second(args.speed_steps)
    print(f"steps/s (10 Hz control, 100 Hz physics, no rendering): {wall:.0f} wall, {cpu:.0f} CPU")
    result = {
        "draft": asdict(d),
        "hs": [asdict(h) for h in hs],
        "motion": [asdict(m) for m in motions],
        "steps_per_s": {"wall": wall, "cpu": cpu},
    }
    if args.out:
        print("wrote", write_json_atomic(args.out, result))
    return result


if __name__ == "__main__":
    main()
