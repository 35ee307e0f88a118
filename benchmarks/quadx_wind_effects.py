"""How much each wind condition changes the quadrotor's transitions, and how fast the env is.

The statistic is the per-step world-frame acceleration of the drone under one fixed,
hover-ish action (zero body rates, near-hover thrust), with the condition held for the whole
episode. From the same seeds, the motor noise and gates are identical across conditions, so
the difference of the mean acceleration to the nominal condition is the wind's effect; it is
compared with the step-to-step spread of the nominal acceleration (the noise a detector has
to see through). Printed for every scenario (E1-E3), at the default drag scale and PyFlyt's
raw drag constant (``drag_scale=1``). With ``--speed`` it also times steps/s without camera
against PyFlyt's own gates task in the same run. tests/envs/test_quadx_env.py uses
:func:`measure_scenario`.

    python benchmarks/quadx_wind_effects.py [--seeds 5] [--steps 40] [--speed] [--out F]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np
from PyFlyt.gym_envs.quadx_envs.quadx_gates_env import QuadXGatesEnv

from sa_agents.util import write_json_atomic
from sa_envs.quadx.env import DEFAULT_DRAG_SCALE, GATE_URDF, QuadXGatesWindEnv
from sa_envs.quadx.explorer import HOVER_THRUST


@dataclass(frozen=True)
class ConditionEffect:
    """Mean per-step acceleration under one condition and its distance to nominal."""

    scenario: str
    drag_scale: float
    condition: str
    mean_acc: np.ndarray  # (3,) world frame [m/s^2]
    delta_norm: float  # |mean_acc - nominal mean_acc| [m/s^2]
    noise: float  # RMS step-to-step std of the nominal acceleration [m/s^2]

    @property
    def separation(self) -> float:
        """``delta_norm / noise``: how many noise-widths the condition moves the mean."""
        return self.delta_norm / self.noise if self.noise > 0 else float("inf")


def step_accelerations(
    env: QuadXGatesWindEnv, condition: int, seed: int, steps: int, thrust: float = HOVER_THRUST
) -> np.ndarray:
    """World-frame accelerations ``(steps - 1, 3)`` from second differences of position."""
    _, info = env.reset(seed=seed, options={"condition": condition})
    action = np.array([0.0, 0.0, 0.0, thrust], dtype=np.float32)
    positions = [info["state"][9:12]]
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(action)
        positions.append(info["state"][9:12])
        if terminated or truncated:
            break
    dt = env.env_step_ratio / 120.0  # PyFlyt runs its control loop at 120 Hz
    vel = np.diff(np.asarray(positions), axis=0) / dt
    return np.diff(vel, axis=0) / dt


def measure_scenario(
    scenario: str,
    drag_scale: float,
    seeds: range | list[int] = range(5),
    steps: int = 40,
    thrust: float = HOVER_THRUST,
) -> list[ConditionEffect]:
    """Hold each condition for ``steps`` agent steps from each seed; one row per condition."""
    env = QuadXGatesWindEnv(scenario, drag_scale=drag_scale, switch_interval=(10**6, 10**6))
    try:
        accs = [
            np.concatenate([step_accelerations(env, c, s, steps, thrust) for s in seeds])
            for c in range(len(env.conditions))
        ]
    finally:
        env.close()
    nominal = accs[0]
    noise = float(np.sqrt(np.mean(nominal.var(axis=0))))
    rows = []
    for name, acc in zip(env.conditions.names, accs, strict=True):
        mean = acc.mean(axis=0)
        delta = float(np.linalg.norm(mean - nominal.mean(axis=0)))
        rows.append(ConditionEffect(scenario, drag_scale, name, mean, delta, noise))
    return rows


def effects_table(seeds: int, steps: int) -> list[dict]:
    """Print (and return) :func:`measure_scenario` for E1-E3 at both drag scales."""
    rows = []
    print(f"hover-ish action [0, 0, 0, {HOVER_THRUST}], {seeds} seeds x {steps} steps each")
    header = (
        f"{'scenario':8s} {'drag':>5s} {'condition':26s} "
        f"{'ax':>7s} {'ay':>7s} {'az':>7s} {'|da|':>7s} {'noise':>6s} {'|da|/noise':>10s}"
    )
    print(header)
    print("-" * len(header))
    for scenario in ("E1", "E2", "E3"):
        for drag in (DEFAULT_DRAG_SCALE, 1.0):
            for r in measure_scenario(scenario, drag, seeds=range(seeds), steps=steps):
                ax, ay, az = r.mean_acc
                rows.append(
                    {"scenario": scenario, "drag_scale": drag, "condition": r.condition,
                     "mean_acc": r.mean_acc.tolist(), "delta_norm": r.delta_norm,
                     "noise": r.noise, "separation": r.separation}
                )  # fmt: skip
                print(
                    f"{scenario:8s} {drag:5g} {r.condition:26s} {ax:7.3f} {ay:7.3f} {az:7.3f} "
                    f"{r.delta_norm:7.3f} {r.noise:6.3f} {r.separation:10.2f}"
                )
    print("accelerations in m/s^2, world frame (x east, y north, z up);")
    print("|da| = distance of the mean to nominal's; noise = RMS per-axis std of nominal steps")
    return rows


class _PyFlytGatesNoCamera(QuadXGatesEnv):
    """PyFlyt's own gates env with only the URDF path fixed and the camera switched off.

    ``QuadXGatesEnv.reset`` always asks for the camera (and calls ``begin_reset`` through
    ``super()``, so that cannot be overridden); this ``reset`` is PyFlyt's with
    ``use_camera=False``, and the drone gets a constant blank image because PyFlyt's
    ``compute_state`` reads one. Everything else is PyFlyt's.
    """

    def reset(self, *, seed=None, options=None):
        self.begin_reset(seed, options, {"use_camera": False, "use_gimbal": False})
        self.env.drones[0].rgbaImg = np.zeros((*self.camera_resolution, 4), dtype=np.uint8)
        self.gates = []
        self.targets = []
        self.generate_gates()
        self.end_reset(seed, options)
        return self.state, self.info


def steps_per_second(env, action: np.ndarray, n: int) -> tuple[float, float]:
    """(steps/s counting resets, steps/s inside ``step`` only) over ``n`` steps.

    Both matter: PyFlyt rebuilds its world at every reset (~0.1 s), and windy conditions
    end episodes sooner under a fixed action, so they pay for more resets.
    """
    env.reset(seed=0)
    in_step = 0.0
    t0 = time.perf_counter()
    for _ in range(n):
        t = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        in_step += time.perf_counter() - t
        if terminated or truncated:
            env.reset()
    return n / (time.perf_counter() - t0), n / in_step


def speed_table(n: int, repeats: int = 3) -> dict[str, dict[str, float]]:
    """Print (and return) steps/s of PyFlyt's gates env and of E1-E3, interleaved."""
    hover64 = np.array([0.0, 0.0, 0.0, HOVER_THRUST])
    shipped = QuadXGatesEnv()
    shipped.gate_obj_dir = GATE_URDF
    no_cam = _PyFlytGatesNoCamera()
    no_cam.gate_obj_dir = GATE_URDF
    envs = {
        "PyFlyt QuadXGatesEnv, camera on (as shipped)": (shipped, hover64, max(n // 10, 50)),
        "PyFlyt QuadXGatesEnv, camera off": (no_cam, hover64, n),
        **{
            f"sa_envs QuadX-GatesWind-{s}-v0 (no camera)": (
                QuadXGatesWindEnv(s),
                hover64.astype(np.float32),
                n,
            )
            for s in ("E1", "E2", "E3")
        },
    }
    results: dict[str, list[tuple[float, float]]] = {k: [] for k in envs}
    for _ in range(repeats):  # interleaved, so load changes hit every env alike
        for name, (env, action, steps) in envs.items():
            results[name].append(steps_per_second(env, action, steps))
    print(f"\nsteps/s, hover-ish action, median of {repeats} interleaved runs")
    print(f"{'env':48s} {'with resets':>12s} {'step() only':>12s}")
    out = {}
    for name, values in results.items():
        with_resets, step_only = np.median(np.array(values), axis=0)
        print(f"{name:48s} {with_resets:12.0f} {step_only:12.0f}")
        out[name] = {"with_resets": float(with_resets), "step_only": float(step_only)}
    for env, _, _ in envs.values():
        env.close()
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--speed", action="store_true", help="also time steps/s")
    parser.add_argument("--speed-steps", type=int, default=2000)
    parser.add_argument("--out", help="also write the numbers here (JSON)")
    args = parser.parse_args(argv)
    result: dict = {"effects": effects_table(args.seeds, args.steps)}
    if args.speed:
        result["steps_per_s"] = speed_table(args.speed_steps)
    if args.out:
        print("wrote", write_json_atomic(args.out, result))
    return result


if __name__ == "__main__":
    main()
