"""A tiny pure-numpy env with a hidden, switching terrain: fast enough for wrapper tests.

A unicycle with the ground-robot state layout. The hidden condition sets how much of the
commanded speed is realised, the lateral slip, the noise and the body's tilt (a side slope),
switching every 30-60 steps.
"""

import gymnasium as gym
import numpy as np

from sa_envs.core import GROUND_STATE_LAYOUT, Condition, ConditionSet, SwitchingSchedule

CONDITIONS = ConditionSet(
    [
        Condition("grip", {"gain": 1.0, "noise": 0.01, "slip": 0.0, "tilt": 0.0}),
        Condition("slope", {"gain": 0.5, "noise": 0.04, "slip": 0.15, "tilt": 0.12}),
    ]
)


class HiddenDragEnv(gym.Env):
    metadata = {"render_modes": []}
    dt = 0.1

    def __init__(self, max_steps: int = 200):
        self.max_steps = max_steps
        self.state_layout = GROUND_STATE_LAYOUT
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(12,), dtype=np.float32)
        self.action_space = gym.spaces.Box(
            np.array([-1.0, -1.5], dtype=np.float32), np.array([1.0, 1.5], dtype=np.float32)
        )
        self.schedule = SwitchingSchedule(len(CONDITIONS), (30, 60))

    def _info(self):
        return {"state": self.s.copy(), **CONDITIONS.info(self.latent)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = np.zeros(12)
        self.s[5] = self.np_random.uniform(-np.pi, np.pi)
        self.latent = self.schedule.reset(self.np_random)
        self.t = 0
        return self.s.astype(np.float32), self._info()

    def step(self, action):
        v, w = np.clip(action, self.action_space.low, self.action_space.high)
        p = CONDITIONS[self.latent].params
        noise = self.np_random.normal(scale=p["noise"], size=3)
        vx, wz = p["gain"] * v + noise[0], p["gain"] * w + noise[1]
        # tilt from the side slope plus sensor noise on roll, pitch, vz, wx, wy
        self.s[[3, 4, 8, 9, 10]] = self.np_random.normal(scale=0.01, size=5)
        self.s[3] += p["tilt"]
        self.s[4] -= 0.5 * p["tilt"]
        yaw = self.s[5] + wz * self.dt
        self.s[0] += vx * np.cos(yaw) * self.dt
        self.s[1] += vx * np.sin(yaw) * self.dt
        self.s[5] = (yaw + np.pi) % (2 * np.pi) - np.pi
        self.s[6], self.s[7], self.s[11] = vx, p["slip"] + noise[2], wz
        self.t += 1
        self.latent, _ = self.schedule.step()
        truncated = self.t >= self.max_steps
        reward = -float(np.hypot(*self.s[:2]))
        return self.s.astype(np.float32), reward, False, truncated, self._info()
