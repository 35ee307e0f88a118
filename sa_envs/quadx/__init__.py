"""quadx environments. ``REGISTRATIONS`` lists (id, entry_point, kwargs) for ``sa_envs``.

``sa_envs/QuadX-GatesWind-E{1,2,3}-v0``: PyFlyt's gates task under the paper's three
switching-wind scenarios (:mod:`sa_envs.quadx.scenarios`).
"""

REGISTRATIONS: list[tuple[str, str, dict]] = [
    (
        f"sa_envs/QuadX-GatesWind-{name}-v0",
        "sa_envs.quadx.env:QuadXGatesWindEnv",
        {"scenario": name},
    )
    for name in ("E1", "E2", "E3")
]
