"""The quadrotor's own physics for a privileged planner (:mod:`sa_envs.core.simulator`).

Besides pybullet's state, PyFlyt keeps a control step's state in Python: the Aviary's
counters, contact array and random stream (motor noise), each drone's setpoint, motor
throttles, body velocities and its rate PIDs (numba jitclasses, saved field by field). The
wind field's active condition is not saved: only the env's schedule changes it, and a step
here never advances the schedule (the nominal world swaps it for its block). A step here
is what the env's ``step`` does to the physics: PyFlyt's set-point, then
``env_step_ratio`` Aviary steps.

The nominal world: no wind (the scenario's "nominal" condition, calm air).
"""

from __future__ import annotations

import numpy as np

from sa_envs.core.control import checked_action
from sa_envs.core.simulator import Simulator

#: What a control step changes in PyFlyt 0.29 (every other attribute is set once when the
#: Aviary is built; copying all of them made a restore 5x slower). The motors and bodies
#: draw from the Aviary's ``np_random``, restored in place. The tests check that a rollout
#: leaves the env as a bare pybullet restore would, bit for bit.
_AVIARY_FIELDS = ("np_random", "physics_steps", "aviary_steps", "elapsed_time", "contact_array")
_DRONE_FIELDS = ("setpoint", "pwm", "state", "aux_state")
_PID_FIELDS = ("_integral", "_prev_error")


class QuadXSimulator(Simulator):
    """:class:`~sa_envs.core.simulator.Simulator` of a
    :class:`~sa_envs.quadx.env.QuadXGatesWindEnv`."""

    nominal_doc = "calm air (no wind) throughout"

    def __init__(self, env):
        super().__init__(env)
        self.nominal_condition = env.conditions.id_of("nominal")
        self._held: int | None = None

    @property
    def client(self):
        return self.env.env  # PyFlyt's Aviary is a pybullet client

    def _python_fields(self) -> list[tuple[object, str]]:
        aviary = getattr(self.env, "env", None)
        if aviary is None:
            raise RuntimeError("the env has not been reset: nothing to snapshot")
        fields = [(aviary, k) for k in _AVIARY_FIELDS]
        for drone in aviary.drones:
            fields += [(drone, k) for k in _DRONE_FIELDS]
            fields += [(drone.motors, "throttle"), (drone.body, "local_body_velocities")]
            for pid in (*drone.PIDs, *drone.z_PIDs):
                fields += [(pid, k) for k in _PID_FIELDS]
        return fields  # the wind's active condition: only the schedule changes it, never here

    def step(self, action: np.ndarray) -> np.ndarray:
        a = checked_action(action, self.env.action_space, "[p, q, r, thrust]")
        aviary = self.env.env
        aviary.set_setpoint(0, a)
        for _ in range(self.env.env_step_ratio):
            aviary.step()
        return self.state()

    def state(self) -> np.ndarray:
        return np.asarray(self.env.env.state(0), dtype=np.float64).reshape(12).copy()

    def _set_nominal(self, on: bool) -> None:
        wind = self.env._wind
        if on:
            self._held, wind.active = wind.active, self.nominal_condition
        else:
            wind.active = self._held if self._held is not None else wind.active
            self._held = None
