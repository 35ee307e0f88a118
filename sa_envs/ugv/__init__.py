"""Ground-robot (Jackal) environments. ``REGISTRATIONS`` lists (id, entry_point, kwargs) for
``sa_envs`` to register.

``sa_envs/UGV-InspectionWorld-v0``: a fixed waypoint mission whose waypoint 3 sits above a
steep, slippery bank. ``sa_envs/UGV-Terrain-D{1..4}-v0``: goal reaching on the paper's four
Perlin terrains of increasing difficulty. Hidden condition: the surface class under the robot
(:data:`sa_envs.ugv.surfaces.TERRAIN_CLASSES`).
"""

REGISTRATIONS: list[tuple[str, str, dict]] = [
    ("sa_envs/UGV-InspectionWorld-v0", "sa_envs.ugv.env:UGVEnv", {"world": "InspectionWorld"}),
    *[
        (f"sa_envs/UGV-Terrain-{d}-v0", "sa_envs.ugv.env:UGVEnv", {"world": d})
        for d in ("D1", "D2", "D3", "D4")
    ],
]
