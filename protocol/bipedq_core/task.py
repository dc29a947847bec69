"""The paper's learning task, as sim2d's env and bipedq's learners both use it.

Hand-written (not generated): only Python needs these; the firmware never sees a reward.
"""
from __future__ import annotations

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
