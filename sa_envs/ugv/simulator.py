"""The ground robot's own physics for a privileged planner (:mod:`sa_envs.core.simulator`).

Besides pybullet's state, a control step changes the wheel targets, the surface each wheel
was last given, the motor readings and the surface ids under the wheels. pybullet's
``restoreState`` does not restore a body's contact friction (set by ``changeDynamics``), so
:meth:`UGVSimulator.restore` gives each wheel its saved surface again.

The nominal world: every wheel on the surface class that covers most of this world's map
(:attr:`UGVSimulator.nominal_condition`), a real surface of the set, with its friction and
rolling resistance.
"""

from __future__ import annotations

import numpy as np

from sa_envs.core.control import checked_action
from sa_envs.core.simulator import Simulator, Snapshot


class UGVSimulator(Simulator):
    """:class:`~sa_envs.core.simulator.Simulator` of a :class:`~sa_envs.ugv.env.UGVEnv`."""

    def __init__(self, env):
        super().__init__(env)
        counts = np.bincount(env.terrain.patches.ravel(), minlength=len(env.conditions))
        self.nominal_condition = int(np.argmax(counts))
        name = env.conditions[self.nominal_condition].name
        share = counts[self.nominal_condition] / counts.sum()
        self.nominal_doc = (
            f"every wheel on {name}, the most common surface of this map ({share:.0%})"
        )

    @property
    def client(self):
        return self.env.sim.client

    def _python_fields(self) -> list[tuple[object, str]]:
        sim = self.env.sim
        if sim.robot is None:
            raise RuntimeError("the env has not been reset: nothing to snapshot")
        return [(sim.robot, "_targets"), (sim.robot, "_surface"), (sim, "motors"),
                (sim, "wheel_latents")]  # fmt: skip

    def _after_restore(self, snap: Snapshot) -> None:
        robot = self.env.sim.robot
        saved = list(robot._surface)
        if any(s is None for s in saved):
            return  # never given a surface (cannot happen after reset's settling)
        robot._surface = [None] * len(saved)
        robot.set_surfaces(np.array([s[0] for s in saved]), np.array([s[1] for s in saved]))

    def step(self, action: np.ndarray) -> np.ndarray:
        a = checked_action(action, self.env.action_space, "[v, omega]")
        self.env.sim.step(float(a[0]), float(a[1]))
        return self.env.sim.state()

    def state(self) -> np.ndarray:
        return self.env.sim.state()

    def _set_nominal(self, on: bool) -> None:
        self.env.sim.surface_override = self.nominal_condition if on else None
