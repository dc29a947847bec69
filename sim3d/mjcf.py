"""The MJCF of one robot on one terrain, generated from the profile's [body] (Body3D) and the
robot's differences from the nominal one (Robot3D).

Kinematic tree (x forward, y to the robot's left, z up; the zero pose, all servos at 512, is
standing straight with the arms hanging):
  torso (free) - hip_yaw - hip_roll - thigh - shank - ankle - foot, per leg;
  torso - shoulder - upper_arm - forearm, per arm.
Joint axes and signs follow sim2d.body.SERVO_JOINTS, so the same goal positions give the same
pose: a sagittal servo turns its child about -y (pymunk's counter-clockwise in the x-up plane),
a lateral one about +x, and where sim2d's parent is the foot (the ankle servos) the tree's parent
is the shank, so the axis flips. Elbows and hip yaws, which sim2d leaves out, are ours:
count up = forearm forward (right; mirrored left), toe turned to the left (both).

Each servo is a torque motor on its hinge, the torque its position loop's (servo_torque_table,
computed each physics step by sim3d.model from the quantised position error); the hinge carries
what the motor is mechanically: damping = stall torque / no-load speed (the DC motor's
torque-speed line), armature = reflected rotor inertia, frictionloss = gear friction.

Feet: a 100 x 66 mm sole (visual) with four spheres at its corners, the force-sensing pads
f1..f4 (toe -x, toe +x, heel -x, heel +x of the profile's foot frame, +x = the robot's left): the
feet touch the ground only through them, so each pad's contact force is its sensor's reading
(a MuJoCo touch sensor per pad). Pad contacts: Coulomb friction sole x floor, torsional friction
of a pad-sized patch (condim 4), MuJoCo's default soft contact (20 ms time constant, critically
damped: about 0.4 mm of sink under the standing robot); elliptic friction cones (the true cone,
and measured 9% faster here than the pyramid).

Integrator: MuJoCo's Euler, implicit in the joints' damping (its default eulerdamp). The only
velocity-dependent forces here are the hinges' damping (the servos' back-EMF, the seesaw's
damper): the motors are pure torques, there is no tendon, fluid or velocity actuator. So Euler
integrates the same system as implicitfast (implicit in all velocity-dependent forces but the
Coriolis ones), and here to the same last bit (the constant gaits of every terrain and a robot
family's robots walk identically), in 3.6% fewer instructions (it skips implicitfast's velocity
derivatives). A velocity-dependent actuator added to the model would need implicitfast back.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bipedq_core import profile as P
from sim2d import body as B2

from . import terrain as T
from .body import Body3D, Box, Sim3dError

# 3 physics steps per 10 ms control period. Measured on the constant paradigm gaits (flat, 300
# phases) at 1 / 2.5 / 3.33 ms: the falls agree (E_short at phase 46/47/45, W_short 15/14/14) and
# so do the straight gaits' distances (N_short 4.37/4.35/4.52 m, N_long 5.24/5.17/4.86 m); the
# turning gaits are chaotic at any step (NE_short, S_short change with a 1-ulp change of the
# step). At 5 ms the falls did not agree. 1/300 s keeps sim3d near 100x real time.
TIMESTEP_S = P.ROBOT_CONTROL_PERIOD_MS / 1000.0 / 3
SIDES = ("r", "l")
PAD_NAMES = ("f1", "f2", "f3", "f4")
TORSO_FRICTION = 0.8
# A pad's touch sensor counts the contacts whose points lie in a sphere this much larger than the
# pad (a contact point sits at the pad's surface, within the penetration): its own, no other's.
PAD_SITE_SCALE = 1.5    # a fallen robot's frame on the floor (plastic on a hard floor)
_PLANE_AXIS = {"sagittal": (0.0, -1.0, 0.0), "lateral": (1.0, 0.0, 0.0)}


@dataclass(frozen=True)
class ServoJoint3D:
    """Servo `index` (ID = index + 1) turns `body` about `axis` (in its parent's frame);
    joint angle = sign * (count + offset - 512) * 0.29 deg."""
    index: int
    name: str
    body: str
    axis: tuple[float, float, float]
    sign: int


def _servo_joints() -> tuple[ServoJoint3D, ...]:
    body_of = {"shoulder_pitch": "shoulder", "shoulder_roll": "upper_arm", "elbow": "forearm",
               "hip_yaw": "hip_yaw", "hip_roll": "hip_roll", "hip_pitch": "thigh",
               "knee": "shank", "ankle_pitch": "ankle", "ankle_roll": "foot"}
    sim2d = {j.index: j for j in B2.SERVO_JOINTS}
    out = []
    for i, name in enumerate(P.SERVOS_NAMES):
        kind, side = name.rsplit("_", 1)
        if i in sim2d:
            j = sim2d[i]
            axis = _PLANE_AXIS[j.plane]
            if j.parent.startswith("foot"):  # sim2d's parent is our child: the angle turns round
                axis = tuple(-a for a in axis)
            sign = j.sign
        elif kind == "elbow":
            axis, sign = _PLANE_AXIS["sagittal"], (+1 if side == "r" else -1)
        elif kind == "hip_yaw":
            axis, sign = (0.0, 0.0, 1.0), +1
        else:
            raise Sim3dError(f"servo {name}: no joint convention")
        out.append(ServoJoint3D(i, name, f"{body_of[kind]}_{side}", tuple(float(a) + 0.0 for a in axis), sign))
    return tuple(out)


SERVO_JOINTS = _servo_joints()
# The servos in the order their hinges appear in the tree (legs r, l, then arms r, l): their
# joint positions are one contiguous slice of qpos, and the actuators follow the same order, so
# sim3d.model computes all 18 torques with one slice, one lookup and no index shuffling.
_TREE_BODIES = (tuple(f"{b}_{s}" for s in SIDES for b in ("hip_yaw", "hip_roll", "thigh", "shank", "ankle", "foot"))
                + tuple(f"{b}_{s}" for s in SIDES for b in ("shoulder", "upper_arm", "forearm")))
SERVOS_IN_TREE_ORDER = tuple(next(j for j in SERVO_JOINTS if j.body == body) for body in _TREE_BODIES)


@dataclass(frozen=True)
class Robot3D:
    """One robot as sim3d builds it: the body (masses and lengths already scaled) and, per
    servo, what sim3d.model derives from RobotParams (sim3d.model.robot3d)."""
    body: Body3D
    stall_torque_nm: tuple[float, ...]
    no_load_speed_rad_s: tuple[float, ...]
    gain_scale: tuple[float, ...]
    extra_damping_nm_s_rad: tuple[float, ...]
    backlash_counts: tuple[float, ...]
    friction: float                       # pad-floor Coulomb coefficient
    torso_com_offset_m: tuple[float, float] = (0.0, 0.0)   # (+ forward, + left)
    gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81)
    floor_bumps: tuple | None = None      # (x0_m, spacing_m, heights_m) of an uneven floor


@dataclass
class Scene:
    """Where the robot stands: terrain name, the frame of the surface under its feet (origin,
    rotation from the robot's frame), the floor's slope (+ uphill)."""
    terrain: str
    slope_rad: float
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rot: np.ndarray = field(default_factory=lambda: np.eye(3))


def scene_for(terrain: str, slope_rad: float) -> Scene:
    if terrain == "seesaw":
        rot = T.rot_about_minus_y(T.SEESAW_REST_RAD)
        pivot = np.array([0.0, 0.0, T.seesaw_pivot_height_m()])
        origin = pivot + rot @ np.array([T.SEESAW_START_X_M, 0.0, T.SEESAW_THICKNESS_M / 2])
        return Scene(terrain, 0.0, origin, rot)
    return Scene(terrain, slope_rad, np.zeros(3), T.rot_about_minus_y(slope_rad))


# Position errors the torque table covers: the AX-12's range plus any calibration offset a
# robot can have (a reading is the joint's count less its offset).
ERROR_SPAN_COUNTS = 1535
CENTRE_TRAVEL_COUNTS = P.SERVOS_POSITION_COUNTS // 2 - 1   # 511: counts 1..1023 about 512


def servo_gain_nm_rad(robot: Robot3D, index: int) -> float:
    """The AX-12's proportional band: the torque rises from punch to the stall torque over
    compliance_slope counts of error (e-manual, control table 28/29): about stall / slope angle."""
    b = robot.body
    slope_rad = b.servo_compliance_slope_counts * B2.RAD_PER_COUNT
    return robot.stall_torque_nm[index] / slope_rad * robot.gain_scale[index]


def servo_torque_table(robot: Robot3D) -> np.ndarray:
    """Torque (N m, on the joint in sim3d's axis convention) each servo drives for each whole-count
    position error e = goal - reading, e in -ERROR_SPAN_COUNTS..+ERROR_SPAN_COUNTS (row i, column
    e + ERROR_SPAN_COUNTS). The AX-12's compliance (e-manual, control table 26..29, 48; the RX-64
    manual's worked example): no torque while |e| <= margin; past it, punch rising linearly to full
    torque over `slope` counts. Backlash widens the margin by half the play (the potentiometer on
    the output shaft sees the play as a dead band). Rows in SERVO_JOINTS (servo ID) order."""
    b = robot.body
    e = np.arange(-ERROR_SPAN_COUNTS, ERROR_SPAN_COUNTS + 1, dtype=float)
    rows = []
    for j in SERVO_JOINTS:
        full = robot.stall_torque_nm[j.index]
        punch = full * b.servo_punch / 1023.0
        slope = b.servo_compliance_slope_counts / robot.gain_scale[j.index]
        past = np.abs(e) - (b.servo_compliance_margin_counts + robot.backlash_counts[j.index] / 2)
        torque = np.where(past > 0, np.minimum(full, punch + (full - punch) * past / slope), 0.0)
        rows.append(j.sign * np.sign(e) * torque)
    return np.array(rows)


def _f(*v) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _inertial(mass_kg: float, box: Box, pos=(0.0, 0.0, 0.0)) -> str:
    return f'<inertial pos="{_f(*pos)}" mass="{mass_kg:.9g}" diaginertia="{_f(*box.inertia_kg_m2(mass_kg))}"/>'


def _visual_box(box: Box, pos, rgba="0.7 0.7 0.75 1") -> str:
    return f'<geom type="box" size="{_f(box.x_m / 2, box.y_m / 2, box.z_m / 2)}" pos="{_f(*pos)}" rgba="{rgba}"/>'


def _hanging(mass_kg: float, box: Box, length_m: float) -> str:
    """A link hanging from its joint: mass and (visual) box centred half its length below."""
    centre = (0.0, 0.0, -length_m / 2)
    return _inertial(mass_kg, box, centre) + _visual_box(box, centre)


class _Joints:
    """The hinge of each servo's body, with the motor's mechanics."""

    def __init__(self, robot: Robot3D):
        self.robot = robot
        self.by_body = {j.body: j for j in SERVO_JOINTS}

    def xml(self, body: str) -> str:
        j = self.by_body[body]
        r, b = self.robot, self.robot.body
        damping = r.stall_torque_nm[j.index] / r.no_load_speed_rad_s[j.index] + r.extra_damping_nm_s_rad[j.index]
        # the AX-12's 300 deg of travel (counts 0..1023) bounds the joint: its reading, and so its
        # error to any goal, stays within the torque table
        travel = CENTRE_TRAVEL_COUNTS * B2.RAD_PER_COUNT
        return (f'<joint name="{j.name}" type="hinge" axis="{_f(*j.axis)}" armature="{b.servo_armature_kg_m2:.9g}" '
                f'damping="{damping:.9g}" frictionloss="{b.servo_friction_nm:.9g}" range="{_f(-travel, travel)}"/>')


def _leg(side: str, b: Body3D, joints: _Joints) -> str:
    y = (-1 if side == "r" else 1) * b.hip_half_width_m
    half_l, half_w = b.foot_length_m / 2, b.foot_width_m / 2
    r = b.pad_radius_m
    pad_z = -b.ankle_height_m + r
    pads = [(+half_l, -half_w), (+half_l, +half_w), (-half_l, -half_w), (-half_l, +half_w)]  # f1..f4
    sole = Box(b.foot_length_m, b.foot_width_m, b.sole_thickness_m)
    foot_com = (0.0, 0.0, -b.ankle_height_m + b.sole_thickness_m / 2)
    # A rubber pad touches over a patch about its own radius: a disc under uniform pressure
    # resists twisting with (2/3) r mu N (MuJoCo's torsional friction, condim 4), so a foot on
    # one pad does not spin freely about it.
    mu = joints.robot.friction
    torsion_m = 2.0 / 3.0 * r * mu
    pad_xml = "".join(
        f'<geom name="pad_{side}_{n}" type="sphere" size="{r:.9g}" pos="{_f(px, py, pad_z)}" '
        f'contype="2" conaffinity="1" condim="4" priority="1" friction="{mu:.9g} {torsion_m:.9g} 0" '
        f'rgba="0.9 0.3 0.2 1"/><site name="pad_{side}_{n}" pos="{_f(px, py, pad_z)}" size="{PAD_SITE_SCALE * r:.9g}"/>'
        for n, (px, py) in zip(PAD_NAMES, pads))
    small = Box(0.02, 0.02, 0.02)
    return f"""
<body name="hip_yaw_{side}" pos="{_f(0, y, 0)}">{joints.xml(f"hip_yaw_{side}")}
 {_inertial(b.hip_yaw_link_mass_kg, b.hip_yaw_link_box, (0, 0, b.hip_yaw_link_com_above_hip_m))}
 <body name="hip_roll_{side}">{joints.xml(f"hip_roll_{side}")}
  {_inertial(b.hip_roll_link_mass_kg, small)}
  <body name="thigh_{side}">{joints.xml(f"thigh_{side}")}
   {_hanging(b.thigh_mass_kg, b.thigh_box, b.thigh_length_m)}
   <body name="shank_{side}" pos="{_f(0, 0, -b.thigh_length_m)}">{joints.xml(f"shank_{side}")}
    {_hanging(b.shank_mass_kg, b.shank_box, b.shank_length_m)}
    <body name="ankle_{side}" pos="{_f(0, 0, -b.shank_length_m)}">{joints.xml(f"ankle_{side}")}
     {_inertial(b.ankle_link_mass_kg, b.ankle_link_box)}
     <body name="foot_{side}">{joints.xml(f"foot_{side}")}
      {_inertial(b.foot_mass_kg, sole, foot_com)}
      {_visual_box(sole, foot_com, "0.3 0.3 0.35 1")}
      {pad_xml}
     </body>
    </body>
   </body>
  </body>
 </body>
</body>"""


def _arm(side: str, b: Body3D, joints: _Joints) -> str:
    y = (-1 if side == "r" else 1) * b.shoulder_half_width_m
    small = Box(0.02, 0.02, 0.02)
    return f"""
<body name="shoulder_{side}" pos="{_f(0, y, b.shoulder_above_hip_m)}">{joints.xml(f"shoulder_{side}")}
 {_inertial(b.shoulder_link_mass_kg, small)}
 <body name="upper_arm_{side}">{joints.xml(f"upper_arm_{side}")}
  {_hanging(b.upper_arm_mass_kg, b.upper_arm_box, b.upper_arm_length_m)}
  <body name="forearm_{side}" pos="{_f(0, 0, -b.upper_arm_length_m)}">{joints.xml(f"forearm_{side}")}
   {_hanging(b.forearm_mass_kg, b.forearm_box, b.forearm_length_m)}
  </body>
 </body>
</body>"""


def _floor(robot: Robot3D, scene: Scene) -> tuple[str, str]:
    """(asset, geoms): the floor plane, or over an uneven floor a height field along x on a plane
    just below its lowest point; the seesaw's board."""
    quat = _f(*T.quat_of(T.rot_about_minus_y(scene.slope_rad)))
    ground = 'contype="1" conaffinity="2" friction="0.1 0.005 0.0001"'  # the pads' friction rules (priority)
    asset, geoms = "", ""
    plane_z = 0.0
    if robot.floor_bumps is not None:
        x0, spacing, heights = robot.floor_bumps
        lead = int(math.ceil((x0 + 1.0) / spacing))    # flat from 1 m behind the start
        tail = int(math.ceil(1.0 / spacing))
        h = np.concatenate([np.zeros(lead), heights, np.zeros(tail)])
        lo, hi = float(h.min()), float(h.max())
        span = max(hi - lo, 1e-6)
        xs0 = x0 - lead * spacing
        half_x = (len(h) - 1) * spacing / 2
        elevation = " ".join(f"{v:.6g}" for v in np.tile((h - lo) / span, 2))
        asset = (f'<hfield name="bumps" nrow="2" ncol="{len(h)}" size="{_f(half_x, 1.0, span, 0.01)}" '
                 f'elevation="{elevation}"/>')
        centre = T.rot_about_minus_y(scene.slope_rad) @ np.array([xs0 + half_x, 0.0, lo])
        geoms += f'<geom name="bumps" type="hfield" hfield="bumps" pos="{_f(*centre)}" quat="{quat}" {ground}/>'
        plane_z = lo - 1e-3
    plane_pos = T.rot_about_minus_y(scene.slope_rad) @ np.array([0.0, 0.0, plane_z])
    geoms += f'<geom name="floor" type="plane" size="0 0 0.05" pos="{_f(*plane_pos)}" quat="{quat}" {ground} rgba="0.8 0.8 0.8 1"/>'
    if scene.terrain == "seesaw":
        # the hinge's range is the board's ends resting on the floor: a stiff stop (time constant
        # two physics steps, the stiffest MuJoCo integrates stably) so it rests at the rest angle
        half = (T.SEESAW_LENGTH_M / 2, T.SEESAW_WIDTH_M / 2, T.SEESAW_THICKNESS_M / 2)
        board_inertia = Box(*(2 * h for h in half)).inertia_kg_m2(T.SEESAW_MASS_KG)
        geoms += f"""
<body name="board" pos="{_f(0, 0, T.seesaw_pivot_height_m())}">
 <joint name="board" type="hinge" axis="0 -1 0" limited="true" range="{_f(-T.SEESAW_REST_RAD, T.SEESAW_REST_RAD)}"
        solreflimit="{_f(2 * TIMESTEP_S, 1)}" solimplimit="0.95 0.99 0.001"
        stiffness="{T.SEESAW_SPRING_NM_RAD:.9g}" damping="{T.SEESAW_DAMPING_NMS_RAD:.9g}"/>
 <inertial pos="0 0 0" mass="{T.SEESAW_MASS_KG:.9g}" diaginertia="{_f(*board_inertia)}"/>
 <geom name="board" type="box" size="{_f(*half)}" {ground} rgba="0.6 0.45 0.3 1"/>
</body>"""
    return asset, geoms


MODEL_NAME = "bioloid3d"


def _robot_parts(robot: Robot3D) -> tuple[str, str, str]:
    """The robot's MJCF in three pieces: (settings: compiler, option, default; the torso body and
    everything below it; actuators and sensors). mjcf() puts the floor between the first two;
    robot_mjcf() and scene_mjcf() write the same pieces as two files."""
    b = robot.body
    joints = _Joints(robot)
    com = (robot.torso_com_offset_m[0], robot.torso_com_offset_m[1], b.torso_com_above_hip_m)
    actuators = "".join(f'<motor name="{j.name}" joint="{j.name}" gear="1"/>' for j in SERVOS_IN_TREE_ORDER)
    settings = f"""<compiler angle="radian" autolimits="true"/>
<option timestep="{TIMESTEP_S}" integrator="Euler" cone="elliptic" gravity="{_f(*robot.gravity_m_s2)}"/>
<default><geom contype="0" conaffinity="0"/></default>"""
    torso = f"""<body name="torso">
 <freejoint name="root"/>
 {_inertial(b.torso_mass_kg, b.torso_box, com)}
 <geom name="torso" type="box" size="{_f(b.torso_box.x_m / 2, b.torso_box.y_m / 2, b.torso_box.z_m / 2)}"
       pos="{_f(0, 0, b.torso_box.z_m / 2)}" contype="2" conaffinity="1" friction="{TORSO_FRICTION} 0.005 0.0001"
       rgba="0.2 0.4 0.8 1"/>
 {"".join(_leg(s, b, joints) for s in SIDES)}
 {"".join(_arm(s, b, joints) for s in SIDES)}
</body>"""
    io = f"""<actuator>{actuators}</actuator>
<sensor>{"".join(f'<touch name="pad_{s}_{n}" site="pad_{s}_{n}"/>' for s in SIDES for n in PAD_NAMES)}
{"".join(f'<frame{a}axis name="foot_{s}_{a}" objtype="body" objname="foot_{s}"/>' for s in SIDES for a in "xy")}</sensor>"""
    return settings, torso, io


def mjcf(robot: Robot3D, scene: Scene) -> str:
    """The MJCF text. The torso is placed at the origin; sim3d.model puts it on the ground."""
    settings, torso, io = _robot_parts(robot)
    asset, floor = _floor(robot, scene)
    return f"""<mujoco model="{MODEL_NAME}">
{settings}
<asset>{asset}</asset>
<worldbody>
{floor}
{torso}
</worldbody>
{io}
</mujoco>
"""


def robot_mjcf(robot: Robot3D, banner: str = "") -> str:
    """The robot alone as an MJCF file (no floor: it falls in a viewer), for scene_mjcf() to
    include: mjcf()'s robot pieces, word for word. banner: an XML comment line, or nothing."""
    settings, torso, io = _robot_parts(robot)
    return f"""<mujoco model="{MODEL_NAME}">
{banner}{settings}
<worldbody>
{torso}
</worldbody>
{io}
</mujoco>
"""


def scene_mjcf(robot: Robot3D, scene: Scene, robot_file: str, banner: str = "") -> str:
    """The robot on a terrain as an MJCF file that includes robot_file (robot_mjcf()'s, a path
    relative to this file). It compiles to mjcf(robot, scene)'s model: the floor comes before the
    include, so the world's geoms and bodies keep mjcf()'s order (MuJoCo merges the two
    worldbody sections in document order)."""
    asset, floor = _floor(robot, scene)
    return f"""<mujoco model="{MODEL_NAME}">
{banner}{f"<asset>{asset}</asset>{chr(10)}" if asset else ""}<worldbody>
{floor}
</worldbody>
<include file="{robot_file}"/>
</mujoco>
"""


@functools.lru_cache(maxsize=32)
def model_of(xml: str) -> mujoco.MjModel:
    """The compiled model of this text, shared: an env resetting the same robot on the same
    terrain compiles once (8 ms) and takes a fresh MjData each episode. Never modify it."""
    return compile_mjcf(xml)


def compile_mjcf(xml: str) -> mujoco.MjModel:
    """MjModel of the text, or one Sim3dError saying what MuJoCo could not compile."""
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:
        raise Sim3dError(f"sim3d MJCF does not compile: {e}") from None
