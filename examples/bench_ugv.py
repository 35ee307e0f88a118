"""UGV env steps per second (no rendering) and reset time, plus each world's size, relief and
slope statistics.

    python examples/bench_ugv.py [--steps 2000]
"""

from __future__ import annotations

import argparse

import sa_envs
from sa_envs.ugv import REGISTRATIONS
from sa_envs.ugv.bench import bench, world_stats
from sa_envs.ugv.worlds import WORLDS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    assert all(env_id in sa_envs.ENV_IDS for env_id, _, _ in REGISTRATIONS)
    cols = ("size m", "relief m", "slope median", "p90", "max")
    print(f"{'world':16s} " + " ".join(f"{c:>{max(len(c), 6)}s}" for c in cols))
    for world in WORLDS:
        w = world_stats(world)
        print(
            f"{world:16s} {w['size_m']:6.0f} {w['relief_m']:8.1f} {w['slope_median']:12.1f} "
            f"{w['slope_p90']:6.1f} {w['slope_max']:6.1f}"
        )
    print(f"{'env':34s} {'steps/s':>8s} {'reset s':>8s}")
    for env_id, _, _ in REGISTRATIONS:
        r = bench(env_id, args.steps)
        print(f"{env_id:34s} {r['steps_per_s']:8.0f} {r['reset_s']:8.2f}")


if __name__ == "__main__":
    main()
