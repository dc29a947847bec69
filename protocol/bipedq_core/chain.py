"""The control chain in integer arithmetic, exactly as the firmware computes it.

forces (mN) --Eq. 2--> ZMP (0.1 mm) --9x9 grid--> state --argmax Q--> action
--Eq. 3 + bias mean--> 7 elements (cdeg) --element gains + keyframe--> 18 goal positions.

The firmware (firmware/core/) implements the same functions in C; the shared vectors in
protocol/vectors/ pin both. Integer division here truncates toward zero, as C does.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from bipedq_core import profile as P

RIGHT, LEFT = 0, 1
FALLEN = P.STATE_FALLEN_STATE
NO_ACTION = P.ACTIONS_NO_ACTION


def div_trunc(n: int, d: int) -> int:
    """C99 integer division (truncates toward zero)."""
    q = abs(n) // abs(d)
    return q if (n >= 0) == (d > 0) else -q


def div_round(n: int, d: int) -> int:
    """Round half away from zero, d > 0: the firmware's bq_div_round."""
    q = (2 * abs(n) + d) // (2 * d)
    return q if n >= 0 else -q


def zmp_dmm(f1: int, f2: int, f3: int, f4: int,
            width_dmm: int = P.FOOT_WIDTH_DMM, length_dmm: int = P.FOOT_LENGTH_DMM):
    """Paper Eq. 2 in 0.1 mm; None when the foot carries less than the support threshold."""
    total = f1 + f2 + f3 + f4
    if total < P.STATE_MIN_SUPPORT_LOAD_MN:
        return None  # an unloaded foot has no ZMP: never divide by it
    x = div_trunc(width_dmm * ((f2 + f4) - (f1 + f3)), 2 * total)
    y = div_trunc(length_dmm * ((f1 + f2) - (f3 + f4)), 2 * total)
    return x, y


def grid_state(x_dmm: int, y_dmm: int) -> int:
    """ZMP -> cell of the 9x9 grid over the sole (row * cols + col), FALLEN off the sole."""
    half_w, half_l = P.FOOT_WIDTH_DMM // 2, P.FOOT_LENGTH_DMM // 2
    if not (-half_w <= x_dmm <= half_w and -half_l <= y_dmm <= half_l):
        return FALLEN
    col = min((x_dmm + half_w) * P.STATE_GRID_COLS // P.FOOT_WIDTH_DMM, P.STATE_GRID_COLS - 1)
    row = min((y_dmm + half_l) * P.STATE_GRID_ROWS // P.FOOT_LENGTH_DMM, P.STATE_GRID_ROWS - 1)
    return row * P.STATE_GRID_COLS + col


def support_foot(forces_mN: Sequence[int]) -> int:
    """The foot carrying more load (ties: right). forces = right f1..f4, left f1..f4."""
    return LEFT if sum(forces_mN[4:8]) > sum(forces_mN[0:4]) else RIGHT


@dataclass(frozen=True)
class Perception:
    support_foot: int
    state: int
    zmp_x_dmm: int
    zmp_y_dmm: int
    fallen: bool


def perceive(forces_mN: Sequence[int], pitch_cdeg: Sequence[int], roll_cdeg: Sequence[int]) -> Perception:
    """One cycle's perception: support foot, ZMP under it, state; FALLEN when that foot is
    unloaded or its sole tilts past the limit. pitch/roll are (right, left)."""
    foot = support_foot(forces_mN)
    f = forces_mN[4 * foot: 4 * foot + 4]
    zmp = zmp_dmm(*f)
    tilted = max(abs(pitch_cdeg[foot]), abs(roll_cdeg[foot])) > P.STATE_FALL_TILT_CDEG
    if zmp is None or tilted:
        x, y = zmp if zmp else (0, 0)
        return Perception(foot, FALLEN, x, y, True)
    state = grid_state(*zmp)
    return Perception(foot, state, zmp[0], zmp[1], state == FALLEN)


def seesaw_stage(pitch_cdeg: int) -> int:
    """KTL state from the support sole's pitch: 0 rising (toe up), 1 level, 2 falling."""
    if pitch_cdeg > P.SEESAW_LEVEL_BAND_CDEG:
        return 0
    if pitch_cdeg < -P.SEESAW_LEVEL_BAND_CDEG:
        return 2
    return 1


def greedy_action(q_row: Sequence[int]) -> int:
    """argmax over one Q row; ties go to the lowest action index (as the firmware)."""
    best = 0
    for a in range(1, len(q_row)):
        if q_row[a] > q_row[best]:
            best = a
    return best


def element_angles_cdeg(action: int, bias_mean_cdeg: Sequence[int]) -> list[int]:
    """Eq. 3 and Eq. 4 with B = Bm: theta_k = delta_theta_k + Bm[k], per element (cdeg)."""
    return [d + b for d, b in zip(P.ACTIONS_DELTA_CDEG[action], bias_mean_cdeg)]


# Per servo: its index, its non-zero element gains as (element, gain) pairs (most servos follow
# one element or none), and its count limits. goal_positions runs on every gait phase of every
# simulated walk, so it reads this rather than the 18 x 7 gain matrix.
_SERVO_PLAN = tuple((j, tuple((e, g) for e, g in enumerate(gains) if g), low, high)
                    for j, (gains, low, high) in enumerate(zip(P.SERVOS_ELEMENT_GAIN, P.SERVOS_MIN_COUNT,
                                                               P.SERVOS_MAX_COUNT)))


def goal_positions(pose: Sequence[int], theta_cdeg: Sequence[int]) -> list[int]:
    """Keyframe (or pose) plus the element angles mapped to 18 servos, clamped to limits."""
    goals = []
    counts_per_range, range_cdeg = P.SERVOS_POSITION_COUNTS, P.SERVOS_POSITION_RANGE_CDEG
    for j, gains, low, high in _SERVO_PLAN:
        counts = pose[j]
        if gains:
            offset_cdeg = 0
            for e, g in gains:
                offset_cdeg += g * theta_cdeg[e]
            counts += div_round(offset_cdeg * counts_per_range, range_cdeg)
        goals.append(low if counts < low else (high if counts > high else counts))
    return goals


class GaitClock:
    """Phase sequencing of Fig. 2: settle in the stand pose, phase 1 once, then 2..7 looping.

    phase == 0 while settling. tick() is called once per control cycle, after the cycle's
    goal positions were sent, exactly where the firmware advances its gait. phase_cycles: the
    control cycles of phases 1..7 (default the profile's [gait] phase_cycles)."""

    def __init__(self, phase_cycles: Sequence[int] | None = None) -> None:
        self.phase = 0
        self.cycle_in_phase = 0
        self.phase_cycles = tuple(P.GAIT_PHASE_CYCLES if phase_cycles is None else phase_cycles)

    @property
    def phase_start(self) -> bool:
        return self.phase > 0 and self.cycle_in_phase == 0

    def tick(self) -> None:
        self.cycle_in_phase += 1
        length = P.GAIT_SETTLE_CYCLES if self.phase == 0 else self.phase_cycles[self.phase - 1]
        if self.cycle_in_phase >= length:
            self.cycle_in_phase = 0
            self.phase = 2 if self.phase == 7 else self.phase + 1
