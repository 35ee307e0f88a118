"""Privileged access to an env's own physics: snapshot, restore, step, and a nominal world.

Why: a planner that rolls its candidates through the true simulator is the ceiling a perfect
learned model could reach with the same planner and cost (``Sim-MPC`` in ``sa-compare``).
Copying a pybullet world into a second client is not exact: Bullet's contact caches are not
copied, and on the ground robot such a copy was 2.6e-2 off after one step and 0.13 after
twenty. ``saveState`` / ``restoreState`` in the env's *own* client, with the env's
Python-side state saved beside it, continues bit for bit. So a :class:`Simulator` rolls
candidates in the controlled env's client and puts everything back afterwards; the env's
stream is then the same as without planning (tests check both).

What a step here is: the env's physics for one control step under the hidden condition
active *now*, held (the env's switching schedule never advances here, so a rollout does not
see the future switches, just as a learned model holds its symbol over the horizon). No
reward, termination or ``info`` is computed: the planner's cost reads the states.

:meth:`Simulator.nominal` replaces the hidden condition by one nominal condition inside a
block (``Sim-MPC-blind``): the same physics, blind to the condition.

pybullet's ``restoreState`` is not always a no-op: on PyFlyt's quadrotor it refreshes the
link frames that link-frame forces (the motors' thrust) are applied in, which an ordinary
step leaves one physics substep old, so after a restore the next step differs from one
without it (by ~6e-5 in the state after one control step). Every rollout therefore starts
from a restored world, exactly like the env after the plan: a rollout's first step *is* the
env's next step, on every platform. On the ground robot and the boat a restore changes
nothing, and the env's stream under planning is bit-identical to one without; on the
quadrotor it is identical to one with a bare save and restore at each plan (tested).

This is for privileged baselines only; no agent may plan with it.
"""

from __future__ import annotations

import contextlib
import copy
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass
class Snapshot:
    """A saved world: pybullet's in-memory state id and the Python-side state beside it."""

    bullet_id: int
    python: Any
    released: bool = False


class ObjectState:
    """Some objects' attributes (each platform names the ones a step changes), copied so
    that they can be put back exactly.

    Arrays that alias each other stay aliased (one deep copy for all of them); a
    ``numpy.random.Generator`` is never copied but restored in place (its bit generator's
    state), since several objects may share one stream.
    """

    def __init__(self, fields: list[tuple[object, str]]):
        self.fields = list(fields)
        values = [getattr(obj, name) for obj, name in self.fields]
        self.generators = _generators(values)
        keep = {id(g): g for g in self.generators}
        self.values = copy.deepcopy(values, dict(keep))
        self.generator_states = [copy.deepcopy(g.bit_generator.state) for g in self.generators]

    def restore(self) -> None:
        keep = {id(g): g for g in self.generators}
        values = copy.deepcopy(self.values, dict(keep))
        for (obj, name), v in zip(self.fields, values, strict=True):
            setattr(obj, name, v)
        for g, st in zip(self.generators, self.generator_states, strict=True):
            g.bit_generator.state = copy.deepcopy(st)


def _generators(values: list) -> list[np.random.Generator]:
    found: dict[int, np.random.Generator] = {}

    def visit(v: Any) -> None:
        if isinstance(v, np.random.Generator):
            found[id(v)] = v
        elif isinstance(v, (list, tuple)):
            for x in v:
                visit(x)
        elif isinstance(v, dict):
            for x in v.values():
                visit(x)

    for v in values:
        visit(v)
    return list(found.values())


class Simulator(ABC):
    """An env's own physics, for a planner that must leave the env as it found it.

    Subclasses bind one env (``env.unwrapped``) and implement :meth:`_python_fields` (the
    Python-side state a control step changes), :meth:`step` and :meth:`state`, and
    :meth:`_set_nominal` (turn the nominal condition on or off).
    """

    #: Index (``info["latent"]``) of the condition :meth:`nominal` puts in place.
    nominal_condition: int = 0
    #: What :meth:`nominal` does, in words (reports say which nominal world was used).
    nominal_doc: str = ""

    def __init__(self, env: Any):
        self.env = env
        self._nominal = False

    # ------------------------------------------------------------------ the client
    @property
    @abstractmethod
    def client(self) -> Any:
        """The env's pybullet client."""

    @abstractmethod
    def _python_fields(self) -> list[tuple[object, str]]:
        """``(object, attribute)`` pairs of everything a control step changes in Python."""

    @abstractmethod
    def step(self, action: np.ndarray) -> np.ndarray:
        """One control step of the physics under the condition active now (or the nominal
        one, inside :meth:`nominal`); returns the state (float64, the env's layout)."""

    @abstractmethod
    def state(self) -> np.ndarray:
        """The env's current state (float64, ``env.state_layout``)."""

    @abstractmethod
    def _set_nominal(self, on: bool) -> None:
        """Put the nominal condition in place of the hidden one (``on``) or take it away."""

    def _after_restore(self, snap: Snapshot) -> None:
        """What pybullet's ``restoreState`` does not put back (e.g. contact friction);
        nothing by default."""
        return None

    # ------------------------------------------------------------------ snapshots
    def snapshot(self) -> Snapshot:
        """Save the world as it is now (release it with :meth:`release`)."""
        return Snapshot(int(self.client.saveState()), ObjectState(self._python_fields()))

    def restore(self, snap: Snapshot) -> None:
        """Put the world back exactly as it was at ``snap``."""
        if snap.released:
            raise ValueError("this snapshot was released")
        self.client.restoreState(stateId=snap.bullet_id)
        snap.python.restore()
        self._after_restore(snap)

    def release(self, snap: Snapshot) -> None:
        """Free pybullet's copy of ``snap`` (safe to call twice)."""
        if not snap.released:
            self.client.removeState(snap.bullet_id)
            snap.released = True

    @contextlib.contextmanager
    def detour(self) -> Iterator[Snapshot]:
        """Anything done inside the block is undone at its end (also on error): the env
        continues as if the block had not run."""
        snap = self.snapshot()
        try:
            yield snap
        finally:
            if self._nominal:
                self._set_nominal(False)
                self._nominal = False
            self.restore(snap)
            self.release(snap)

    @contextlib.contextmanager
    def nominal(self) -> Iterator[None]:
        """Inside the block, steps run under :attr:`nominal_condition` instead of the
        hidden condition; the same physics otherwise."""
        if self._nominal:
            yield
            return
        self._set_nominal(True)
        self._nominal = True
        try:
            yield
        finally:
            if self._nominal:
                self._set_nominal(False)
                self._nominal = False

    def rollout(self, actions: np.ndarray, blind: bool = False) -> np.ndarray:
        """States ``[B, H+1, S]`` of every action sequence ``actions [B, H, a]`` from the
        state now (row 0), each from the same start; the world is left as it was."""
        acts = np.asarray(actions, dtype=np.float64)
        if acts.ndim != 3:
            raise ValueError(f"actions must be [B, H, a], got shape {acts.shape}")
        b, h, _ = acts.shape
        with self.detour() as snap:
            s0 = self.state()
            out = np.empty((b, h + 1, s0.size))
            out[:, 0] = s0
            with self.nominal() if blind else contextlib.nullcontext():
                for i in range(b):
                    self.restore(snap)  # the first too: see the module docstring
                    for t in range(h):
                        out[i, t + 1] = self.step(acts[i, t])
        return out


def simulator_of(env: Any) -> Simulator:
    """The privileged :class:`Simulator` of a (possibly wrapped) ``sa_envs`` env, from its
    platform descriptor; ``TypeError`` where the platform has none."""
    from sa_envs.core.platform import platform_of

    u = getattr(env, "unwrapped", env)
    make = platform_of(u).simulator
    if make is None:
        raise TypeError(f"platform {platform_of(u).name!r} has no privileged simulator")
    return make(u)
