"""A tiny stand-in for sim2d.BioloidEnv with the same API, for the learners' unit tests only.

The ZMP is a point on the 9x9 grid (in cells). Each gait phase pushes it by a fixed drift that
depends on the phase (and, on "seesaw", on the stage); the paradigm action moves it half a cell
(short) or one cell (long) in its direction, and the bias moves it a little more (hip -> x,
leg_r -> y, 1 cell per 400 cdeg). Off the grid is a fall. Reward as Eq. 9 with 1 cell = 1 cm.
"""
from __future__ import annotations

import math

import numpy as np

from bipedq_core import task

DRIFT_CELLS = [(0.0, 0.0), (0.8, 0.3), (0.7, -0.4), (-0.2, 0.2), (-0.8, 0.35), (-0.65, -0.3), (0.2, -0.2)]
STAGE_DRIFT = [(0.0, 0.9), (0.0, 0.0), (0.0, -0.9)]


class ToyEnv:
    def __init__(self, terrain="flat", reward_lambda=task.REWARD_LAMBDA):
        self.terrain = terrain
        self.reward_lambda = reward_lambda
        self.np_random = np.random.default_rng(0)

    def reset(self, seed=None):
        self.np_random = np.random.default_rng(seed)
        self.x, self.y = 0.0, 0.0
        self.phase, self.steps, self.distance = 1, 0, 0.0
        return self._obs(), {}

    def _stage(self):
        return 0 if self.steps < 10 else (1 if self.steps < 20 else 2) if self.terrain == "seesaw" else 1

    def _state(self):
        if abs(self.x) > 4.5 or abs(self.y) > 4.5:
            return 81
        return int(self.y + 4.5) * 9 + int(self.x + 4.5)

    def _obs(self):
        return {"state": self._state(), "phase": self.phase, "stage": self._stage(),
                "zmp_dmm": np.array([self.x * 73, self.y * 111]), "forces_mN": np.zeros(8),
                "support_foot": 0}

    def step(self, action):
        a = int(action["action"])
        bias = np.asarray(action["bias_cdeg"], dtype=float)
        angle = (a // 2) * math.pi / 4
        length = 0.5 if a % 2 == 0 else 1.0
        dx, dy = DRIFT_CELLS[self.phase - 1]
        if self.terrain == "seesaw":
            sx, sy = STAGE_DRIFT[self._stage()]
            dx, dy = dx + sx, dy + sy
        self.x += dx + length * math.cos(angle) + bias[0] / 400 + 0.05 * self.np_random.standard_normal()
        self.y += dy + length * math.sin(angle) + bias[1] / 400 + 0.05 * self.np_random.standard_normal()
        self.steps += 1
        self.phase = 2 if self.phase == 7 else self.phase + 1
        fallen = self._state() == 81
        if not fallen:
            self.distance += 0.01
        if fallen:
            reward = task.FALL_REWARD
        elif max(abs(self.x), abs(self.y)) <= 1.5:
            reward = 0.0
        else:
            reward = -self.reward_lambda * math.hypot(self.x, self.y)
        info = {"distance_m": self.distance, "fallen": fallen, "cycles": self.steps * 10, "board_stage": self._stage()}
        return self._obs(), reward, fallen, False, info


def toy_factory(terrain, reward_lambda):
    return ToyEnv(terrain, reward_lambda)
