"""The walking keyframes of Fig. 2 from a few step parameters, by leg inverse kinematics.

`python -m sim2d.gait` prints the [gait] keyframes / stand_pose / safe_pose lines of
protocol/robot_profile.toml for the default (tuned) parameters. Each phase fixes where the
ankles are relative to the hip (torso upright, soles flat) and how far the body leans
sideways over the support foot (hip roll and ankle roll together, the 'hip' element):

  1 both  lean right, feet together         4 both  left foot down ahead, lean left
  2 right lift the left foot under the hip  5 left  lift the right foot under the hip
  3 right swing it forward, body over right 6 left  swing it forward, body over left
                                            7 both  right foot down ahead, lean right
"""
from __future__ import annotations

import argparse
import dataclasses
import math
from dataclasses import dataclass

from bipedq_core import chain
from bipedq_core import profile as P

from . import body as B


@dataclass(frozen=True)
class GaitParams:
    hip_height_m: float = 0.138      # ankle axis below the hip axis, standing (knees bent)
    step_m: float = 0.040            # ankle-to-ankle distance of a step
    lift_m: float = 0.015            # swing foot lift
    lean_deg: float = 2.5            # sideways lean over the support foot
    start_lean_deg: float = 2.5      # lean of phase 1 (weight onto the right foot)
    double_lean_deg: float | None = None  # lean of the double-support phases 4 and 7
                                          # (toward the next support foot; None = lean_deg)


def _ints(row) -> tuple[int, ...]:
    return tuple(int(v) for v in row)


def _check_frames(keyframes, phase_cycles, what: str) -> None:
    n, servos = len(P.GAIT_PHASE_CYCLES), P.ROBOT_SERVO_COUNT
    if len(keyframes) != n or any(len(f) != servos for f in keyframes):
        raise ValueError(f"{what}keyframes needs {n} frames of {servos} counts")
    if len(phase_cycles) != n or min(phase_cycles) < 1:
        raise ValueError(f"{what}phase_cycles needs {n} positive counts, got {phase_cycles}")


@dataclass(frozen=True)
class StartCycle:
    """One gait cycle of a gentler start (GaitTable.start): its own 7 keyframes and control
    cycles of phases 1..7, None = the gait's. Start cycle 0 is phase 1 and the first run of
    phases 2..7, start cycle k the k-th repeat of 2..7 (a later cycle's frame 1 is unused)."""
    keyframes: tuple[tuple[int, ...], ...] | None = None
    phase_cycles: tuple[int, ...] | None = None

    def __post_init__(self):
        if self.keyframes is not None:
            object.__setattr__(self, "keyframes", tuple(_ints(f) for f in self.keyframes))
        if self.phase_cycles is not None:
            object.__setattr__(self, "phase_cycles", _ints(self.phase_cycles))
        _check_frames(self.keyframes or P.GAIT_KEYFRAMES, self.phase_cycles or P.GAIT_PHASE_CYCLES,
                      "a start cycle's ")


@dataclass(frozen=True)
class GaitTable:
    """The gait BioloidEnv walks (its `gait=`): the 7 phase keyframes and the stand pose (18
    goal counts each), the control cycles of phases 1..7 and the 16 paradigm actions' element
    deltas (cdeg, 7 each). `GaitTable.profile()` is the robot profile's [gait] and [actions];
    `keyframes(GaitParams(...))` gives trial frames and stand pose to put in one.

    A gentler start, for sim2d experiments only (the firmware's gait has none): `start`, the
    first gait cycles' own keyframes and phase cycles (StartCycle, one per cycle, then the
    gait's), and `extra_settle_cycles`, stand-pose control cycles before the profile's
    settle_cycles. The defaults (none, 0) are the firmware's gait."""
    keyframes: tuple[tuple[int, ...], ...]
    stand_pose: tuple[int, ...]
    phase_cycles: tuple[int, ...]
    action_delta_cdeg: tuple[tuple[int, ...], ...]
    start: tuple[StartCycle, ...] = ()
    extra_settle_cycles: int = 0

    def __post_init__(self):
        # frozen, so normalised here once: keyframes() gives lists, the profile tuples
        object.__setattr__(self, "keyframes", tuple(_ints(f) for f in self.keyframes))
        object.__setattr__(self, "stand_pose", _ints(self.stand_pose))
        object.__setattr__(self, "phase_cycles", _ints(self.phase_cycles))
        object.__setattr__(self, "action_delta_cdeg", tuple(_ints(r) for r in self.action_delta_cdeg))
        object.__setattr__(self, "start", tuple(self.start))
        servos = P.ROBOT_SERVO_COUNT
        _check_frames(self.keyframes, self.phase_cycles, "")
        if len(self.stand_pose) != servos:
            raise ValueError(f"stand_pose needs {servos} counts, got {len(self.stand_pose)}")
        if not all(isinstance(c, StartCycle) for c in self.start):
            raise ValueError("start needs sim2d.gait.StartCycle entries")
        if int(self.extra_settle_cycles) != self.extra_settle_cycles or self.extra_settle_cycles < 0:
            raise ValueError(f"extra_settle_cycles must be a count >= 0, got {self.extra_settle_cycles}")
        actions, elements = len(P.ACTIONS_NAMES), len(P.ELEMENTS_NAMES)
        if len(self.action_delta_cdeg) != actions or any(len(r) != elements for r in self.action_delta_cdeg):
            raise ValueError(f"action_delta_cdeg needs {actions} rows of {elements} deltas")

    @classmethod
    def profile(cls) -> "GaitTable":
        return cls(P.GAIT_KEYFRAMES, P.GAIT_STAND_POSE, P.GAIT_PHASE_CYCLES, P.ACTIONS_DELTA_CDEG)

    def replace(self, **changes) -> "GaitTable":
        return dataclasses.replace(self, **changes)

    def cycle(self, step: int) -> tuple[tuple[tuple[int, ...], ...], tuple[int, ...], int | None]:
        """(keyframes, phase cycles, start cycle index or None) of the env step `step` (0 =
        phase 1, 1..6 = phases 2..7 of the first cycle, 7..12 the second, ...)."""
        k = max(step - 1, 0) // 6
        if k >= len(self.start):
            return self.keyframes, self.phase_cycles, None
        c = self.start[k]
        return c.keyframes or self.keyframes, c.phase_cycles or self.phase_cycles, k

    def goals(self, step: int, phase: int, action: int, bias_cdeg=None) -> list[int]:
        """The 18 servo goals BioloidEnv sends for env step `step` (as cycle's), gait phase
        `phase` and paradigm `action` with `bias_cdeg` (7 ints, cdeg; default none) on its element
        angles: bipedq_core.chain.goal_positions of the phase's keyframe and the action's angles.
        For a measurement that runs the model's control cycles itself (sim2d.model.control_cycle)
        under a rule of its own."""
        bias = bias_cdeg if bias_cdeg is not None else (0,) * len(P.ELEMENTS_NAMES)
        theta = [d + b for d, b in zip(self.action_delta_cdeg[action], bias)]
        return chain.goal_positions(self.cycle(step)[0][phase - 1], theta)


def leg_ik(dx_m: float, dz_m: float) -> tuple[float, float, float]:
    """Ankle at (dx forward, dz up) from the hip, torso upright, sole flat ->
    (hip flexion, knee flexion, ankle dorsiflexion) in radians, right-leg sense."""
    l1, l2 = B.THIGH_M, B.SHANK_M
    d2 = dx_m * dx_m + dz_m * dz_m
    c = (d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if c > 1.0:
        raise ValueError(f"ankle out of reach: ({dx_m:.3f}, {dz_m:.3f}) m")
    knee = math.acos(max(-1.0, c))
    psi = math.atan2(dx_m, -dz_m)
    shank = psi - math.atan2(l1 * math.sin(knee), l2 + l1 * math.cos(knee))
    thigh = shank + knee
    return thigh, knee, -shank


def _counts(rad: float) -> int:
    return int(round(rad / B.RAD_PER_COUNT))


def pose(right_ankle, left_ankle, lean_rad: float) -> list[int]:
    """18 goal counts: ankles (dx, dz) from the hip; lean > 0 puts the weight on the left."""
    c = [B.CENTRE_COUNT] * 18
    for side, (dx, dz) in ((0, right_ankle), (1, left_ankle)):
        hip, knee, ankle = leg_ik(dx, dz)
        mirror = 1 if side == 0 else -1
        c[10 + side] = B.CENTRE_COUNT + mirror * _counts(hip)
        c[12 + side] = B.CENTRE_COUNT + mirror * _counts(knee)
        c[14 + side] = B.CENTRE_COUNT + mirror * _counts(ankle)
    n = _counts(lean_rad)
    for side in (0, 1):   # hip element of Fig. 5: hip roll +n, ankle roll -n moves ZMP to +x
        c[8 + side] = B.CENTRE_COUNT + n
        c[16 + side] = B.CENTRE_COUNT - n
    return c


def keyframes(p: GaitParams = GaitParams()) -> tuple[list[list[int]], list[int]]:
    h, s, lift = p.hip_height_m, p.step_m / 2, p.lift_m
    lean, lean0 = math.radians(p.lean_deg), math.radians(p.start_lean_deg)
    lean2 = lean if p.double_lean_deg is None else math.radians(p.double_lean_deg)
    down, up = -h, -h + lift
    frames = [
        pose((0, down), (0, down), -lean0),       # 1
        pose((0, down), (0, up), -lean),          # 2
        pose((-s, down), (s, up), -lean),         # 3
        pose((-s, down), (s, down), +lean2),      # 4
        pose((0, up), (0, down), +lean),          # 5
        pose((s, up), (-s, down), +lean),         # 6
        pose((s, down), (-s, down), -lean2),      # 7
    ]
    stand = pose((0, down), (0, down), 0.0)
    return frames, stand


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f, v in GaitParams().__dict__.items():
        ap.add_argument("--" + f.replace("_", "-"), type=float, default=v)  # None: unset
    args = ap.parse_args(argv)
    frames, stand = keyframes(GaitParams(**{k: getattr(args, k) for k in GaitParams().__dict__}))
    fmt = lambda row: "[" + ", ".join(f"{v:3d}" for v in row) + "]"  # noqa: E731
    print("keyframes = [")
    for row in frames:
        print(f"  {fmt(row)},")
    print("]")
    print(f"stand_pose = {fmt(stand)}")
    print(f"safe_pose  = {fmt(stand)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
