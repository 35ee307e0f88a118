"""The boat's own physics for a privileged planner (:mod:`sa_envs.core.simulator`).

Besides pybullet's state, a control step changes the env's clock (``time``, ``_tick``), the
last wrench, the state it read and the wave field's blend (its weights while a switch
cross-fades). A step here is what the env's ``step`` does to the physics: the thrusters'
command, the sea state active now, ``substeps`` physics steps with the water forces.

The nominal world: a calm lake (the "calm" sea state, no waves).
"""

from __future__ import annotations

import numpy as np

from sa_envs.asv.hull import mix
from sa_envs.asv.waves import WaveField
from sa_envs.core.control import checked_action
from sa_envs.core.simulator import Simulator


class ASVSimulator(Simulator):
    """:class:`~sa_envs.core.simulator.Simulator` of an :class:`~sa_envs.asv.env.ASVEnv`."""

    nominal_doc = "a calm lake (no waves) throughout"

    def __init__(self, env):
        super().__init__(env)
        self.nominal_condition = env.conditions.id_of("calm")
        self._calm: WaveField | None = None

    @property
    def client(self):
        return self.env.sim.client

    def _python_fields(self) -> list[tuple[object, str]]:
        e = self.env
        if e.waves is None:
            raise RuntimeError("the env has not been reset: nothing to snapshot")
        # the whole field: its blend weights and the caches rebuilt from them
        return [(e, "time"), (e, "_tick"), (e, "_last_wrench"), (e, "_state"), (e, "waves")]

    def step(self, action: np.ndarray) -> np.ndarray:
        e = self.env
        a = checked_action(action, e.action_space, "[thrust, yaw]")
        thrust = e.hull.thrust_command(mix(a[0], a[1]))
        if self._calm is not None:
            live, e.waves = e.waves, self._calm
            try:
                e._simulate(thrust)
            finally:
                e.waves = live
        else:
            e.waves.set_active(e.schedule.active)
            e._simulate(thrust)
        e._read_state()
        return e._state.copy()

    def state(self) -> np.ndarray:
        return np.asarray(self.env._state, dtype=np.float64).copy()

    def _set_nominal(self, on: bool) -> None:
        if on:
            waves = self.env.waves
            self._calm = WaveField(waves.components, self.nominal_condition, ramp_s=0.0)
        else:
            self._calm = None
