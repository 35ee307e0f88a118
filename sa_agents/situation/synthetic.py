"""Seeded piecewise-Gaussian streams with known switches: the detector's test bench.

Each situation is a Gaussian with its own mean and a random correlated covariance; the stream
visits situations in segments of random length, never the same situation twice in a row.
Used by the quickstart, the detection tests and the benchmark.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SwitchingStream:
    X: np.ndarray  # (n, d) the stream
    labels: np.ndarray  # (n,) true situation of each vector
    changepoints: np.ndarray  # indices where a new segment starts (excluding 0)
    means: np.ndarray  # (K, d)
    covariances: np.ndarray  # (K, d, d)


def random_covariance(rng: np.random.Generator, d: int, scale: float = 1.0) -> np.ndarray:
    """A random SPD matrix with eigenvalues spread over [0.2, 1] * scale^2."""
    Q, _ = np.linalg.qr(rng.normal(size=(d, d)))
    eig = rng.uniform(0.2, 1.0, size=d) * scale**2
    return (Q * eig) @ Q.T


def switching_stream(
    d: int = 26,
    n_situations: int = 4,
    n_segments: int = 12,
    segment_length: tuple[int, int] = (60, 140),
    separation: float = 1.0,
    seed: int = 0,
    sequence_seed: int | None = None,
) -> SwitchingStream:
    """A stream of ``n_segments`` segments; situation means differ by ``separation`` std per dim
    (in expectation, along random directions) and covariances differ in shape and scale.

    ``seed`` fixes the situations; ``sequence_seed`` (default: ``seed``) fixes the order,
    lengths and samples, so a second stream over the *same* situations can serve as test data.
    """
    if n_situations < 2 or n_segments < 1:
        raise ValueError("need n_situations >= 2 and n_segments >= 1")
    rng = np.random.default_rng(seed)
    means = rng.normal(scale=separation, size=(n_situations, d))
    scales = rng.uniform(0.6, 1.5, size=n_situations)
    covs = np.array([random_covariance(rng, d, s) for s in scales])
    if sequence_seed is not None:
        rng = np.random.default_rng([seed, sequence_seed])
    labels, cps, chunks = [], [], []
    current = int(rng.integers(n_situations))
    for seg in range(n_segments):
        if seg > 0:
            current = (current + int(rng.integers(1, n_situations))) % n_situations
            cps.append(sum(len(c) for c in chunks))
        n = int(rng.integers(segment_length[0], segment_length[1] + 1))
        chunks.append(rng.multivariate_normal(means[current], covs[current], size=n))
        labels += [current] * n
    return SwitchingStream(
        X=np.vstack(chunks),
        labels=np.array(labels),
        changepoints=np.array(cps, dtype=int),
        means=means,
        covariances=covs,
    )


@dataclass(frozen=True)
class DynamicsStream:
    X: np.ndarray  # (n, n_inputs + 3): [z; y; an unaffected noise entry]
    labels: np.ndarray  # (n,) true situation of each vector
    coef: np.ndarray  # (n_inputs, 2) the shared dynamics
    offsets: np.ndarray  # (K, 2) what each situation adds to y


def dynamics_stream(
    n: int = 1500,
    n_inputs: int = 4,
    seed: int = 0,
    segment_length: tuple[int, int] = (80, 130),
    command_hold: tuple[int, int] = (15, 40),
    noise: float = 0.3,
) -> DynamicsStream:
    """Transitions whose *dynamics* switch while the *policy* switches more often.

    ``y = B^T z + c_k + noise`` with inputs ``z`` (a piecewise-constant command held 15-39
    steps, plus jitter) and three situations that add an offset ``c_k`` to ``y`` for 80-129
    steps; ``B`` is the same for every ``seed`` (a new seed is new data from the same
    robot). The joint model of ``[z; y]`` changes at every new command; only the conditional
    one changes only with the situation. A last entry of pure noise is not affected by
    anything (what a feature selection should leave out).
    """
    rng = np.random.default_rng(seed)
    B = np.random.default_rng(123).normal(size=(n_inputs, 2)) * 0.5
    offsets = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
    Z = np.zeros((n, n_inputs))
    labels = np.zeros(n, dtype=np.int64)
    t, k, left = 0, 0, 0
    cmd = np.zeros(n_inputs)
    while t < n:
        end = min(n, t + int(rng.integers(*segment_length)))
        for i in range(t, end):
            if left <= 0:
                cmd = rng.normal(scale=2.0, size=n_inputs)
                left = int(rng.integers(*command_hold))
            left -= 1
            Z[i] = cmd + 0.3 * rng.normal(size=n_inputs)
            labels[i] = k
        t, k = end, (k + int(rng.integers(1, 3))) % 3
    Y = Z @ B + offsets[labels] + noise * rng.normal(size=(n, 2))
    X = np.hstack([Z, Y, rng.normal(size=(n, 1))])
    return DynamicsStream(X, labels, B, offsets)


@dataclass(frozen=True)
class SwitchingLinearSystem:
    X: np.ndarray  # (n, n_inputs + q): [z; y]
    labels: np.ndarray  # (n,) the regime of each row
    episodes: np.ndarray  # (n,) episode index of each row
    n_inputs: int


def switching_linear_system(
    n: int = 3000,
    n_inputs: int = 4,
    q: int = 2,
    n_regimes: int = 3,
    segment_length: tuple[int, int] = (30, 90),
    episode_length: int = 400,
    noise: float = 0.2,
    offset: float = 1.0,
    seed: int = 0,
    system_seed: int = 7,
) -> SwitchingLinearSystem:
    """Rows of a switching linear regression ``y = (B + D_k)^T z + c_k + e_k``.

    The regimes share most of their dynamics ``B`` and differ by an offset ``c_k`` (norm
    about ``offset``), a small slope change ``D_k`` and their own noise scale: the
    structure of a wind acting on a drone. The regime switches after 30-89 rows, never to
    itself, and an episode restarts every ``episode_length`` rows with a random regime.
    ``system_seed`` fixes the regimes (the robot), ``seed`` the data.
    """
    srng = np.random.default_rng(system_seed)
    B = srng.normal(size=(n_inputs, q)) * 0.5
    D = srng.normal(size=(n_regimes, n_inputs, q)) * 0.1
    c = srng.normal(size=(n_regimes, q))
    c *= offset / np.linalg.norm(c, axis=1, keepdims=True)
    scales = noise * srng.uniform(0.7, 1.4, size=n_regimes)
    rng = np.random.default_rng(seed)
    labels = np.zeros(n, dtype=np.int64)
    episodes = np.arange(n) // int(episode_length)
    k, left = 0, 0
    for t in range(n):
        if t % episode_length == 0:
            k, left = int(rng.integers(n_regimes)), int(rng.integers(*segment_length))
        elif left <= 0:
            k = (k + int(rng.integers(1, n_regimes))) % n_regimes
            left = int(rng.integers(*segment_length))
        left -= 1
        labels[t] = k
    Z = rng.normal(size=(n, n_inputs))
    Y = np.einsum("ni,niq->nq", Z, B[None] + D[labels]) + c[labels]
    Y += scales[labels][:, None] * rng.normal(size=(n, q))
    return SwitchingLinearSystem(np.hstack([Z, Y]), labels, episodes, int(n_inputs))


@dataclass(frozen=True)
class Series:
    """A 1-D series shaped like a logged sensor record, with its true segment starts."""

    name: str
    y: np.ndarray  # (n,) with NaN where a value is missing
    changepoints: list[int]


def realistic_series(kind: str, seed: int = 0) -> Series:
    """Series with the defects of real logs, generated (no dataset is vendored):

    - ``"levels"``: piecewise-constant levels with Student-t (3 dof) noise, 1 % gross spikes
      (10-30 sd, a sensor glitch) and up to 3 % missing values in six 5-row gaps (which
      may overlap); like a well log.
    - ``"nile"``: 100 annual values, mean 1100 then 850 from year 28 on, sd 125, one missing
      year: the shape of the Nile flow record (Cobb 1978), not its data.
    - ``"trend"``: a piecewise-linear trend (slope changes) with AR(1) noise, 2 % missing.
    """
    rng = np.random.default_rng(seed)
    if kind == "levels":
        cps = [150, 320, 400, 610, 780]
        levels = [0.0, 3.0, -1.0, 2.0, -2.5, 0.5]
        y = np.concatenate(
            [np.full(b - a, lv) for a, b, lv in zip([0, *cps], [*cps, 1000], levels, strict=True)]
        )
        y = y + 0.5 * rng.standard_t(3, size=len(y))
        spikes = rng.random(len(y)) < 0.01
        y[spikes] += rng.choice([-1, 1], spikes.sum()) * rng.uniform(5, 15, spikes.sum())
        gaps = rng.choice(len(y) - 5, 6, replace=False)
        for g in gaps:
            y[g : g + 5] = np.nan
        return Series(kind, y, cps)
    if kind == "nile":
        y = np.where(np.arange(100) < 28, 1100.0, 850.0) + 125.0 * rng.normal(size=100)
        y[int(rng.integers(40, 90))] = np.nan
        return Series(kind, y, [28])
    if kind == "trend":
        cps = [120, 260, 390]
        slopes = [0.02, -0.03, 0.0, 0.04]
        n = 500
        y = np.zeros(n)
        level, k = 0.0, 0
        e = 0.0
        for t in range(n):
            if k < len(cps) and t == cps[k]:
                k += 1
            level += slopes[k]
            e = 0.5 * e + 0.15 * rng.normal()
            y[t] = level + e
        y[rng.random(n) < 0.02] = np.nan
        return Series(kind, y, cps)
    raise ValueError(f"unknown series kind {kind!r}; choose levels, nile or trend")
