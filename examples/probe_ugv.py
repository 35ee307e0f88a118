"""The ground robot's physics-sanity table (forward metres and slip, 1 m/s uphill for 2 s per
surface and slope) and the straight-line pursuit driver's success on D1-D4.

    python examples/probe_ugv.py [--episodes 20]
"""

from __future__ import annotations

import argparse

from sa_envs.ugv.probe import pursuit_baseline, sanity_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    print("1 m/s uphill for 2 s from rest: forward metres (slip)")
    rows = sanity_table()
    for slope in sorted({r[0] for r in rows}):
        cells = [f"{r[1]} {r[2]:5.2f} ({r[3]:.2f})" for r in rows if r[0] == slope]
        print(f"  {slope:2.0f} deg: " + ", ".join(cells))
    for d in ("D1", "D2", "D3", "D4"):
        outcomes = pursuit_baseline(f"sa_envs/UGV-Terrain-{d}-v0", args.episodes)
        print(f"pursuit baseline {d}: {dict(outcomes)}")


if __name__ == "__main__":
    main()
