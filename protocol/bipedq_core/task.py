"""The paper's learning task, as every env (sim2d's, sim3d's, the real robot's) and bipedq's
learners use it: the reward (Eq. 9), the fall reward, lambda, the steps per episode, the
exploration T, and the env's observation and action spaces with the bias limit.

Hand-written (not generated): only Python needs these; the firmware never sees a reward.
"""
from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from bipedq_core import chain
from bipedq_core import profile as P

# Eq. 9 and Eq. 10 both give a fall this reward; DAQ's Q starts at it (a fall).
FALL_REWARD = -10.0

# lambda of Eq. 9 (the paper allows [0, 0.5]). Falling must stay worse than walking on with the
# ZMP at the sole's edge, where sim2d's open-loop gait keeps it (3-6 cm from the centre):
# surviving forever at distance d is worth -lambda*d/(1-gamma) against -10 for a fall, so
# lambda < 10*(1-gamma)/d_max = 10*0.1/6 = 0.17. 0.1 leaves a margin: -6 for the worst walk.
REWARD_LAMBDA = 0.1

# Steps (gait phases) per episode: 300 on flat ground, 100 on slopes (paper Sec. IV-C);
# the seesaw has the slopes' limit. sim2d's registered TimeLimit and the learners' episode
# loop both read it.
EPISODE_STEPS = {"flat": 300, "uphill": 100, "downhill": 100, "seesaw": 100}

# The seesaw course (paper Fig. 10), which every simulator builds and the real robot's env
# judges by: a board of SEESAW_LENGTH_M, the robot's ankles starting SEESAW_START_X_M along it
# from the pivot. Walking SEESAW_FINISH_M from the start brings it to the board's far end: the
# seesaw is crossed and the episode ends there (stepping 2 cm down off the board is not the task).
SEESAW_LENGTH_M = 0.80
SEESAW_START_X_M = -0.30
SEESAW_FINISH_M = SEESAW_LENGTH_M / 2 - SEESAW_START_X_M


def crossing_task(terrain: str) -> bool:
    """True where the task is to cross (the seesaw's board, to its far end), not to walk every
    phase: such an episode ends when it crosses, and a walk still on the board at the phase
    limit has not done the task."""
    return terrain == "seesaw"

# The paper trains 2500 episodes. It gives no T for its exploration rule eps = 1/(1+e^(-E/T));
# ours is 300 over the full 2500 (bipedq.learners.daq.DAQConfig.decay_T has why).
PAPER_EPISODES = 2500
FULL_DECAY_T = 300.0


def decay_T_for(episodes: int) -> float:
    """Exploration T for a run of `episodes`: 300 per 2500, so exploration fades over the same
    share of a shorter run as of the full schedule."""
    return FULL_DECAY_T * episodes / PAPER_EPISODES


# ---- the env's spaces and reward (every env walking the Bioloid's gait uses these) ------------

_HALF_W, _HALF_L = P.FOOT_WIDTH_DMM // 2, P.FOOT_LENGTH_DMM // 2
_CENTRE = P.STATE_GRID_ROWS // 2, P.STATE_GRID_COLS // 2
BIAS_LIMIT_CDEG = 3000.0     # the env's bias_cdeg bound per element (30 deg)


def in_stable_region(state: int) -> bool:
    """Paper Fig. 4b: the cells within stable_region_half_cells of the sole's centre cell."""
    if state == chain.FALLEN:
        return False
    row, col = divmod(state, P.STATE_GRID_COLS)
    h = P.STATE_STABLE_REGION_HALF_CELLS
    return abs(row - _CENTRE[0]) <= h and abs(col - _CENTRE[1]) <= h


def reward_eq9(perception: chain.Perception, phase: int, reward_lambda: float) -> float:
    """Paper Eq. 9: -10 on a fall, 0 in the stable region, else -lambda * |ZMP - ideal| (cm)."""
    return reward_eq9_of(perception.fallen, perception.state, perception.zmp_x_dmm, perception.zmp_y_dmm,
                         phase, reward_lambda)


def reward_eq9_of(fallen: bool, state: int, zmp_x_dmm: int, zmp_y_dmm: int, phase: int,
                  reward_lambda: float) -> float:
    """reward_eq9 from a perception's fields (the C walks record them, not Perceptions)."""
    if fallen:
        return FALL_REWARD
    if in_stable_region(state):
        return 0.0
    x0, y0 = P.GAIT_IDEAL_ZMP_DMM[phase - 1]
    dist_cm = math.hypot(zmp_x_dmm - x0, zmp_y_dmm - y0) / 100.0
    return -reward_lambda * dist_cm


def bioloid_spaces() -> tuple[spaces.Dict, spaces.Dict]:
    """(observation_space, action_space) of every env that walks the Bioloid's gait, fresh
    objects each call: sim2d's BioloidEnv, sim3d's Bioloid3DEnv and bipedq.robot_env.RobotEnv
    all take them from here, so their spaces cannot drift apart. sim2d.env.BioloidEnv's
    docstring says what each field means."""
    observation_space = spaces.Dict({
        "forces_mN": spaces.Box(0, P.BUS_FORCE_SATURATED_MN, (8,), np.int32),
        "zmp_dmm": spaces.Box(np.array([-_HALF_W, -_HALF_L], np.int32),
                              np.array([_HALF_W, _HALF_L], np.int32), (2,), np.int32),
        "state": spaces.Discrete(P.STATE_STATE_COUNT),
        "phase": spaces.Discrete(8),
        "stage": spaces.Discrete(P.SEESAW_STAGE_COUNT),
        "support_foot": spaces.Discrete(2),
    })
    action_space = spaces.Dict({
        "action": spaces.Discrete(len(P.ACTIONS_NAMES)),
        "bias_cdeg": spaces.Box(-BIAS_LIMIT_CDEG, BIAS_LIMIT_CDEG, (len(P.ELEMENTS_NAMES),), np.float32),
    })
    return observation_space, action_space
