"""Model Predictive Path Integral control in the PDDM / mbrl-lib form, written from scratch.

Each call to :meth:`MPPI.plan` runs ``iterations`` rounds of: sample ``population`` action
sequences around the current mean, filter the noise over the horizon, roll every candidate
through a dynamics function, score it with a cost function, and move the mean to the
reward-weighted average of the candidates, with weights ``exp(gamma (R - R_max))`` and
``R = -cost``. The first action of the mean is executed; the mean is then shifted one step
(warm start) for the next call.

Differences from mbrl-lib 0.2.0's ``MPPIOptimizer``, and why:

- **sigma is applied.** mbrl-lib overwrites the noise scale, so ``sigma`` has no effect
  there. Here ``eps ~ N(0, sigma^2)`` for real (tests check the spread scales with sigma).
- **Normalized action units.** Sampling, sigma, filtering and clipping happen in ``[-1, 1]``
  per action dimension, mapped affinely to the env's bounds for the dynamics and the cost.
  ``sigma = 0.4`` thus means the same thing for a UGV (``v`` in m/s, ``omega`` in rad/s) and
  for a quadrotor (rates in rad/s, thrust in [0, 0.8]) — the paper uses one sigma for both.
- **Correlated noise** (PDDM's filter) ``u_h = beta (mean_h + eps_h) + (1 - beta) u_{h-1}``
  with ``u_{-1}`` the action executed last step, so the first action does not jump.
- Non-finite costs (diverged rollouts) get zero weight instead of being replaced by a number.

The dynamics function is ``(states [B, S], actions [B, a], t) -> next_states [B, S]`` and
the cost function ``(states [B, H+1, S], actions [B, H, a]) -> cost [B]`` (``states[:, 0]`` is
the current state): SA-PETS, PETS, CaDM and the analytic Dubins model all plan through this
seam. Trajectory sampling (one ensemble member per candidate, symbol held constant) lives in
the dynamics function, see :class:`sa_agents.pets.dynamics.EnsembleDynamics`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch

from sa_agents.pets.dynamics import rollout_steps
from sa_agents.pets.ensemble import MATMUL_DTYPES
from sa_agents.util import single_thread
from sa_envs.core.platform import Platform

DynamicsFn = Callable[[torch.Tensor, torch.Tensor, int], torch.Tensor]
CostFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def bf16_matmul_native(device: str | torch.device = "cpu") -> bool | None:
    """Whether bf16 matmuls run on bf16 units on ``device``: a GPU with them (Ampere and
    later, ``torch.cuda.is_bf16_supported``) or a CPU with AVX512-BF16 or AMX (``True``); a
    CPU without them (``False``: oneDNN emulates bf16 there;
    with its ISA capped by ``ONEDNN_MAX_CPU_ISA`` on the development machine, the bf16
    planner was 1.3x (AVX-512) to 15-18x (AVX2) *slower* than float32,
    ``results/bench-planning``); ``None`` when this torch cannot tell."""
    dev = torch.device(device)
    if dev.type == "cuda":
        return bool(torch.cuda.is_bf16_supported()) if torch.cuda.is_available() else None
    if dev.type != "cpu":
        return None
    checks = [getattr(torch.cpu, f, None) for f in ("_is_avx512_bf16_supported",
                                                    "_is_amx_tile_supported")]  # fmt: skip
    if any(c is None for c in checks):
        return None
    return any(bool(c()) for c in checks)


@dataclass(frozen=True)
class MPPIConfig:
    """MPPI hyperparameters (names as in the paper's tables).

    ``sigma`` is the noise standard deviation in normalized action units (the action box
    mapped to ``[-1, 1]``); ``beta = 1`` turns the noise filter off.

    ``action_low`` / ``action_high`` (env units, one entry per action dimension; ``None``:
    the env's bounds) narrow the box the planner searches: :class:`MPPI` plans inside their
    intersection with the env's box. A learned model is only trusted where its data went;
    the quadrotor's gate data commands yaw rates within +-0.75 rad/s (p99) of the env's
    +-pi, and plans that spun the drone left the model's data (``results/quadx-wind/``).

    ``matmul_dtype``: ``"float32"`` (default: plans reproducible to the bit, the same as the
    step-by-step rollout) or ``"bfloat16"``, the learned model's hidden-layer matmuls in bf16
    (:class:`~sa_agents.pets.dynamics.EnsembleDynamics`): 1.5-2x faster plans on a CPU with
    bf16 units (AVX512-BF16, AMX) or a GPU, 1.3-18x slower on a CPU without them
    (:func:`bf16_matmul_native`; ``benchmarks/planner_speed.py`` times both and measures how
    far the plans move).
    """

    horizon: int = 10
    population: int = 1500
    iterations: int = 2
    gamma: float = 0.9
    sigma: float = 0.4
    beta: float = 0.4
    action_low: tuple[float, ...] | None = None
    action_high: tuple[float, ...] | None = None
    matmul_dtype: str = "float32"

    def __post_init__(self) -> None:
        if self.horizon < 1 or self.population < 1 or self.iterations < 1:
            raise ValueError(f"horizon, population and iterations must be >= 1: {self}")
        if not (self.gamma > 0 and self.sigma >= 0 and 0 < self.beta <= 1):
            raise ValueError(f"need gamma > 0, sigma >= 0, 0 < beta <= 1: {self}")
        if self.matmul_dtype not in MATMUL_DTYPES:
            raise ValueError(
                f"matmul_dtype must be one of {sorted(MATMUL_DTYPES)}, got {self.matmul_dtype!r}"
            )
        for name in ("action_low", "action_high"):
            v = getattr(self, name)
            if v is not None:  # lists from JSON become tuples (the config stays hashable)
                v = tuple(float(x) for x in np.asarray(v, dtype=np.float64).reshape(-1))
                if not v or not all(np.isfinite(v)):
                    raise ValueError(f"{name} must be finite numbers, got {getattr(self, name)}")
                object.__setattr__(self, name, v)
        lo, hi = self.action_low, self.action_high
        if lo is not None and hi is not None:
            if len(lo) != len(hi):
                raise ValueError(f"action_low has {len(lo)} entries, action_high {len(hi)}")
            if any(h <= low for low, h in zip(lo, hi, strict=True)):
                raise ValueError(f"need action_high > action_low, got {lo} / {hi}")

    def box(self, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The planner's box: this config's bounds intersected with the env's ``low, high``;
        ``ValueError`` for a bound of the wrong length or an empty intersection."""
        low = np.asarray(low, dtype=np.float64).reshape(-1)
        high = np.asarray(high, dtype=np.float64).reshape(-1)
        for name, v in (("action_low", self.action_low), ("action_high", self.action_high)):
            if v is not None and len(v) != low.size:
                raise ValueError(f"{name} has {len(v)} entries for {low.size} action dims")
        lo = low if self.action_low is None else np.maximum(low, self.action_low)
        hi = high if self.action_high is None else np.minimum(high, self.action_high)
        if np.any(hi <= lo):
            raise ValueError(f"the planner's box {lo} / {hi} is empty inside the env's "
                             f"{low} / {high}")  # fmt: skip
        return lo, hi

    @property
    def torch_matmul_dtype(self) -> torch.dtype:
        """:attr:`matmul_dtype` as a torch dtype (for ``EnsembleDynamics``)."""
        return MATMUL_DTYPES[self.matmul_dtype]

    def to_dict(self) -> dict:
        d = asdict(self)
        for name in ("action_low", "action_high"):
            if d[name] is not None:
                d[name] = list(d[name])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> MPPIConfig:
        return cls(**d)

    def with_(self, **changes) -> MPPIConfig:
        return replace(self, **changes)


def preset(name: str, platform: Platform) -> MPPIConfig:
    """The MPPI preset ``name`` ("paper" or "cpu") of a platform descriptor
    (``env.unwrapped.platform.planner``; the values and their measurements are in
    :mod:`sa_envs.core.defaults`)."""
    return MPPIConfig(**platform.planner_settings(name))


class MPPI:
    """Sampling-based MPC over a horizon, warm-started across calls, seeded.

    Args:
        action_low, action_high: the env's action box (env units); the planner searches it,
            or its intersection with ``config.action_low`` / ``action_high``, and its actions
            are always inside that.
        config: :class:`MPPIConfig`.
        seed: seeds the planner's own ``torch.Generator`` (same seed, same plans).
        device, dtype: where the population lives (must match the dynamics function's).
    """

    def __init__(
        self,
        action_low: np.ndarray,
        action_high: np.ndarray,
        config: MPPIConfig | None = None,
        seed: int = 0,
        device: str | torch.device = "cpu",
        dtype: torch.dtype = torch.float32,
    ):
        low = np.asarray(action_low, dtype=np.float64).reshape(-1)
        high = np.asarray(action_high, dtype=np.float64).reshape(-1)
        if low.shape != high.shape or not np.all(np.isfinite(low) & np.isfinite(high)):
            raise ValueError("action bounds must be finite and of the same shape")
        if np.any(high <= low):
            raise ValueError(f"need action_high > action_low, got {low} / {high}")
        self.config = config or MPPIConfig()
        low, high = self.config.box(low, high)
        self.device = torch.device(device)
        self.dtype = dtype
        self.action_dim = low.size
        self._centre = torch.as_tensor((high + low) / 2, dtype=dtype, device=self.device)
        self._half = torch.as_tensor((high - low) / 2, dtype=dtype, device=self.device)
        self.seed = int(seed)
        self.generator = torch.Generator(device=self.device)
        self.reset(seed)
        self.last_info: dict[str, float] = {}

    # ------------------------------------------------------------------ state
    def reset(self, seed: int | None = None) -> None:
        """Forget the warm start (new episode); with ``seed``, reseed the generator too."""
        h, a = self.config.horizon, self.action_dim
        self.mean = torch.zeros(h, a, dtype=self.dtype, device=self.device)  # normalized units
        self.past_action = torch.zeros(a, dtype=self.dtype, device=self.device)
        if seed is not None:
            self.seed = int(seed)
            self.generator.manual_seed(self.seed)

    def to_env(self, u: torch.Tensor) -> torch.Tensor:
        """Normalized ``[-1, 1]`` actions to env units."""
        return self._centre + self._half * u

    def to_normalized(self, action: torch.Tensor) -> torch.Tensor:
        return (action - self._centre) / self._half

    @property
    def mean_actions(self) -> np.ndarray:
        """The current mean action sequence ``[H, a]`` in env units."""
        return self.to_env(self.mean).cpu().numpy()

    # --------------------------------------------------------------- sampling
    def sample_population(self, n: int | None = None) -> torch.Tensor:
        """``n`` (default: population) filtered, clipped candidates ``[n, H, a]``, normalized.

        ``u_h = clip(beta (mean_h + eps_h) + (1 - beta) u_{h-1})``, ``eps ~ N(0, sigma^2)``,
        ``u_{-1}`` = the last executed action.
        """
        cfg = self.config
        n = cfg.population if n is None else int(n)
        eps = torch.randn(
            n,
            cfg.horizon,
            self.action_dim,
            generator=self.generator,
            dtype=self.dtype,
            device=self.device,
        )
        raw = (self.mean + cfg.sigma * eps).clamp_(-1.0, 1.0)
        if cfg.beta == 1.0:
            return raw
        braw = raw.mul_(cfg.beta)  # beta * raw_h for every h at once (the same numbers)
        out = torch.empty_like(raw)
        prev = self.past_action.expand(n, -1)
        for h in range(cfg.horizon):
            prev = torch.add(braw[:, h], (1.0 - cfg.beta) * prev, out=out[:, h])
        return out.clamp_(-1.0, 1.0)

    def rollout(
        self, state: torch.Tensor, actions: torch.Tensor, dynamics: DynamicsFn
    ) -> torch.Tensor:
        """States ``[B, H+1, S]`` from ``state [S]`` under env-unit ``actions [B, H, a]``.

        A dynamics object with its own ``rollout(state, actions)`` (the ensemble's fused
        one, :meth:`~sa_agents.pets.dynamics.EnsembleDynamics.rollout`) rolls the whole
        horizon itself; any other is called once per step.
        """
        fused = getattr(dynamics, "rollout", None)
        if fused is not None:
            return fused(state, actions)
        return rollout_steps(dynamics, state, actions)

    # --------------------------------------------------------------- planning
    @torch.no_grad()
    def plan(
        self, state: np.ndarray | torch.Tensor, dynamics: DynamicsFn, cost: CostFn
    ) -> np.ndarray:
        """Optimize the action sequence from ``state``; return its first action (env units).

        The mean is shifted one step afterwards (the last entry repeats), so the next call
        starts from the rest of this plan.
        """
        cfg = self.config
        s0 = torch.as_tensor(np.asarray(state), dtype=self.dtype, device=self.device).reshape(-1)
        best = float("inf")
        with single_thread():
            for _ in range(cfg.iterations):
                u = self.sample_population()
                actions = self.to_env(u)
                states = self.rollout(s0, actions, dynamics)
                c = cost(states, actions).reshape(-1).to(self.dtype)
                if c.shape[0] != u.shape[0]:
                    raise ValueError(f"cost returned {c.shape[0]} values for {u.shape[0]} plans")
                reward = torch.where(torch.isfinite(c), -c, torch.full_like(c, -torch.inf))
                r_max = reward.max()
                if not torch.isfinite(r_max):
                    continue  # every rollout diverged: keep the current mean
                w = torch.exp(cfg.gamma * (reward - r_max))
                w = w / w.sum()
                self.mean = torch.einsum("n,nha->ha", w, u)
                best = min(best, float(-r_max))
        self.last_info = {"best_cost": best}
        return self.advance()

    def advance(self) -> np.ndarray:
        """Commit to the mean's first action without replanning: it becomes the executed
        action (the noise filter's ``u_{-1}``) and the mean shifts one step. :meth:`plan`
        ends with it; a controller that replans only every few steps calls it in between."""
        first = self.mean[0].clone()
        self.past_action = first
        self.mean = torch.cat([self.mean[1:], self.mean[-1:]], dim=0)
        return self.to_env(first).cpu().numpy().astype(np.float64)
