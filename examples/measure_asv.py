"""The boat's physics checks and effects: draft against Archimedes, significant wave height
per sea state, motion statistics per sea state, and steps per second.

    python examples/measure_asv.py
"""

from __future__ import annotations

from sa_envs.asv.measure import draft_check, hs_check, motion_table, steps_per_second


def main() -> None:
    d = draft_check()
    print(
        f"draft: measured keel depth {d.keel_depth * 1000:.2f} mm, Archimedes "
        f"{d.archimedes * 1000:.2f} mm, max tilt after settling {d.max_tilt_deg:.4f} deg"
    )
    for h in hs_check():
        print(
            f"Hs {h.name}: requested {h.requested:.3f} m, spectrum {h.spectrum:.3f}, "
            f"components {h.components:.3f}, 4*std of record {h.record:.3f}"
        )
    print("motion, action [0.5, 0], 13 s after 2 s settling, mean of seeds 0-2:")
    print(
        "  sea state    heave_std  acc_z_std  roll_std  pitch_std  wx_std  wy_std  surge"
        "      vy_std  wz_std"
    )
    for m in motion_table():
        print(
            f"  {m.name:11s}  {m.heave_std:8.4f}m  {m.acc_z_std:6.3f}m/s2  {m.roll_std_deg:6.2f}deg"
            f"  {m.pitch_std_deg:6.2f}deg  {m.roll_rate_std:6.3f}  {m.pitch_rate_std:6.3f}"
            f"  {m.surge_mean:5.2f}m/s  {m.sway_std:6.3f}  {m.yaw_rate_std:6.3f}"
        )
    wall, cpu = steps_per_second()
    print(f"steps/s (10 Hz control, 100 Hz physics, no rendering): {wall:.0f} wall, {cpu:.0f} CPU")


if __name__ == "__main__":
    main()
