"""asv environments. ``REGISTRATIONS`` lists (id, entry_point, kwargs) for ``sa_envs`` to register.

``sa_envs/ASV-LakeWaves-v0``: a catamaran reaching targets on a lake whose hidden sea state
(calm, ripples, high waves) switches at random intervals; see :mod:`sa_envs.asv.env`.
"""

REGISTRATIONS: list[tuple[str, str, dict]] = [
    ("sa_envs/ASV-LakeWaves-v0", "sa_envs.asv.env:LakeWavesEnv", {}),
]
