"""How much does each wind condition change the quadrotor's transitions, and how fast is it?

Prints, for every scenario (E1-E3) and for the default drag scale and PyFlyt's raw drag
constant (``drag_scale=1``), the mean per-step world-frame acceleration under a hover-ish
action (zero body rates, thrust 0.31) with the condition held, its distance to the nominal
condition, and that distance in units of the nominal step-to-step noise (see
:mod:`sa_envs.quadx.measure`). With ``--speed`` it also times steps/s without camera against
PyFlyt's own gates task in the same run.

    python examples/measure_quadx_wind.py [--seeds 5] [--steps 40] [--speed]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from PyFlyt.gym_envs.quadx_envs.quadx_gates_env import QuadXGatesEnv

from sa_envs.quadx.env import DEFAULT_DRAG_SCALE, GATE_URDF, QuadXGatesWindEnv
from sa_envs.quadx.explorer import HOVER_THRUST
from sa_envs.quadx.measure import measure_scenario


def effects_table(seeds: int, steps: int) -> None:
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
                print(
                    f"{scenario:8s} {drag:5g} {r.condition:26s} {ax:7.3f} {ay:7.3f} {az:7.3f} "
                    f"{r.delta_norm:7.3f} {r.noise:6.3f} {r.separation:10.2f}"
                )
    print("accelerations in m/s^2, world frame (x east, y north, z up);")
    print("|da| = distance of the mean to nominal's; noise = RMS per-axis std of nominal steps")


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


def speed_table(n: int, repeats: int = 3) -> None:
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
    for name, values in results.items():
        with_resets, step_only = np.median(np.array(values), axis=0)
        print(f"{name:48s} {with_resets:12.0f} {step_only:12.0f}")
    for env, _, _ in envs.values():
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--speed", action="store_true", help="also time steps/s")
    parser.add_argument("--speed-steps", type=int, default=2000)
    args = parser.parse_args()
    effects_table(args.seeds, args.steps)
    if args.speed:
        speed_table(args.speed_steps)


if __name__ == "__main__":
    main()
