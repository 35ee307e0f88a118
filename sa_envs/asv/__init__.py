"""asv environments. ``REGISTRATIONS`` lists (id, entry_point, kwargs) for ``sa_envs`` to register."""

REGISTRATIONS: list[tuple[str, str, dict]] = []
