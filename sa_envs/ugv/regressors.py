"""The ground robot's inverse-dynamics regressors: what the motors' effort depends on.

The surface acts on a skid-steer robot mostly through its motors: turning on the spot on
concrete takes about three times the torque it takes on wet leaves, and mud's rolling
resistance costs torque at every speed, while the achieved speeds differ by a few percent
(``results/validity/effects.md``). So the ground robot's situation models predict the two
sides' efforts (``torque_left``, ``torque_right``) from the motion the effort produced, an
inverse-dynamics model, on these regressors of the transition (all from the state after the
step unless marked as a change):

* gravity in the body frame: ``sin(pitch)``, ``sin(roll)``, ``cos(roll) cos(pitch)``;
* the encoders: mean wheel speed and right-minus-left difference (rad/s);
* inertia: the step's change of forward speed and of yaw rate, and the speeds themselves;
* Coulomb terms: ``tanh(w / c)`` of the mean and the difference for ``c`` = 0.3, 1, 3 rad/s.
  Rolling resistance and the skid-steer turning resistance are dry friction: about constant
  in size once the wheels turn or skid, with the sign of the motion. A linear model on
  these smooth signs learns each surface's resistance as its coefficients.

Chosen on the streams of ``benchmarks/validity_report.py`` (seed 0; eight designs compared)
because they identify the surface better than the forward model of ``[vx, wz, torques]`` on
``[f(s_prev), a]``, also on seed 1's streams, which no choice saw (the label-fitted NMI of
both: ``docs/results.md``, "Hidden conditions the robot can feel").
"""

from __future__ import annotations

import numpy as np

from sa_envs.core.regressors import TransitionRegressors
from sa_envs.core.state import UGV_STATE_LAYOUT

#: Scales (rad/s of wheel speed) of the smooth Coulomb signs.
COULOMB_SCALES = (0.3, 1.0, 3.0)

_I = {n: UGV_STATE_LAYOUT.index(n) for n in UGV_STATE_LAYOUT.names}


def _skid_steer(s_prev: np.ndarray, a: np.ndarray, s: np.ndarray) -> np.ndarray:
    roll, pitch = s[:, _I["roll"]], s[:, _I["pitch"]]
    left, right = s[:, _I["wheel_speed_left"]], s[:, _I["wheel_speed_right"]]
    mean, diff = (left + right) / 2, right - left
    vx, wz = s[:, _I["vx"]], s[:, _I["wz"]]
    cols = [
        np.sin(pitch),
        np.sin(roll),
        np.cos(roll) * np.cos(pitch),
        mean,
        diff,
        vx - s_prev[:, _I["vx"]],
        wz - s_prev[:, _I["wz"]],
        vx,
        wz,
    ]
    for c in COULOMB_SCALES:
        cols += [np.tanh(mean / c), np.tanh(diff / c)]
    return np.stack(cols, axis=1)


SKID_STEER_EFFORT = TransitionRegressors(
    names=(
        "sin_pitch",
        "sin_roll",
        "cos_roll_cos_pitch",
        "wheel_speed_mean",
        "wheel_speed_diff",
        "dvx",
        "dwz",
        "vx_now",
        "wz_now",
        *(f"{k}_{c:g}" for c in COULOMB_SCALES for k in ("coulomb_mean", "coulomb_diff")),
    ),
    function=_skid_steer,
    doc="inverse-dynamics regressors of the skid-steer motor effort",
)
