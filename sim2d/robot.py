"""The robot as data: RobotParams, everything about one physical Bioloid that sim2d models.

`RobotParams()` is the nominal robot: link masses and lengths from body.py (the robot profile's
foot, ROBOTIS's assembly and AX-12A figures, docs/sim2d.md "Parameters and sources"), ideal
servos, sensors and floor. A real robot differs from it in every field; robot families
(sim2d.family, configs/robots/*.toml) draw such robots. BipedModel and BioloidEnv take a
RobotParams; nothing in sim2d reads a module constant that a robot could differ in.

Units are in the names: m, kg, N m, rad/s, counts (AX-12: 0.29 deg), mN.
"""
from __future__ import annotations

import dataclasses
import functools
import zlib
from dataclasses import dataclass, field

from bipedq_core import profile as P

from . import body as B


@dataclass(frozen=True)
class Link:
    """One rigid link: mass, length between its joint axes, centre of mass from its proximal
    joint along the link (for the torso: above the hip axes)."""
    mass_kg: float
    length_m: float
    com_m: float


@dataclass(frozen=True)
class Servo:
    """One AX-12A as it drives its joint.

    error_left_per_s: the position loop's stiffness, as the share of a joint error left after
        one second (1e-4: a ~110 ms time constant, an AX-12 on its default compliance slope 32;
        larger = softer, as a wider slope or margin);
    stall_torque_nm / no_load_speed_rad_s: the torque and correction speed limits (ROBOTIS
        e-manual, AX-12A at 12 V: 1.5 N m, 59 rpm);
    backlash_counts: free play of the gear train, the width of the dead band around the goal
        in which the servo pushes nothing (0: none);
    offset_counts: calibration error: the horn sits this many counts off, so goal g turns the
        joint to g + offset and the servo reports the joint's angle minus it;
    damping_nm_s_rad: viscous torque per joint speed from the motor's back-EMF and gear
        friction (0: none; the nominal model leaves dissipation to RobotParams.velocity_kept_per_s).
    """
    error_left_per_s: float = B.SERVO_ERROR_LEFT_PER_S
    stall_torque_nm: float = B.SERVO_STALL_TORQUE_NM
    no_load_speed_rad_s: float = B.SERVO_MAX_SPEED_RAD_S
    backlash_counts: float = 0.0
    offset_counts: float = 0.0
    damping_nm_s_rad: float = 0.0


@dataclass(frozen=True)
class Sole:
    """The rubber sole: friction against a floor of friction 1, the rocker shape (how far the
    toe/heel and the side edges stand above the sole's middle: the loaded rubber's rounded
    pressure profile; 0 = flat), and its compliance, modelled as the ankle servos' softness
    (error left per second, None: as stiff as the other servos)."""
    friction: float = 1.0
    toe_heel_rise_m: float = 0.004
    edge_rise_m: float = 0.004
    ankle_error_left_per_s: float | None = None


@dataclass(frozen=True)
class ForceSensor:
    """One corner load cell of a foot board: reading = gain * (force + noise) + offset, in mN,
    then rounded to the board's quantum."""
    gain: float = 1.0
    offset_mN: float = 0.0
    noise_mN: float = 0.0


@dataclass(frozen=True)
class Floor:
    """What the robot stands on: friction (multiplies the sole's: 1 = the nominal floor, as
    sim2d's ground has been), a tilt added to the terrain's slope (+ = uphill), and
    unevenness: ground points every bump_spacing_m at heights drawn within +/- unevenness_m/2."""
    friction: float = 1.0
    tilt_deg: float = 0.0
    unevenness_m: float = 0.0
    bump_spacing_m: float = 0.05
    bumps_seed: int = 0


def _servos(**kw) -> tuple[Servo, ...]:
    return tuple(Servo(**kw) for _ in range(P.ROBOT_SERVO_COUNT))


@dataclass(frozen=True)
class RobotParams:
    """One Bioloid: links, 18 servos (ID order), sole, 8 force sensors (right f1..f4, left
    f1..f4), floor, and the space damping that stands in for dissipation the rigid model lacks
    (share of every body's velocity kept after one second; 1.0 = none; docs/sim2d.md)."""
    torso: Link = Link(B.MASS_TORSO_KG, B.TORSO_HEIGHT_M, B.TORSO_COM_ABOVE_HIP_M)
    arm: Link = Link(B.MASS_ARM_KG, B.ARM_M, B.ARM_M / 2)
    thigh: Link = Link(B.MASS_THIGH_KG, B.THIGH_M, B.THIGH_M / 2)
    shank: Link = Link(B.MASS_SHANK_KG, B.SHANK_M, B.SHANK_M / 2)
    foot: Link = Link(B.MASS_FOOT_KG, B.ANKLE_HEIGHT_M, B.ANKLE_HEIGHT_M - B.FOOT_THICKNESS_M)
    # a moved or added battery: the torso's centre of mass off its axis (+ forward, + left)
    torso_com_forward_m: float = 0.0
    torso_com_left_m: float = 0.0
    servos: tuple[Servo, ...] = field(default_factory=_servos)
    sole: Sole = Sole()
    sensors: tuple[ForceSensor, ...] = field(default_factory=lambda: tuple(ForceSensor() for _ in range(8)))
    force_quantum_mN: int = 1
    floor: Floor = Floor()
    velocity_kept_per_s: float = 0.3

    def __post_init__(self):
        problems = list(self.problems())
        if problems:
            raise ValueError("RobotParams: " + "; ".join(problems))

    def problems(self):
        """Each field that no physical robot can have, as 'name: why'."""
        for name in ("torso", "arm", "thigh", "shank", "foot"):
            link = getattr(self, name)
            if not link.mass_kg > 0:
                yield f"{name}.mass_kg must be > 0, not {link.mass_kg}"
            if not link.length_m > 0:
                yield f"{name}.length_m must be > 0, not {link.length_m}"
        if len(self.servos) != P.ROBOT_SERVO_COUNT:
            yield f"servos: {P.ROBOT_SERVO_COUNT} needed, got {len(self.servos)}"
        for i, s in enumerate(self.servos):
            if not 0 < s.error_left_per_s < 1:
                yield f"servos[{i}].error_left_per_s must be within (0, 1), not {s.error_left_per_s}"
            if not s.stall_torque_nm > 0 or not s.no_load_speed_rad_s > 0:
                yield f"servos[{i}]: stall torque and no-load speed must be > 0"
            if s.backlash_counts < 0 or s.damping_nm_s_rad < 0:
                yield f"servos[{i}]: backlash and damping must be >= 0"
        if self.sole.friction < 0 or self.floor.friction < 0:
            yield "sole.friction and floor.friction must be >= 0"
        if self.sole.toe_heel_rise_m < 0 or self.sole.edge_rise_m < 0:
            yield "sole rises must be >= 0"
        if len(self.sensors) != 8:
            yield f"sensors: 8 needed, got {len(self.sensors)}"
        for i, s in enumerate(self.sensors):
            if not s.gain > 0 or s.noise_mN < 0:
                yield f"sensors[{i}]: gain must be > 0 and noise >= 0"
        if self.force_quantum_mN < 1:
            yield f"force_quantum_mN must be >= 1, not {self.force_quantum_mN}"
        if not 0 < self.velocity_kept_per_s <= 1:
            yield f"velocity_kept_per_s must be within (0, 1], not {self.velocity_kept_per_s}"
        if self.floor.unevenness_m < 0 or not self.floor.bump_spacing_m > 0:
            yield "floor.unevenness_m must be >= 0 and bump_spacing_m > 0"
        if abs(self.floor.tilt_deg) > 5:
            yield f"floor.tilt_deg must be within +/-5, not {self.floor.tilt_deg}"

    @functools.cached_property
    def digest(self) -> str:
        """8 hex digits of the parameters (crc32 of the repr), worked out once per robot: a
        family run labels each robot it walks (sim2d.env.robot_label), the same robots again
        and again."""
        return f"{zlib.crc32(repr(self).encode()):08x}"

    @property
    def total_mass_kg(self) -> float:
        return self.torso.mass_kg + 2 * (self.arm.mass_kg + self.thigh.mass_kg
                                         + self.shank.mass_kg + self.foot.mass_kg)

    def replace(self, path: str, value) -> "RobotParams":
        """A copy with one field changed, by dotted path: 'torso.mass_kg', 'sole.friction',
        'velocity_kept_per_s'; 'servos.X' / 'sensors.X' set X on all 18 servos / 8 sensors
        (value: one number, or one per servo / sensor)."""
        return self.replaced([(path, value)])

    def replaced(self, changes) -> "RobotParams":
        """replace() of each (path, value) of `changes` in turn, built and checked once (a
        family draw changes some 20 paths): the same robot as the calls one after another."""
        fields = {f.name for f in dataclasses.fields(self)}
        heads: dict[str, list] = {}
        for path, value in changes:
            head, _, rest = path.partition(".")
            if head not in fields:
                raise KeyError(f"RobotParams has no field {head!r}")
            heads.setdefault(head, []).append((rest, value))
        out = {}
        for head, leaf_changes in heads.items():
            current, leaves = getattr(self, head), {}
            for rest, value in leaf_changes:
                if rest:
                    leaves[rest] = value
                else:                       # the whole field: earlier leaf changes are gone
                    current, leaves = value, {}
            if leaves and isinstance(current, tuple):
                items = [{} for _ in current]
                for rest, value in leaves.items():
                    values = value if isinstance(value, (list, tuple)) else [value] * len(current)
                    if len(values) != len(current):
                        raise ValueError(f"{head}.{rest}: {len(current)} values needed, got {len(values)}")
                    for kw, v in zip(items, values):
                        kw[rest] = v
                current = tuple(_set_all(item, kw) for item, kw in zip(current, items))
            elif leaves:
                current = _set_all(current, leaves)
            out[head] = current
        return dataclasses.replace(self, **out)

    def get(self, path: str):
        """The value at a dotted path (a tuple of values for 'servos.X' / 'sensors.X')."""
        head, _, rest = path.partition(".")
        current = getattr(self, head)
        if not rest:
            return current
        if isinstance(current, tuple):
            return tuple(getattr(item, rest) for item in current)
        return getattr(current, rest)

    def differences(self, other: "RobotParams | None" = None) -> dict:
        """{dotted path: value} of every leaf that differs from `other` (default nominal)."""
        other = other or NOMINAL
        out = {}
        for f in dataclasses.fields(self):
            a, b = getattr(self, f.name), getattr(other, f.name)
            if a == b:
                continue
            if dataclasses.is_dataclass(a):
                for g in dataclasses.fields(a):
                    if getattr(a, g.name) != getattr(b, g.name):
                        out[f"{f.name}.{g.name}"] = getattr(a, g.name)
            elif isinstance(a, tuple):
                for g in dataclasses.fields(a[0]):
                    va, vb = [getattr(x, g.name) for x in a], [getattr(x, g.name) for x in b]
                    if va != vb:
                        out[f"{f.name}.{g.name}"] = va
            else:
                out[f.name] = a
        return out


def _set_all(item, changes: dict):
    unknown = set(changes) - {f.name for f in dataclasses.fields(item)}
    if unknown:
        raise KeyError(f"{type(item).__name__} has no field {sorted(unknown)[0]!r}")
    return dataclasses.replace(item, **changes)


NOMINAL = RobotParams()


def servo_error_left_per_s(robot: RobotParams, joint: B.ServoJoint) -> float:
    """Position-error share left after 1 s for this servo (pymunk error_bias): the sole's
    compliance for the ankle servos when it is set, else the servo's own stiffness."""
    is_ankle = "foot" in (joint.parent[:4], joint.child[:4])
    if is_ankle and robot.sole.ankle_error_left_per_s is not None:
        return robot.sole.ankle_error_left_per_s
    return robot.servos[joint.index].error_left_per_s


def joint_angle_rad(robot: RobotParams, joint: B.ServoJoint, count: float) -> float:
    """The joint angle a goal of `count` turns this robot's servo to (its calibration offset
    included)."""
    return B.joint_angle_rad(joint, count + robot.servos[joint.index].offset_counts)


def present_count(robot: RobotParams, joint: B.ServoJoint, angle_rad: float) -> int:
    """What the servo reports for a joint at angle_rad: its own (offset) reading."""
    return int(round(B.CENTRE_COUNT + joint.sign * angle_rad / B.RAD_PER_COUNT
                     - robot.servos[joint.index].offset_counts))


def backlash_rad(robot: RobotParams, joint: B.ServoJoint) -> float:
    return robot.servos[joint.index].backlash_counts * B.RAD_PER_COUNT

