"""A small twin-hull surface vessel: geometry, mass properties, and the water forces on it.

pybullet simulates only the rigid body; everything the water does is computed here and applied
as one net force at the centre of mass (``applyExternalForce``) plus the net moment
(``applyExternalTorque``), which for a rigid body is exactly the sum of the point forces below.

**Hull.** Two box pontoons (1.30 x 0.24 x 0.22 m, 7 kg each, 0.74 m apart centre to centre)
joined by a box deck (0.90 x 0.98 x 0.08 m, 14 kg with batteries and electronics) on top: in the
spirit of a Clearpath Heron-class catamaran (1.3 m long, 0.98 m beam, 28 kg; see
:class:`HullSpec`). The centre of mass is 0.185 m above the keel; the inertia (3.33, 3.14,
6.02) kg m^2 is computed from the boxes (parallel-axis theorem) and set on the body explicitly,
because Bullet would otherwise approximate a compound shape by its bounding box. pybullet's
default linear/angular damping is switched off: all damping comes from the water model.

**Sample points.** Each pontoon's keel face is split into ``samples_x x samples_y`` cells; each
cell is a vertical water column of footprint ``A_c = L_p W_p / (samples_x samples_y)`` whose
submerged depth is ``d_i = clip(h(x_i, y_i, t) - z_i, 0, H_p)`` (``z_i`` the keel point's world
height, ``h`` the wave surface); 5 x 2 cells per pontoon, 20 columns. Columns are taken along
world vertical: a small-angle approximation, fine for the roll/pitch of these sea states
(standard deviation <= 5 deg).

**Buoyancy** (Archimedes, per column): ``F_i = rho g A_c d_i`` upward, applied at the centre of
the submerged part. In still water the sum balances gravity at the draft ``T = m / (rho A_wp)``
with waterplane area ``A_wp = 2 L_p W_p``; the column spread across the beam and length gives
the roll and pitch restoring moments. Draft 44.9 mm; natural periods 0.43 s (heave), 0.39 s
(roll), 0.41 s (pitch).

**Damping** (per column, body axes, on the velocity relative to the surface water ``v_rel``
from :mod:`sa_envs.asv.waves`): ``F = -(b * A * v_rel + 1/2 rho C_d * A * |v_rel| v_rel)``
with per-axis areas: surge ``A_x = (W_p / n_y) d_i / n_x`` (the bow's wetted area shared out),
sway ``A_y = (L_p / n_x) d_i / n_y`` (the side's wetted area), heave ``A_z = A_c w_i`` with the
wetness ``w_i = clip(d_i / 0.02 m, 0, 1)``; ``b = (400, 250, 400) N s/m^3`` and
``C_d = (1.8, 1.2, 1.0)`` (surge, sway, heave). The linear heave term stands in for
wave-radiation damping (0.30 of critical in heave); the quadratic terms are form drag.
Because the sway and heave terms act at points spread along the hull they also damp yaw, roll
and pitch.

**Froude-Krylov** (per column): the wave's horizontal pressure gradient on the displaced water,
``F_i = rho A_c d_i (du/dt, dv/dt, 0)`` with the water's horizontal acceleration at the surface.
Because the displaced mass of a floating boat equals its own, this alone makes it follow the
orbital motion as a small body does. Added mass and diffraction (``C_m - 1`` of Morison's
equation) and wave radiation beyond the linear damping above are not modelled: without added
mass the natural periods above are shorter than a real hull's.

**Thrust.** Two thrusters under the sterns, differential: ``left = thrust - yaw`` and
``right = thrust + yaw`` (each clipped to [-1, 1]; positive yaw turns the bow left,
counter-clockwise seen from above). A thruster gives ``thrust_max * cmd`` forward (reverse is
``reverse_ratio`` as strong) along the body x axis, scaled by its immersion
``clip((h - z_prop) / 0.05 m, 0, 1)`` (props 3 cm below the keel at the sterns): a propeller
lifted out of the water by a wave loses thrust. ``thrust_max`` = 30 N: full thrust gives
1.56 m/s in calm water, full yaw 1.3 rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from sa_envs.asv.waves import GRAVITY, WaveField


@dataclass(frozen=True)
class HullSpec:
    """Geometry (m), masses (kg), water and thruster constants of the catamaran."""

    pontoon_length: float = 1.30
    pontoon_width: float = 0.24
    pontoon_height: float = 0.22
    pontoon_spacing: float = 0.74  # centre to centre
    pontoon_mass: float = 7.0  # each
    deck_length: float = 0.90
    deck_width: float = 0.98
    deck_height: float = 0.08
    deck_mass: float = 14.0  # deck, batteries, electronics
    samples_x: int = 5
    samples_y: int = 2
    water_density: float = 1000.0
    drag_coeff: tuple[float, float, float] = (1.8, 1.2, 1.0)  # surge, sway, heave
    linear_damping: tuple[float, float, float] = (400.0, 250.0, 400.0)  # N s / m per m^2
    wet_depth: float = 0.02
    thrust_max: float = 30.0  # N per thruster, forward
    reverse_ratio: float = 0.6
    prop_depth: float = 0.03  # below the keel
    prop_immersion: float = 0.05

    @property
    def mass(self) -> float:
        return 2 * self.pontoon_mass + self.deck_mass

    @property
    def waterplane_area(self) -> float:
        return 2 * self.pontoon_length * self.pontoon_width

    @property
    def static_draft(self) -> float:
        """Archimedes: keel depth at which displaced water weighs as much as the boat."""
        return self.mass / (self.water_density * self.waterplane_area)

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """(centre from the keel-plane origin, half extents, mass) of each primitive box."""
        lp, wp, hp = self.pontoon_length, self.pontoon_width, self.pontoon_height
        half_p = np.array([lp, wp, hp]) / 2
        half_d = np.array([self.deck_length, self.deck_width, self.deck_height]) / 2
        y = self.pontoon_spacing / 2
        return [
            (np.array([0.0, y, hp / 2]), half_p, self.pontoon_mass),
            (np.array([0.0, -y, hp / 2]), half_p, self.pontoon_mass),
            (np.array([0.0, 0.0, hp + self.deck_height / 2]), half_d, self.deck_mass),
        ]

    def com(self) -> np.ndarray:
        """Centre of mass measured from the keel plane's centre."""
        return sum(m * c for c, _, m in self.boxes()) / self.mass

    def inertia(self) -> np.ndarray:
        """Principal inertia diagonal (kg m^2) about the centre of mass (boxes, parallel axis)."""
        com = self.com()
        total = np.zeros(3)
        for c, h, m in self.boxes():
            size2 = (2 * h) ** 2
            d2 = (c - com) ** 2
            # Box about its own centre, then shifted to the COM (parallel-axis theorem).
            total += m / 12.0 * (size2.sum() - size2) + m * (d2.sum() - d2)
        return total


class Wrench(NamedTuple):
    """Net water + thrust force and moment (world frame, about the COM) and diagnostics."""

    force: np.ndarray
    torque: np.ndarray
    depth: np.ndarray  # submerged depth of each hull column (m)
    thrust: np.ndarray  # delivered thrust of (left, right) thrusters (N)


def mix(thrust: float, yaw: float) -> np.ndarray:
    """Differential mixing of the [thrust, yaw] command into (left, right) thruster commands."""
    return np.clip(np.array([thrust - yaw, thrust + yaw]), -1.0, 1.0)


class HullModel:
    """Evaluates buoyancy, damping and thrust at the hull's sample points (all numpy, no loops)."""

    def __init__(self, spec: HullSpec | None = None):
        self.spec = spec = spec or HullSpec()
        nx, ny = spec.samples_x, spec.samples_y
        if nx < 2 or ny < 1:
            raise ValueError("need samples_x >= 2 and samples_y >= 1")
        lp, wp = spec.pontoon_length, spec.pontoon_width
        com = spec.com()
        xs = -lp / 2 + (np.arange(nx) + 0.5) * lp / nx
        ys = -wp / 2 + (np.arange(ny) + 0.5) * wp / ny
        pts = []
        for yc in (spec.pontoon_spacing / 2, -spec.pontoon_spacing / 2):
            for x in xs:
                for y in ys:
                    pts.append([x, yc + y, 0.0])
        hull = np.array(pts) - com
        y = spec.pontoon_spacing / 2
        props = np.array([[-lp / 2, y, -spec.prop_depth], [-lp / 2, -y, -spec.prop_depth]]) - com
        #: Body-frame offsets from the COM: hull columns' keel points, then (left, right) props.
        self.points = np.vstack([hull, props])
        self.n_hull = hull.shape[0]
        self.column_area = lp * wp / (nx * ny)
        self._rho_a = spec.water_density * self.column_area
        self._rho_g_a = self._rho_a * GRAVITY
        # Wetted area per metre of column depth: surge, sway, and heave (which saturates at
        # the footprint once the column is wet_depth deep).
        self._area_coef = np.array([wp / ny / nx, lp / nx / ny, self.column_area / spec.wet_depth])
        self._half_rho_cd = 0.5 * spec.water_density * np.asarray(spec.drag_coeff, dtype=float)
        self._lin = np.asarray(spec.linear_damping, dtype=np.float64)
        # Skew matrices S_i (S_i f = r_i x f) stacked so that the moment of all column forces
        # is one matmul, and the point velocities v + w x r_i = v - S_i w another.
        rx, ry, rz = hull.T
        skew = np.zeros((self.n_hull, 3, 3))
        skew[:, 0, 1], skew[:, 0, 2] = -rz, ry
        skew[:, 1, 0], skew[:, 1, 2] = rz, -rx
        skew[:, 2, 0], skew[:, 2, 1] = -ry, rx
        # Net force and moment of all column forces in one matmul: [sum f_i ; sum S_i f_i].
        self._wrench_mat = np.vstack(
            [np.tile(np.eye(3), self.n_hull), skew.transpose(1, 0, 2).reshape(3, 3 * self.n_hull)]
        )
        self._vel_mat = -skew.reshape(3 * self.n_hull, 3)
        # Prop positions for the thrust moment r x (T, 0, 0) = (0, z T, -y T).
        (_, self._prop_y_l, self._prop_z_l), (_, self._prop_y_r, self._prop_z_r) = props.tolist()

    @property
    def keel_offset(self) -> float:
        """Height of the COM above the keel plane."""
        return float(self.spec.com()[2])

    def thrust_command(self, cmd: np.ndarray) -> np.ndarray:
        """Thrust (N) of the (left, right) thrusters for commands in [-1, 1], fully immersed."""
        cmd = np.clip(np.asarray(cmd, dtype=np.float64), -1.0, 1.0)
        spec = self.spec
        return np.where(cmd >= 0, spec.thrust_max, spec.thrust_max * spec.reverse_ratio) * cmd

    def wrench(
        self,
        pos: np.ndarray,
        rot: np.ndarray,
        lin_vel: np.ndarray,
        ang_vel: np.ndarray,
        waves: WaveField,
        t: float,
        thrust: np.ndarray,
    ) -> Wrench:
        """Force and moment on the boat at COM position ``pos``, rotation matrix ``rot``
        (body to world), world-frame velocities, sea ``waves`` at time ``t`` and thrusts
        ``thrust`` = :meth:`thrust_command` (N, before immersion).

        Everything is computed in body axes with precomputed matrices (about 35 numpy calls
        for all points at once: this runs at every physics substep), then rotated to world.
        """
        n = self.n_hull
        rot_t = rot.T
        up = rot[2]  # world vertical in body axes
        p = self.points @ rot_t
        p += pos  # world positions of the points
        h, v_water, acc_water = waves.sample(p[:, :2], t)
        sub = h - p[:, 2]  # how far below the surface each point is
        depth = np.minimum(np.maximum(sub[:n], 0.0), self.spec.pontoon_height)

        # Velocity of each column relative to the surface water, in body axes.
        rel = (self._vel_mat @ (rot_t @ ang_vel)).reshape(n, 3)
        rel += rot_t @ lin_vel
        rel -= v_water[:n] @ rot
        area = depth[:, None] * self._area_coef
        np.minimum(area[:, 2], self.column_area, out=area[:, 2])
        drag = np.abs(rel)
        drag *= self._half_rho_cd
        drag += self._lin
        drag *= rel
        drag *= area
        # Column force: buoyancy rho g A d_i along world vertical, the horizontal Froude-Krylov
        # force rho A d_i Du/Dt of the displaced water, minus the drag.
        f = (self._rho_g_a * depth)[:, None] * up
        f += (self._rho_a * depth)[:, None] * (acc_water[:n] @ rot[:2])
        f -= drag
        # Each acts at its column's submerged centre r_i + (d_i / 2) up, so the moment about
        # the COM is sum S_i f_i + up x sum (d_i / 2) f_i.
        wrench_b = self._wrench_mat @ f.ravel()
        q = ((0.5 * depth) @ f).tolist()
        u = up.tolist()
        wrench_b[3:] += (
            u[1] * q[2] - u[2] * q[1],
            u[2] * q[0] - u[0] * q[2],
            u[0] * q[1] - u[1] * q[0],
        )

        # Thrusters: along body x, scaled by how deep each prop is in the water (two props:
        # plain floats are cheaper than numpy calls here).
        k = 1.0 / self.spec.prop_immersion
        s_left, s_right = sub[n:].tolist()
        t_left = float(thrust[0]) * min(max(s_left * k, 0.0), 1.0)
        t_right = float(thrust[1]) * min(max(s_right * k, 0.0), 1.0)
        wrench_b[0] += t_left + t_right
        wrench_b[4] += self._prop_z_l * t_left + self._prop_z_r * t_right
        wrench_b[5] -= self._prop_y_l * t_left + self._prop_y_r * t_right
        world = rot @ wrench_b.reshape(2, 3).T  # columns: force, moment
        return Wrench(world[:, 0], world[:, 1], depth, np.array([t_left, t_right]))


def build_body(client, spec: HullSpec, position, orientation) -> int:
    """Create the boat in ``client`` from primitive boxes; base frame at the COM. Returns the id."""
    com = spec.com()
    boxes = spec.boxes()
    colours = [[0.9, 0.9, 0.9, 1.0], [0.9, 0.9, 0.9, 1.0], [0.9, 0.45, 0.1, 1.0]]
    kw = dict(
        shapeTypes=[client.GEOM_BOX] * len(boxes),
        halfExtents=[h.tolist() for _, h, _ in boxes],
        collisionFramePositions=[(c - com).tolist() for c, _, _ in boxes],
    )
    col = client.createCollisionShapeArray(**kw)
    vis = client.createVisualShapeArray(
        shapeTypes=kw["shapeTypes"],
        halfExtents=kw["halfExtents"],
        visualFramePositions=kw["collisionFramePositions"],
        rgbaColors=colours,
    )
    body = client.createMultiBody(
        baseMass=spec.mass,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=list(position),
        baseOrientation=list(orientation),
    )
    client.changeDynamics(
        body,
        -1,
        localInertiaDiagonal=spec.inertia().tolist(),
        linearDamping=0.0,
        angularDamping=0.0,
    )
    return body
