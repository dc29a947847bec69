"""Bioloid humanoid (type A) parameters: masses, link lengths and the servo-to-joint map.

Sources (docs/sim2d.md has the full table):
- total mass 1.91 kg and 18 DOF: the paper, Sec. IV-B;
- AX-12A: 54.6 g, 0.29 deg per count (300 deg over 1024), 59 rpm no-load at 12 V,
  1.5 N m stall torque: ROBOTIS e-manual, AX-12A specifications;
- link lengths: ROBOTIS Bioloid Premium humanoid A assembly (F3/F4 brackets between servo
  axes, about 75 mm thigh and shank, 33 mm ankle axis above the sole); the foot plate from
  protocol/robot_profile.toml [foot]. Masses per link follow where the 18 servos sit (each
  3 servos per arm, 6 per leg) plus frames, controller and battery in the torso.

Units: metres, kilograms, seconds, radians. Angles of joints follow pymunk (counter-clockwise
positive, joint angle = child.angle - parent.angle).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from bipedq_core import profile as P

GRAVITY_M_S2 = 9.81
FOOT_LENGTH_M = P.FOOT_LENGTH_DMM / 1e4
FOOT_WIDTH_M = P.FOOT_WIDTH_DMM / 1e4
FOOT_THICKNESS_M = 0.010
ANKLE_HEIGHT_M = 0.033          # ankle axes above the sole
SHANK_M = 0.075                 # knee axis to ankle axis
THIGH_M = 0.075                 # hip pitch axis to knee axis
HIP_HALF_WIDTH_M = 0.037        # hip roll axis off the body's centre line
TORSO_HEIGHT_M = 0.120          # hip axes to the top of the torso (head left out)
TORSO_DEPTH_M = 0.060
TORSO_WIDTH_M = 0.100
TORSO_COM_ABOVE_HIP_M = 0.055
SHOULDER_ABOVE_HIP_M = 0.100
SHOULDER_HALF_WIDTH_M = 0.060
ARM_M = 0.140                   # shoulder axis to the hand, elbow held straight

MASS_TORSO_KG = 0.97            # pelvis servos (4), shoulder pitch servos (2), CM-530, battery
MASS_ARM_KG = 0.15              # shoulder roll + elbow servos, brackets
MASS_THIGH_KG = 0.12            # hip pitch + knee servos
MASS_SHANK_KG = 0.07
MASS_FOOT_KG = 0.13             # ankle pitch + roll servos, sole plate
MASS_LEG_KG = MASS_THIGH_KG + MASS_SHANK_KG  # the lateral plane's one-piece leg
TOTAL_MASS_KG = MASS_TORSO_KG + 2 * (MASS_ARM_KG + MASS_THIGH_KG + MASS_SHANK_KG + MASS_FOOT_KG)

# AX-12A limits (ROBOTIS e-manual).
RAD_PER_COUNT = math.radians(P.SERVOS_POSITION_RANGE_CDEG / 100.0 / P.SERVOS_POSITION_COUNTS)
CENTRE_COUNT = 512
SERVO_MAX_SPEED_RAD_S = 59.0 * 2 * math.pi / 60   # no-load speed
SERVO_STALL_TORQUE_NM = 1.5
# Position loop stiffness: fraction of a joint error left after one second. 1e-4 gives a
# ~110 ms time constant: an AX-12 on its default compliance slope (32) is that soft, and a
# stiffer servo snaps between keyframes hard enough to tip the robot over its sole edges.
SERVO_ERROR_LEFT_PER_S = 1e-4
# The ankle servos (pitch and roll) stand in for the sole's rubber: softer, so a tipping
# moment deflects the leg over a flat sole and moves the pressure centre across it
# continuously instead of rolling the rigid sole onto an edge. None: as stiff as the rest.
ANKLE_SERVO_ERROR_LEFT_PER_S: float | None = None
# Reflected rotor inertia ("armature") of a 254:1 geared servo, added to each driven link:
# rotor ~1e-8 kg m^2 x 254^2. It dominates the light links' own inertia and, as a bonus,
# keeps pymunk's iterative solver converging on the heavy-torso, light-leg chain.
SERVO_ARMATURE_KG_M2 = 5e-4


@dataclass(frozen=True)
class ServoJoint:
    """Where servo `index` (0-based, ID = index + 1) acts: joint angle = sign * (count - 512)
    * RAD_PER_COUNT, between parent and child bodies in `plane` ("sagittal"/"lateral")."""
    index: int
    plane: str
    parent: str
    child: str
    sign: int


# Sign conventions (docs/sim2d.md): sagittal x forward, lateral x to the robot's left, y up.
# Right side: count up = shoulder forward, hip flexion, knee flexion, ankle dorsiflexion;
# the left side mirrors. Roll servos are not mirrored: count up = shoulder swings the hand to
# +x, hip roll tilts the torso to +x relative to the leg, ankle roll tilts the leg to -x.
SERVO_JOINTS: tuple[ServoJoint, ...] = (
    ServoJoint(0, "sagittal", "torso", "arm_r", +1),      # 1 shoulder_pitch_r
    ServoJoint(1, "sagittal", "torso", "arm_l", -1),      # 2 shoulder_pitch_l
    ServoJoint(2, "lateral", "torso", "arm_r", +1),       # 3 shoulder_roll_r
    ServoJoint(3, "lateral", "torso", "arm_l", +1),       # 4 shoulder_roll_l
    ServoJoint(8, "lateral", "torso", "leg_r", -1),       # 9 hip_roll_r
    ServoJoint(9, "lateral", "torso", "leg_l", -1),       # 10 hip_roll_l
    ServoJoint(10, "sagittal", "torso", "thigh_r", +1),   # 11 hip_pitch_r
    ServoJoint(11, "sagittal", "torso", "thigh_l", -1),   # 12 hip_pitch_l
    ServoJoint(12, "sagittal", "thigh_r", "shank_r", -1),  # 13 knee_r
    ServoJoint(13, "sagittal", "thigh_l", "shank_l", +1),  # 14 knee_l
    ServoJoint(14, "sagittal", "foot_r", "shank_r", -1),  # 15 ankle_pitch_r
    ServoJoint(15, "sagittal", "foot_l", "shank_l", +1),  # 16 ankle_pitch_l
    ServoJoint(16, "lateral", "foot_r", "leg_r", +1),     # 17 ankle_roll_r
    ServoJoint(17, "lateral", "foot_l", "leg_l", +1),     # 18 ankle_roll_l
)
# Elbows (5, 6) and hip yaws (7, 8) move no ZMP in either plane: their present position
# follows the goal at the AX-12's speed without a body behind it.
UNMODELLED_SERVOS = (4, 5, 6, 7)


def joint_angle_rad(joint: ServoJoint, count: float) -> float:
    return joint.sign * (count - CENTRE_COUNT) * RAD_PER_COUNT


def count_of_angle(joint: ServoJoint, angle_rad: float) -> int:
    return int(round(CENTRE_COUNT + joint.sign * angle_rad / RAD_PER_COUNT))


def servo_error_left_per_s(joint: ServoJoint) -> float:
    """Position-error share left after 1 s for this servo (pymunk error_bias)."""
    if "foot" in (joint.parent[:4], joint.child[:4]) and ANKLE_SERVO_ERROR_LEFT_PER_S is not None:
        return ANKLE_SERVO_ERROR_LEFT_PER_S
    return SERVO_ERROR_LEFT_PER_S
