"""Training priors: the open-loop gait a learner over a robot family starts from, chosen on the
family's selection robots (never its held-out ones), and the settings a family run trains
with (docs/learners.md, "Learning over a robot family").

- best_family_blend(): the paradigm action that, held constant, walks best on them
  (bipedq.robustness.best_family_constant, also the rival every table is judged beside), with
  a bias toward another (a gait between two actions);
- family_settings(): alpha, the prior and its margin for `bipedq report --robots FAMILY`.

Judging a table (bipedq.robustness) is apart: it walks the held-out robots.
"""
from __future__ import annotations

import functools

import numpy as np

from bipedq.evaluate import constant_policy
from bipedq.learners import common
from bipedq import envs
from bipedq.learners.caq import CAQConfig
from bipedq.robustness import best_family_constant, family_constant_scores, walk_robots
from bipedq_core import profile as P

BLEND_SHARES = (0.25, 0.5, 0.75)    # how far toward another action a blend goes
BLEND_TOWARD = 3                     # toward each of the next best actions held constant
# Selection robots a blend is judged on. On 50, flat ground's pick walks 189 of 200 held-out
# robots; on 200, 197 (docs/experiments/bias-prior-blend.md).
BLEND_ROBOTS = 200


def blend_bias(action: int, toward: int, share: float) -> tuple[int, ...]:
    """The bias (cdeg, whole) that moves `action`'s element angles `share` of the way toward
    `toward`'s."""
    step = np.subtract(P.ACTIONS_DELTA_CDEG[toward], P.ACTIONS_DELTA_CDEG[action])
    return tuple(int(round(v)) for v in share * step)


@functools.lru_cache(maxsize=16)
def best_family_blend(terrain: str, family, max_steps: int, count: int = BLEND_ROBOTS,
                      sim: str = "sim2d") -> tuple[int, tuple[int, ...]]:
    """(action, bias_cdeg): the family's constant gait (best_family_constant), with the bias that
    moves its element angles a share (BLEND_SHARES) of the way toward one of the BLEND_TOWARD
    next best actions', if one such blend held constant walks better on `count` selection
    robots (full walks, then mean distance; no bias on a tie). The bias is what a CAQ bias mean
    holds (Eq. 4 with B = Bm): an open-loop gait between two paradigm actions, which no
    paradigm action is (docs/experiments/which-robots-the-tables-lose.md)."""
    best = best_family_constant(terrain, family, max_steps, sim=sim)
    scores = family_constant_scores(terrain, family, max_steps, count, sim)
    others = sorted((a for a in range(len(scores)) if a != best), key=lambda a: (*scores[a], -a), reverse=True)
    env = envs.make_env(terrain, sim=sim)
    robots = family.selection(count)
    chosen, chosen_score = (0,) * common.ELEMENTS, scores[best]
    for toward in others[:BLEND_TOWARD]:
        for share in BLEND_SHARES:
            bias = blend_bias(best, toward, share)
            if max(abs(b) for b in bias) > CAQConfig.bm_limit_cdeg:
                continue            # more than a CAQ bias may hold
            w = walk_robots(constant_policy(best, bias), "", terrain, robots, max_steps, env)
            score = (w.full, float(np.mean(w.distance_m)))
            if score > chosen_score:
                chosen, chosen_score = bias, score
    return best, chosen


# How a learner trains over a family (docs/learners.md, "Learning over a robot family"): alpha
# 0.1 instead of Table 1's 0.9, Q starting from the family's best constant gait, and that gait
# kept where no other action beats it by FAMILY_PRIOR_MARGIN (DAQConfig.prior_margin; 0.3 from
# scripts/training_decay.py: 0.1 does nothing).
FAMILY_ALPHA = 0.1
FAMILY_PRIOR_MARGIN = 0.3


def family_settings(algo: str, terrain: str, family) -> dict:
    """Learner parameters for training `algo` on `terrain` over `family`: alpha FAMILY_ALPHA and,
    for DAQ and CAQ, the gait prior best_family_constant() picks on the selection robots. For
    the bioloid family these are configs/*_family.toml's values."""
    hyper = {"alpha": FAMILY_ALPHA}
    if algo in ("daq", "caq"):
        family = envs.load_robot_family(family)
        hyper["prior_action"] = best_family_constant(terrain, family, envs.EPISODE_STEPS[terrain])
        hyper["prior_margin"] = FAMILY_PRIOR_MARGIN
    return hyper
