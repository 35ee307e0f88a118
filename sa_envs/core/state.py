"""The proprioceptive state layouts of the platforms.

Every ``sa_envs`` environment puts its state vector in ``info["state"]`` (float64) and
describes it with a :class:`StateLayout` at ``env.unwrapped.state_layout``. The situation
featurizer (``sa_agents.situation.features``) reads only this contract: it drops the
position entries and replaces each angle by its sine and cosine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateLayout:
    """Names of the state entries and which of them are positions and which are angles."""

    names: tuple[str, ...]
    position: tuple[int, ...]
    angles: tuple[int, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        if len(set(self.names)) != n:
            raise ValueError(f"state names must be unique, got {self.names}")
        for group, idx in (("position", self.position), ("angles", self.angles)):
            bad = [i for i in idx if not 0 <= i < n]
            if bad:
                raise ValueError(f"{group} indices {bad} out of range for {n} state entries")
        overlap = set(self.position) & set(self.angles)
        if overlap:
            raise ValueError(f"indices {sorted(overlap)} are both position and angle")

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def other(self) -> tuple[int, ...]:
        """Indices that are neither position nor angle (velocities, rates)."""
        skip = set(self.position) | set(self.angles)
        return tuple(i for i in range(self.size) if i not in skip)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no state entry named {name!r}; have {self.names}") from None

    def indices(self, *names: str) -> list[int]:
        return [self.index(n) for n in names]

    def check(self, state: np.ndarray) -> np.ndarray:
        """Return ``state`` as float64, raising on a wrong shape or non-finite entries."""
        s = np.asarray(state, dtype=np.float64)
        if s.shape != (self.size,):
            raise ValueError(f"state must have shape ({self.size},), got {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ValueError(f"state has non-finite entries: {s}")
        return s


#: Boat, and the paper's ground-robot state: [x, y, z, roll, pitch, yaw, vx, vy, vz, wx, wy,
#: wz], linear and angular velocities in the body frame.
GROUND_STATE_LAYOUT = StateLayout(
    names=("x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz"),
    position=(0, 1, 2),
    angles=(3, 4, 5),
)

#: Ground robot (Jackal): the 12 entries of :data:`GROUND_STATE_LAYOUT`, then what its motor
#: drivers report per side (left = front-left + rear-left wheel): encoder wheel speeds
#: [rad/s] and motor efforts as torque at the wheels [N m, summed over the side's two
#: wheels], each averaged over the control step. Signs: positive drives the robot forward.
UGV_STATE_LAYOUT = StateLayout(
    names=(
        *GROUND_STATE_LAYOUT.names,
        "wheel_speed_left",
        "wheel_speed_right",
        "torque_left",
        "torque_right",
    ),
    position=GROUND_STATE_LAYOUT.position,
    angles=GROUND_STATE_LAYOUT.angles,
)

#: Quadrotor, in PyFlyt's order: [wx, wy, wz, roll, pitch, yaw, vx, vy, vz, x, y, z].
QUADX_STATE_LAYOUT = StateLayout(
    names=("wx", "wy", "wz", "roll", "pitch", "yaw", "vx", "vy", "vz", "x", "y", "z"),
    position=(9, 10, 11),
    angles=(3, 4, 5),
)
