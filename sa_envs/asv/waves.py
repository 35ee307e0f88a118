"""Irregular surface waves: a JONSWAP spectrum cut into random linear deep-water components.

pybullet has no fluid, so the lake surface is a closed-form height field

    h(x, y, t) = sum_i a_i cos(k_i (x cos th_i + y sin th_i) - w_i t + phi_i)

that the hull model (:mod:`sa_envs.asv.hull`) samples at its hull points. Why these choices:

* **Spectrum.** JONSWAP in the DNV-RP-C205 form (angular frequency w, rad/s):
  ``S(w) = A_g * 5/16 * Hs^2 wp^4 w^-5 exp(-5/4 (wp/w)^4) * g^r`` with
  ``r = exp(-(w - wp)^2 / (2 s^2 wp^2))``, ``s = 0.07`` (w <= wp) or ``0.09`` (w > wp),
  ``wp = 2 pi / Tp`` and the normalisation ``A_g = 1 - 0.287 ln(g)`` (``g`` = peak enhancement
  gamma, 3.3 by default) that keeps ``m0 = int S dw ~= Hs^2 / 16``.
* **Discretisation.** ``n`` equal-width frequency bins on ``[band[0] wp, band[1] wp]``; each
  component's frequency is drawn uniformly inside its bin (so the sum does not repeat after
  ``2 pi / dw`` seconds) and its amplitude is ``a_i = sqrt(2 S(w_i) dw)``. The amplitudes are then
  rescaled so that ``sum a_i^2 / 2 = Hs^2 / 16`` exactly: the truncated band carries the full
  variance and the requested significant height ``Hs = 4 sqrt(m0)`` is reproduced.
* **Direction.** Each component travels toward ``th_i = th0 + e_i`` where ``th0`` is the sea
  state's mean direction (degrees counter-clockwise from world +x, the direction the waves travel
  *toward*) and ``e_i`` is normal with standard deviation ``spread`` clipped to +-90 deg: a simple
  stand-in for a cos^2s spreading function.
* **Dispersion.** Deep water: ``w^2 = g k``. The lake is taken to be deep for every component,
  i.e. deeper than half the longest wavelength (peak wavelength ``g Tp^2 / 2 pi`` = 12 m for
  the high-waves state, 34 m for its lowest component at 0.6 wp); in shallower water the waves
  would be slower and steeper than modelled.
* **Water kinematics.** Linear theory at the surface: vertical velocity ``dh/dt``, horizontal
  velocity ``a w cos(phase)`` and acceleration ``a w^2 sin(phase)`` along the travel
  direction. The hull's damping acts on the velocity relative to this water and the horizontal
  Froude-Krylov force on its acceleration (:mod:`sa_envs.asv.hull`): that is how the waves push
  the boat back and forth.
* **Randomness.** Frequencies inside the bins, directions and phases ``phi_i ~ U(0, 2 pi)`` come
  from the generator passed in (the env's ``np_random``), so a seed fixes the sea.

:class:`WaveField` holds one component set per sea state and cross-fades their amplitudes
with a smoothstep ``3 w^2 - 2 w^3`` of a linear ramp ``w``, so a switch of sea state grows and
fades the waves with zero rate at both ends instead of teleporting the water under the hull
(a square-root, equal-variance fade was tried: its infinite initial rate lifted the surface by
centimetres within one 10 ms physics step and jolted the boat).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81


@dataclass(frozen=True)
class SeaState:
    """Parameters of one sea state: significant height (m), peak period (s), gamma, direction."""

    hs: float
    tp: float
    gamma: float = 3.3
    direction_deg: float = 0.0
    spread_deg: float = 30.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.hs) and self.hs >= 0):
            raise ValueError(f"hs must be finite and >= 0, got {self.hs}")
        if not (np.isfinite(self.tp) and self.tp > 0):
            raise ValueError(f"tp must be finite and > 0, got {self.tp}")
        if not self.gamma >= 1:
            raise ValueError(f"gamma must be >= 1, got {self.gamma}")
        if not self.spread_deg >= 0:
            raise ValueError(f"spread_deg must be >= 0, got {self.spread_deg}")


def jonswap(omega: np.ndarray, hs: float, tp: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP spectral density S(omega) in m^2 s / rad (DNV-RP-C205 form, see module doc)."""
    w = np.asarray(omega, dtype=np.float64)
    out = np.zeros_like(w)
    pos = w > 0
    wp = 2.0 * np.pi / tp
    wv = w[pos]
    sigma = np.where(wv <= wp, 0.07, 0.09)
    r = np.exp(-((wv - wp) ** 2) / (2.0 * sigma**2 * wp**2))
    a_gamma = 1.0 - 0.287 * np.log(gamma)
    pm = 5.0 / 16.0 * hs**2 * wp**4 * wv**-5 * np.exp(-1.25 * (wp / wv) ** 4)
    out[pos] = a_gamma * pm * gamma**r
    return out


def dispersion_k(omega: np.ndarray) -> np.ndarray:
    """Deep-water wavenumber k = omega^2 / g (rad/m)."""
    return np.asarray(omega, dtype=np.float64) ** 2 / GRAVITY


@dataclass(frozen=True)
class WaveComponents:
    """Linear wave components: amplitude (m), omega (rad/s), k (rad/m), direction, phase (rad)."""

    amplitude: np.ndarray
    omega: np.ndarray
    k: np.ndarray
    direction: np.ndarray
    phase: np.ndarray

    @property
    def m0(self) -> float:
        """Zeroth spectral moment (surface variance) carried by the components."""
        return float(np.sum(self.amplitude**2) / 2.0)

    @property
    def significant_height(self) -> float:
        """Hs = 4 sqrt(m0)."""
        return 4.0 * float(np.sqrt(self.m0))

    def height(self, x: np.ndarray, y: np.ndarray, t: float) -> np.ndarray:
        """h at points (x, y) and time t (a plain reference evaluation, used by tests)."""
        x = np.asarray(x, dtype=np.float64)[..., None]
        y = np.asarray(y, dtype=np.float64)[..., None]
        ph = (
            self.k * (x * np.cos(self.direction) + y * np.sin(self.direction))
            - self.omega * t
            + self.phase
        )
        return np.sum(self.amplitude * np.cos(ph), axis=-1)


def draw_components(
    sea: SeaState,
    rng: np.random.Generator,
    n: int = 24,
    band: tuple[float, float] = (0.6, 2.5),
) -> WaveComponents:
    """Cut ``sea``'s JONSWAP spectrum into ``n`` random components (see the module doc)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    lo, hi = band
    if not 0 < lo < hi:
        raise ValueError(f"band must satisfy 0 < low < high, got {band}")
    wp = 2.0 * np.pi / sea.tp
    edges = np.linspace(lo * wp, hi * wp, n + 1)
    dw = edges[1] - edges[0]
    # Draw every random number even for a flat sea so the generator advances the same way.
    omega = edges[:-1] + rng.uniform(0.0, 1.0, n) * dw
    spread = np.deg2rad(sea.spread_deg)
    offsets = np.clip(rng.normal(0.0, 1.0, n) * spread, -np.pi / 2, np.pi / 2)
    direction = np.deg2rad(sea.direction_deg) + offsets
    phase = rng.uniform(0.0, 2.0 * np.pi, n)
    # Shape at unit Hs, then rescaled to the requested variance (also handles a flat sea, hs=0).
    amplitude = np.sqrt(2.0 * jonswap(omega, 1.0, sea.tp, sea.gamma) * dw)
    target_m0 = sea.hs**2 / 16.0
    carried = np.sum(amplitude**2) / 2.0
    amplitude = amplitude * np.sqrt(target_m0 / carried)
    return WaveComponents(amplitude, omega, dispersion_k(omega), direction, phase)


class WaveField:
    """Several sea states' components, blended by per-state weights, sampled in one numpy pass.

    ``weights[s]`` is the ramp position of sea state ``s``; its amplitudes scale by
    ``smoothstep(weights[s])``. :meth:`set_active` picks the state the weights move to;
    :meth:`advance` moves them linearly over ``ramp_s`` seconds (instantly when ``ramp_s`` is 0).
    """

    def __init__(self, components: Sequence[WaveComponents], active: int, ramp_s: float = 1.0):
        if not components:
            raise ValueError("WaveField needs at least one component set")
        if ramp_s < 0:
            raise ValueError(f"ramp_s must be >= 0, got {ramp_s}")
        self.components = tuple(components)
        self.ramp_s = float(ramp_s)
        self.weights = np.zeros(len(self.components))
        self.weights[active] = 1.0
        self.active = int(active)
        self._rebuild()

    def set_active(self, active: int) -> None:
        self.active = int(active)
        if self.ramp_s == 0.0:
            self.weights[:] = 0.0
            self.weights[self.active] = 1.0
            self._rebuild()

    def advance(self, dt: float) -> None:
        """Move the blend weights ``dt`` seconds toward the active sea state."""
        if self._settled:
            return
        target = np.zeros_like(self.weights)
        target[self.active] = 1.0
        rate = np.inf if self.ramp_s == 0.0 else dt / self.ramp_s
        step = np.clip(target - self.weights, -rate, rate)
        self.weights = np.clip(self.weights + step, 0.0, 1.0)
        self._rebuild()

    @property
    def _settled(self) -> bool:
        """Whether the weights already sit on the active state (then nothing moves)."""
        return self._settled_on == self.active

    def _rebuild(self) -> None:
        """Cache the matrices of the components that currently carry energy, so that
        :meth:`sample` is one matmul, one cos and one matmul for all points and components.

        The unscaled matrices depend only on which states take part; they are built once per
        such set, and a ramp step only rescales them (it runs at every physics substep).
        """
        w = self.weights
        done = w[self.active] == 1.0 and np.count_nonzero(w) == 1
        self._settled_on = self.active if done else -1
        members = tuple(
            i for i, c in enumerate(self.components) if self.weights[i] > 0 and c.m0 > 0
        )
        if not members:
            self._n = 0
            self._members = members
            return
        if members != getattr(self, "_members", None):
            self._members = members
            self._build_static(members)
        # Amplitude scale smoothstep(w) and its time derivative while the ramp moves.
        scale, rate = [], []
        for i in members:
            wi = float(self.weights[i])
            direction = 1.0 if i == self.active else -1.0
            scale.append(wi * wi * (3.0 - 2.0 * wi))
            rate.append(
                0.0 if self.ramp_s == 0.0 else 6.0 * wi * (1.0 - wi) * direction / self.ramp_s
            )
        per_comp = np.repeat(scale, self._sizes)
        self._coef = self._unit_coef * np.concatenate([per_comp, per_comp])[:, None]
        self._coef[: self._n, 3] = self._unit_amp * np.repeat(rate, self._sizes)

    def _build_static(self, members: tuple[int, ...]) -> None:
        parts = [self.components[i] for i in members]
        self._sizes = [c.amplitude.size for c in parts]
        a = np.concatenate([c.amplitude for c in parts])
        omega = np.concatenate([c.omega for c in parts])
        k = np.concatenate([c.k for c in parts])
        th = np.concatenate([c.direction for c in parts])
        self._n = a.size
        # cos and sin in one call: columns N.. carry phase - pi/2, whose cos is the sin.
        self._omega2 = np.concatenate([omega, omega])
        phase = np.concatenate([c.phase for c in parts])
        self._phase2 = np.concatenate([phase, phase - np.pi / 2])
        kx, ky = k * np.cos(th), k * np.sin(th)
        self._k2 = np.stack([np.concatenate([kx, kx]), np.concatenate([ky, ky])])  # (2, 2N)
        aw = a * omega
        aw2 = aw * omega
        zero = np.zeros_like(a)
        # h = cos(ph) . a ; (u, v) = cos(ph) . a w (cos th, sin th) ;
        # dh/dt = sin(ph) . a w + cos(ph) . da/dt (the last only while a ramp runs) ;
        # (du/dt, dv/dt) = sin(ph) . a w^2 (cos th, sin th).  Unit amplitude scale here.
        cos_part = np.stack([a, aw * np.cos(th), aw * np.sin(th), zero, zero, zero], axis=1)
        sin_part = np.stack([zero, zero, zero, aw, aw2 * np.cos(th), aw2 * np.sin(th)], axis=1)
        self._unit_coef = np.vstack([cos_part, sin_part])  # (2N, 6)
        self._unit_amp = a

    def sample(self, xy: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At points ``xy`` (P, 2) and time t: surface height (P,), surface water velocity
        (P, 3) and horizontal water acceleration (P, 2) (linear theory, at the surface).

        The time part of the phase is wrapped to [0, 2 pi) in float64 and the cos/sin are then
        taken in float32, which numpy vectorises (about 6x faster than float64 here); with
        ``|k . x| <~ 300 rad`` on the lake the phase error is ~2e-5 rad, i.e. micrometres.
        """
        if self._n == 0:
            n = xy.shape[0]
            return np.zeros(n), np.zeros((n, 3)), np.zeros((n, 2))
        ph = xy @ self._k2
        ph += np.remainder(self._phase2 - self._omega2 * t, 2.0 * np.pi)
        out = np.cos(ph.astype(np.float32)) @ self._coef
        return out[:, 0], out[:, 1:4], out[:, 4:6]
