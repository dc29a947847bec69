"""The coupled sagittal + lateral pymunk model of the Bioloid, its servos and foot sensors.

Two planar models share the 18 servo goals:
- sagittal (x forward, y up): torso, two arms, thighs, shanks and feet; shoulder pitch, hip
  pitch, knee and ankle pitch servos; each sole touches the ground at its toe and heel;
- lateral (x to the robot's left, y up): torso, arms, one-piece legs and feet; shoulder roll,
  hip roll and ankle roll servos; each sole touches at its -x and +x edges.
The planes are coupled through the legs: each control period the lateral leg takes the
hip-to-ankle length the sagittal leg has (so a knee that lifts a foot lifts it in both planes).

A servo is a pymunk GearJoint (ratio 1) whose phase is the goal angle, with the AX-12's stall torque as
its max force and its no-load speed as its max correction speed: a position servo with torque
and speed limits computed inside Chipmunk, with no Python per physics step.

Foot sensors: each contact's normal force is split between the sole's two edges by the lever
rule (a rigid sole on two load cells); each foot's load is the mean of the two planes' contact
loads on it (each plane carries the full weight), the lateral plane gives its -x/+x split, the
sagittal plane its toe/heel split; the four corner forces are their products, so Eq. 2 on them
returns both planes' centre of pressure.

Stepping and batch reads go through sim2d.pymunk_batch (the one module that touches pymunk's
private names); sim2d.hotpath runs a control period in C when it can, bit-identical.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from bipedq_core import profile as P

from . import body as B
from . import hotpath
from . import pymunk_batch as PB
from . import terrain as T
from .robot import (NOMINAL, Link, RobotParams, backlash_rad, joint_angle_rad, present_count,
                    servo_error_left_per_s)

CONTROL_PERIOD_S = P.ROBOT_CONTROL_PERIOD_MS / 1000.0
CORNER_RADIUS_M = 0.002
# The sole's bottom is a shallow arc whose edges stand RobotParams.sole's rises above its
# middle (a loaded rubber sole's rounded pressure profile): the contact, and with it the ZMP,
# rolls continuously across the sole as the foot tips, instead of jumping to one of two
# corners. A rise of 0 = a flat sole on two corner contacts. docs/experiments/learnability-of-sim2d.md.
SOLE_ARC_VERTICES = 11
# Dissipation is RobotParams.velocity_kept_per_s (pymunk space damping): it stands in for what
# the rigid model lacks, the servos' gear friction and back-EMF braking and the rubber sole's
# hysteresis (docs/sim2d.md, "Dissipation").
JOINT_ERROR_LEFT_PER_S = 1e-9    # pivots: correct a displaced anchor within ~50 ms
RIGHT, LEFT = 0, 1
SIDES = ("r", "l")
_CDEG_PER_RAD = 18000.0 / math.pi
_ARB_STRIDE, _ARB_INT_STRIDE = PB.ARBITER_FLOAT_STRIDE, PB.ARBITER_INT_STRIDE

# Servo indices (0-based, ID = index + 1) of the joints the forward kinematics walks through.
_SERVO = P.SERVOS_NAMES.index
SHOULDER_PITCH_R, SHOULDER_PITCH_L = _SERVO("shoulder_pitch_r"), _SERVO("shoulder_pitch_l")
SHOULDER_ROLL_R, SHOULDER_ROLL_L = _SERVO("shoulder_roll_r"), _SERVO("shoulder_roll_l")
HIP_ROLL_R, HIP_ROLL_L = _SERVO("hip_roll_r"), _SERVO("hip_roll_l")
HIP_PITCH_R, HIP_PITCH_L = _SERVO("hip_pitch_r"), _SERVO("hip_pitch_l")
KNEE_R, KNEE_L = _SERVO("knee_r"), _SERVO("knee_l")
ANKLE_PITCH_R, ANKLE_PITCH_L = _SERVO("ankle_pitch_r"), _SERVO("ankle_pitch_l")
ANKLE_ROLL_R, ANKLE_ROLL_L = _SERVO("ankle_roll_r"), _SERVO("ankle_roll_l")

_UNMODELLED_COUNTS_PER_PERIOD = B.SERVO_MAX_SPEED_RAD_S * CONTROL_PERIOD_S / B.RAD_PER_COUNT
_JOINT_OF_SERVO = {j.index: j for j in B.SERVO_JOINTS}


@dataclass(frozen=True)
class PhysicsSettings:
    """How pymunk integrates both planes: a parameter of the model (BipedModel(physics=...),
    BioloidEnv(physics=...)), never a module constant patched at run time. The default is the
    model as documented (docs/sim2d.md, "The model"); the C hot path honours every field.

    substeps: physics steps per 10 ms control period (1: 100 Hz, stable; see docs);
    solver_iterations: Chipmunk's iterations per step;
    collision_slop_m: the ground penetration contacts leave alone (pymunk's default, 0.1, is
    for pixels);
    collision_bias: the fraction of an overlap left uncorrected after 1 s, within [0, 1]
    (None: pymunk's default, 10% corrected each 1/60 s: 0.9 ** 60, about 0.0018)."""

    substeps: int = 1
    solver_iterations: int = 10
    collision_slop_m: float = 0.0005
    collision_bias: float | None = None

    def __post_init__(self):
        for name in ("substeps", "solver_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"PhysicsSettings.{name} must be an int >= 1, got {v!r}")
        v = self.collision_slop_m
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ValueError(f"PhysicsSettings.collision_slop_m must be a finite number >= 0 (m), got {v!r}")
        v = self.collision_bias
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                              or not math.isfinite(v) or not 0.0 <= v <= 1.0):
            raise ValueError(f"PhysicsSettings.collision_bias must be None (pymunk's default) or "
                             f"within [0, 1], got {v!r}")

    @property
    def physics_dt_s(self) -> float:
        """One physics step (s): the control period over substeps."""
        return CONTROL_PERIOD_S / self.substeps


DEFAULT_PHYSICS = PhysicsSettings()


def _cdeg(angle_rad: float) -> int:
    """Radians to int centidegrees, rounded half away from zero (a foot board's reading)."""
    x = angle_rad * _CDEG_PER_RAD
    return int(x + 0.5) if x >= 0 else -int(-x + 0.5)


def _rot(angle: float, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return x * c - y * s, x * s + y * c


def _add(p, q):
    return p[0] + q[0], p[1] + q[1]


def _sub(p, q):
    return p[0] - q[0], p[1] - q[1]


class Plane:
    """One planar model: a space, named bodies, servo joints, the two feet."""

    def __init__(self, name: str, gravity: tuple[float, float], robot: RobotParams,
                 physics: PhysicsSettings = DEFAULT_PHYSICS):
        self.name = name
        self.robot = robot
        self.physics = physics
        self.space = pymunk.Space()
        self.space.gravity = gravity
        self.space.iterations = physics.solver_iterations
        self.space.collision_slop = physics.collision_slop_m  # pymunk's default (0.1) is for pixels
        if physics.collision_bias is not None:
            self.space.collision_bias = physics.collision_bias
        self.space.damping = robot.velocity_kept_per_s
        self.bodies: dict[str, pymunk.Body] = {}
        self.servos: dict[int, tuple[B.ServoJoint, pymunk.GearJoint]] = {}
        self._goal_setters: dict[int, PB.ServoGoal] = {}
        self._goal_rad: dict[tuple[int, int], float] = {}   # (servo, count) -> joint angle, memoised
        self.feet: tuple[pymunk.Body, pymunk.Body] | None = None
        self.bones: list = []  # (body, local start, local end, width m): for drawing only
        self.ground: PB.StaticSegments | None = None   # the floor (terrain.add_ground)
        self.sole_half_m = 0.0
        self.batched: PB.BatchedSpace | None = None  # by finish()

    def link(self, name, link: Link, width, angle, origin, cog_sign=+1.0, collide=False,
             com_across_m: float = 0.0):
        """A robot.Link from its origin (its joint) along +y (cog_sign=+1) or -y; its centre
        of mass com_m along it and com_across_m across it."""
        mass, length = link.mass_kg, link.length_m
        moment = pymunk.moment_for_box(mass, (width, length)) + B.SERVO_ARMATURE_KG_M2
        b = PB.Body(mass, moment)
        b.center_of_gravity = (0.0, cog_sign * length / 2)
        b.position = origin
        b.angle = angle
        self.space.add(b)
        if collide:  # the torso: lets a fallen robot lie on the ground
            box = PB.Poly(b, [(-width / 2, 0), (width / 2, 0), (width / 2, cog_sign * length),
                                  (-width / 2, cog_sign * length)])
            box.filter = pymunk.ShapeFilter(group=1, categories=T.CAT_ROBOT)
            box.friction = 0.8
            self.space.add(box)
        self.bodies[name] = b
        self.bones.append((b, (0.0, 0.0), (0.0, cog_sign * length), width))
        if link.com_m != length / 2 or com_across_m:
            # set after placing: the body keeps its centre of mass where it was placed and
            # its origin (the joint) moves; the pivots pull it back while the robot settles
            b.center_of_gravity = (com_across_m, cog_sign * link.com_m)
        return b

    def foot(self, name, angle, ankle, sole_half):
        foot = self.robot.foot
        moment = pymunk.moment_for_box(foot.mass_kg, (2 * sole_half, 0.02)) + B.SERVO_ARMATURE_KG_M2
        b = PB.Body(foot.mass_kg, moment)
        b.center_of_gravity = (0.0, -foot.com_m)
        b.position = ankle
        b.angle = angle
        self.space.add(b)
        for c in self._sole_shapes(b, sole_half):
            c.friction = self.robot.sole.friction
            c.filter = pymunk.ShapeFilter(group=1, categories=T.CAT_ROBOT)
            self.space.add(c)
        self.bodies[name] = b
        sole_y = -foot.length_m + B.FOOT_THICKNESS_M / 2
        self.bones.append((b, (-sole_half, sole_y), (sole_half, sole_y), B.FOOT_THICKNESS_M))
        self.bones.append((b, (0.0, 0.0), (0.0, sole_y), 0.02))
        return b

    def _sole_rise_m(self) -> float:
        sole = self.robot.sole
        return sole.toe_heel_rise_m if self.name == "sagittal" else sole.edge_rise_m

    def _sole_shapes(self, foot: pymunk.Body, sole_half: float) -> list:
        """The sole's ground contact: two corner circles (flat), or one convex polygon whose
        bottom is a circular arc rising to the edges (rocker)."""
        bottom = -self.robot.foot.length_m
        rise = self._sole_rise_m()
        if rise <= 0.0:
            return [PB.Circle(foot, CORNER_RADIUS_M, (x, bottom + CORNER_RADIUS_M))
                    for x in (-sole_half + CORNER_RADIUS_M, sole_half - CORNER_RADIUS_M)]
        radius = sole_half ** 2 / (2 * rise)   # arc through the middle and edges
        xs = np.linspace(-sole_half, sole_half, SOLE_ARC_VERTICES)
        arc = [(float(x), bottom + radius - math.sqrt(radius * radius - x * x)) for x in xs]
        top = bottom + B.FOOT_THICKNESS_M
        return [PB.Poly(foot, arc + [(sole_half, top), (-sole_half, top)])]

    def pivot(self, a: str, b: str, anchor_a, anchor_b) -> pymunk.PivotJoint:
        j = PB.PivotJoint(self.bodies[a], self.bodies[b], anchor_a, anchor_b)
        j.error_bias = JOINT_ERROR_LEFT_PER_S
        self.space.add(j)
        return j

    def servo(self, joint: B.ServoJoint, count: int) -> None:
        """The joint's servo: a GearJoint whose phase is the goal angle, or, with backlash, a
        RotaryLimitJoint whose band around the goal is the gear train's free play; this
        robot's servo's torque and speed limits and stiffness; its damping, if any."""
        robot = self.robot
        spec = robot.servos[joint.index]
        parent, child = self.bodies[joint.parent], self.bodies[joint.child]
        q = joint_angle_rad(robot, joint, count)
        play = backlash_rad(robot, joint) / 2
        if play > 0:
            j = PB.RotaryLimitJoint(parent, child, q - play, q + play)
        else:
            j = PB.GearJoint(parent, child, q, 1.0)
        j.max_force = spec.stall_torque_nm
        j.max_bias = spec.no_load_speed_rad_s
        j.error_bias = servo_error_left_per_s(robot, joint)
        self.space.add(j)
        if spec.damping_nm_s_rad > 0:  # a spring of zero stiffness: torque = -c * relative speed
            self.space.add(PB.DampedRotarySpring(parent, child, 0.0, 0.0, spec.damping_nm_s_rad))
        self.servos[joint.index] = (joint, j)
        self._goal_setters[joint.index] = PB.ServoGoal(j, play)

    def set_servo_goal(self, index: int, count: int) -> None:
        key = (index, count)
        q = self._goal_rad.get(key)
        if q is None:
            q = self._goal_rad[key] = joint_angle_rad(self.robot, self.servos[index][0], count)
        self._goal_setters[index].set(q)

    def read_state(self) -> None:
        """Fetch every body's angle and position in one batch call (after a step)."""
        self.batched.read_bodies()
        self._state = None

    @property
    def state(self) -> list[float]:
        """[angle, x, y] per body, as of the last read (unpacked on first use)."""
        if self._state is None:
            self._state = self.batched.body_floats()
        return self._state

    def pose_of(self, body: str) -> tuple[float, float, float]:
        k = 3 * self._row[body]
        s = self.state
        return s[k], s[k + 1], s[k + 2]

    def sole_loads(self) -> tuple[list[float], list[float]]:
        """Per foot (right, left): normal load (N) and the part of it on the +x edge (N),
        from the last physics step's contact impulses. read_state() must be current."""
        ints, floats = self.batched.read_arbiters()
        st = self.state
        half = self.sole_half_m
        inv_span = 1.0 / (2 * half)
        inv_dt = 1.0 / self.physics.physics_dt_s
        id_r, id_l = self._foot_id_pair
        load = [0.0, 0.0]
        plus = [0.0, 0.0]
        frames = None
        o = -_ARB_STRIDE
        for k in range(0, len(ints), _ARB_INT_STRIDE):
            o += _ARB_STRIDE  # record: impulse(2) normal(2) point_a_1(2) point_b_1(2) a_2(2) b_2(2)
            a, b = ints[k], ints[k + 1]
            if a == id_r or b == id_r:
                side = RIGHT
            elif a == id_l or b == id_l:
                side = LEFT
            else:
                continue
            if frames is None:  # each foot's (x, y, cos, sin), once per read
                rr, rl = self._foot_rows
                frames = ((st[rr + 1], st[rr + 2], math.cos(st[rr]), math.sin(st[rr])),
                          (st[rl + 1], st[rl + 2], math.cos(st[rl]), math.sin(st[rl])))
            fx, fy, c, sn = frames[side]
            n = abs(floats[o] * floats[o + 2] + floats[o + 1] * floats[o + 3]) * inv_dt
            # contact point along the sole, from the ankle (the foot's origin); a two-point
            # contact (a rocker sole's facet flat on the ground) shares its impulse equally,
            # as the batch read gives one impulse per arbiter
            u = (0.5 * (floats[o + 4] + floats[o + 6]) - fx) * c + (0.5 * (floats[o + 5] + floats[o + 7]) - fy) * sn
            if ints[k + 2] == 2:
                u2 = (0.5 * (floats[o + 8] + floats[o + 10]) - fx) * c + (0.5 * (floats[o + 9] + floats[o + 11]) - fy) * sn
                u = 0.5 * (u + u2)
            share = (u + half) * inv_span
            share = 0.0 if share < 0.0 else (1.0 if share > 1.0 else share)
            load[side] += n
            plus[side] += n * share
        return load, plus

    def finish(self) -> None:
        """The plane is built: from here on it is stepped and read in batches."""
        self._foot_id_pair = (self.feet[RIGHT].id, self.feet[LEFT].id)
        self.batched = PB.BatchedSpace(self.space, keep=[self.ground])
        # batch rows follow the space's body order: map names to rows through the ids
        order = self.batched.body_ids()
        self._row = {name: order.index(b.id) for name, b in self.bodies.items()}
        self._foot_rows = (3 * self._row["foot_r"], 3 * self._row["foot_l"])
        self.read_state()

    def step(self, dt: float) -> None:
        self.batched.step(dt)


class BipedModel:
    """One robot (RobotParams, default the nominal one) on a terrain.
    set_goals() -> step_control_period() -> foot_registers(). `rng` (or `seed`) draws the
    force sensors' noise; `physics` (PhysicsSettings) sets the solver; accelerated=False runs
    the pure Python path (bit-identical to the C one). `ground`: changes of the floor
    (sim2d.disturbances.GroundChange: steps, friction patches, short slopes) in the sagittal
    plane, which alone has a position along the walk (as the floor's bumps)."""

    def __init__(self, terrain: str = "flat", seed: int = 0, slope_deg: float | None = None,
                 robot: RobotParams = NOMINAL, pose: tuple[int, ...] | None = None,
                 rng: np.random.Generator | None = None, accelerated: bool = True,
                 physics: PhysicsSettings = DEFAULT_PHYSICS, ground=()):
        if not isinstance(physics, PhysicsSettings):
            raise ValueError(f"physics must be a sim2d.PhysicsSettings, got {type(physics).__name__}")
        if ground and terrain == "seesaw":
            raise ValueError("ground changes apply to the floor of flat ground and the slopes, not the seesaw's board")
        self._ground_changes = tuple(ground)
        self.terrain_name = terrain
        self.robot = robot
        self.physics = physics
        pose = tuple(P.GAIT_STAND_POSE if pose is None else pose)
        slope = T.slope_for(terrain, slope_deg)
        if robot.floor.tilt_deg:
            slope += math.radians(robot.floor.tilt_deg)
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        noise = [s.noise_mN for s in robot.sensors]
        # each period's noise is scale * N(0, 1), z drawn into _noise_z (row k: period k of a
        # walk_cycles): the same numbers as rng.normal(0, scale, 8) each period, bit for bit
        # (numpy computes loc + scale * z, one draw after another), and 20x cheaper
        self._noise_scale_mN = np.array(noise, dtype=np.float64) if any(noise) else None
        self._noise_z = np.zeros((16, 8))
        g = B.GRAVITY_M_S2
        self.sag = Plane("sagittal", (-g * math.sin(slope), -g * math.cos(slope)), robot, physics)
        self.lat = Plane("lateral", (0.0, -g * math.cos(slope)), robot, physics)
        self.terrain = T.Terrain(terrain, slope)
        self.goals = list(pose)
        self._present_unmodelled = {i: float(pose[i]) for i in B.UNMODELLED_SERVOS}
        self._unmodelled_pending: list[list] = []     # [goals, periods] not yet moved
        self.cycles = 0
        self._build_sagittal(pose)
        self._build_lateral(pose)
        # per servo, the planes' goal setters that move it (sagittal first)
        self._servo_goal_setters = tuple(tuple(pl.set_servo_goal for pl in (self.sag, self.lat) if i in pl.servos)
                                   for i in range(P.ROBOT_SERVO_COUNT))
        self._registers = None
        self._c = self._c_hot_path() if accelerated and hotpath.AVAILABLE else None
        # One control period of contact before anyone looks, so the foot boards serve a
        # standing robot's forces from the first read (the firmware reads before it writes).
        self.step_control_period()
        self.cycles = 0
        self.start_x_m = self.sag.bodies["torso"].position.x

    # ---- construction: forward kinematics from the right foot, in the given pose ----
    def _q(self, index: int, pose) -> float:
        return joint_angle_rad(self.robot, _JOINT_OF_SERVO[index], pose[index])

    def _build_sagittal(self, pose) -> None:
        pl, r = self.sag, self.robot
        pl.ground = T.add_ground(pl.space, r.floor, changes=self._ground_changes)
        if self.terrain_name == "seesaw":
            board, rest, _ = T.add_seesaw(pl.space)
            self.terrain.board = board
            foot_angle = rest
            ankle = T.seesaw_surface_point(board, T.SEESAW_START_X_M, r.foot.length_m)
        else:
            foot_angle = 0.0
            ankle = (0.0, r.foot.length_m)     # the floor is level under the standing robot
        q = lambda i: self._q(i, pose)  # noqa: E731
        # right leg up from the foot: q = child - parent
        foot_r = foot_angle
        shank_r = foot_r + q(ANKLE_PITCH_R)
        thigh_r = shank_r - q(KNEE_R)
        torso = thigh_r - q(HIP_PITCH_R)
        knee_r = _add(ankle, _rot(shank_r, 0, r.shank.length_m))
        hip = _add(knee_r, _rot(thigh_r, 0, r.thigh.length_m))
        # left leg down from the hip
        thigh_l = torso + q(HIP_PITCH_L)
        shank_l = thigh_l + q(KNEE_L)
        foot_l = shank_l - q(ANKLE_PITCH_L)
        knee_l = _sub(hip, _rot(thigh_l, 0, r.thigh.length_m))
        ankle_l = _sub(knee_l, _rot(shank_l, 0, r.shank.length_m))
        shoulder = _add(hip, _rot(torso, 0, B.SHOULDER_ABOVE_HIP_M))
        pl.link("torso", r.torso, B.TORSO_DEPTH_M, torso, hip, collide=True,
                com_across_m=r.torso_com_forward_m)
        pl.link("arm_r", r.arm, 0.03, torso + q(SHOULDER_PITCH_R), shoulder, -1)
        pl.link("arm_l", r.arm, 0.03, torso + q(SHOULDER_PITCH_L), shoulder, -1)
        pl.link("thigh_r", r.thigh, 0.035, thigh_r, knee_r)
        pl.link("shank_r", r.shank, 0.035, shank_r, ankle)
        pl.link("thigh_l", r.thigh, 0.035, thigh_l, knee_l)
        pl.link("shank_l", r.shank, 0.035, shank_l, ankle_l)
        half = B.FOOT_LENGTH_M / 2
        pl.sole_half_m = half
        pl.feet = (pl.foot("foot_r", foot_r, ankle, half), pl.foot("foot_l", foot_l, ankle_l, half))
        up = (0.0, B.SHOULDER_ABOVE_HIP_M)
        pl.pivot("torso", "arm_r", up, (0, 0))
        pl.pivot("torso", "arm_l", up, (0, 0))
        for s in SIDES:
            pl.pivot("torso", f"thigh_{s}", (0, 0), (0, r.thigh.length_m))
            pl.pivot(f"thigh_{s}", f"shank_{s}", (0, 0), (0, r.shank.length_m))
            pl.pivot(f"shank_{s}", f"foot_{s}", (0, 0), (0, 0))
        for j in B.SERVO_JOINTS:
            if j.plane == "sagittal":
                pl.servo(j, pose[j.index])
        pl.finish()
        row = {name: 3 * r for name, r in pl._row.items()}
        self._leg_rows = tuple((row[f"thigh_{s}"], row[f"foot_{s}"], row["torso"]) for s in SIDES)

    def leg_length_m(self, side: int) -> float:
        """Hip-to-ankle length of the sagittal leg along the torso's axis: what the lateral
        plane's one-piece leg must be. Uses the sagittal plane's last read_state()."""
        st = self.sag.state
        knee, ankle, torso = self._leg_rows[side]
        ta = st[knee]
        thigh_m = self.robot.thigh.length_m
        hx = st[knee + 1] - thigh_m * math.sin(ta)   # thigh origin = knee; hip above it
        hy = st[knee + 2] + thigh_m * math.cos(ta)
        a = st[torso]
        return (hx - st[ankle + 1]) * -math.sin(a) + (hy - st[ankle + 2]) * math.cos(a)

    def _build_lateral(self, pose) -> None:
        pl, r = self.lat, self.robot
        pl.ground = T.add_ground(pl.space, r.floor, lateral=True)
        q = lambda i: self._q(i, pose)  # noqa: E731
        lengths = [self.leg_length_m(RIGHT), self.leg_length_m(LEFT)]
        ankle_r = (-B.HIP_HALF_WIDTH_M, r.foot.length_m)
        foot_r = 0.0
        leg_r = foot_r + q(ANKLE_ROLL_R)
        torso = leg_r - q(HIP_ROLL_R)
        hip_r = _add(ankle_r, _rot(leg_r, 0, lengths[RIGHT]))
        centre = _sub(hip_r, _rot(torso, -B.HIP_HALF_WIDTH_M, 0))
        hip_l = _add(centre, _rot(torso, B.HIP_HALF_WIDTH_M, 0))
        leg_l = torso + q(HIP_ROLL_L)
        ankle_l = _sub(hip_l, _rot(leg_l, 0, lengths[LEFT]))
        foot_l = leg_l - q(ANKLE_ROLL_L)
        pl.link("torso", r.torso, B.TORSO_WIDTH_M, torso, centre, collide=True,
                com_across_m=r.torso_com_left_m)
        for s, sx in (("r", -1), ("l", +1)):
            shoulder = _add(centre, _rot(torso, sx * B.SHOULDER_HALF_WIDTH_M, B.SHOULDER_ABOVE_HIP_M))
            roll = q(SHOULDER_ROLL_R if s == "r" else SHOULDER_ROLL_L)
            pl.link(f"arm_{s}", r.arm, 0.03, torso + roll, shoulder, -1)
        leg_kg = r.thigh.mass_kg + r.shank.mass_kg   # the one-piece leg of this plane
        pl.link("leg_r", Link(leg_kg, lengths[RIGHT], lengths[RIGHT] / 2), 0.035, leg_r, hip_r, -1)
        pl.link("leg_l", Link(leg_kg, lengths[LEFT], lengths[LEFT] / 2), 0.035, leg_l, hip_l, -1)
        half = B.FOOT_WIDTH_M / 2
        pl.sole_half_m = half
        pl.feet = (pl.foot("foot_r", foot_r, ankle_r, half), pl.foot("foot_l", foot_l, ankle_l, half))
        for s, sx in (("r", -1), ("l", +1)):
            pl.pivot("torso", f"arm_{s}", (sx * B.SHOULDER_HALF_WIDTH_M, B.SHOULDER_ABOVE_HIP_M), (0, 0))
            pl.pivot("torso", f"leg_{s}", (sx * B.HIP_HALF_WIDTH_M, 0), (0, 0))
        self._lateral_lengths = list(lengths)
        self._lateral_ankles = [
            pl.pivot("leg_r", "foot_r", (0, -lengths[RIGHT]), (0, 0)),
            pl.pivot("leg_l", "foot_l", (0, -lengths[LEFT]), (0, 0)),
        ]
        self._lateral_ankle_anchors = [PB.PivotAnchor(j) for j in self._lateral_ankles]
        for j in B.SERVO_JOINTS:
            if j.plane == "lateral":
                pl.servo(j, pose[j.index])
        pl.finish()

    # ---- the per-cycle interface ----
    def set_goals(self, goals: list[int] | tuple[int, ...]) -> None:
        """18 goal positions (AX-12 counts), servo ID order. Only changed goals touch pymunk."""
        if len(goals) != P.ROBOT_SERVO_COUNT:
            raise ValueError(f"expected {P.ROBOT_SERVO_COUNT} goal positions, got {len(goals)}")
        old, goals = self.goals, list(goals)
        if old == goals:
            return  # the virtual robot sends one goal set a cycle, the same for a whole phase
        if self._c is not None:     # the loop below in one C call (sim2d_set_goals)
            bad = self._c.set_goals(goals)
            if bad >= 0:
                raise ValueError(f"goal position of servo {bad + 1} out of 0..1023: {goals[bad]}")
            self.goals = goals
            return
        setters = self._servo_goal_setters
        for i, g in enumerate(goals):
            if g != old[i]:
                if not 0 <= g <= 1023:
                    raise ValueError(f"goal position of servo {i + 1} out of 0..1023: {g}")
                for set_goal in setters[i]:
                    set_goal(i, g)
        self.goals = goals

    def step_control_period(self) -> None:
        """Advance both planes one control period (physics.substeps steps) and read the foot
        boards' registers at its end."""
        noisy = self._noise_scale_mN is not None
        if noisy:
            self.rng.standard_normal(out=self._noise_z[0])
        if self._c is not None:
            self._registers = self._c.period()
            self.sag._state = self.lat._state = None  # the C path refilled the buffers
        else:
            self._period_python()
            self._registers = self._registers_python(
                (self._noise_scale_mN * self._noise_z[0]).tolist() if noisy else None)
        self._note_unmodelled_periods(1)
        self.cycles += 1

    def walk_cycles(self, goals: list[int] | tuple[int, ...], cycles: int,
                    stop_at_fall: bool = True) -> tuple[tuple, int]:
        """control_cycle(self, goals) up to `cycles` times, stopping after the first cycle whose
        registers show a fall (unless stop_at_fall is False: a settle in the stand pose runs
        its cycles whatever happens): (registers, cycles run). The same run as those calls,
        bit for bit, noise draws included; on the C path the whole loop is one call."""
        if self._c is None:
            return _walk_cycle_by_cycle(self, goals, cycles, stop_at_fall)
        self.set_goals(goals)
        noisy = self._noise_scale_mN is not None
        if cycles > len(self._noise_z):
            self._noise_z = np.zeros((cycles, 8))
            self._c.read_noise_from(self._noise_z)
        if noisy:
            bits = self.rng.bit_generator
            before = bits.state
            self.rng.standard_normal(out=self._noise_z[:cycles])
        ran = self._c.walk(cycles, stop_at_fall)
        if noisy and ran < cycles:   # a fall: leave the generator where `ran` periods leave it
            bits.state = before
            self.rng.standard_normal(out=self._noise_z[:ran])
        self._registers = self._c.registers()
        self.sag._state = self.lat._state = None
        self._note_unmodelled_periods(ran)
        self.cycles += ran
        return self._registers, ran

    def walk_fixed(self, walk: hotpath.FixedWalk, fill_goals) -> None:
        """Run walk (begun by the env) to its end on the C path: walk_cycles phase after
        phase, bit for bit, noise draws included. fill_goals(slot) sets the goals of a slot
        the walk meets empty. Afterwards the model is where those walk_cycles calls leave it."""
        w, lib = walk.w, walk.lib
        noisy = self._noise_scale_mN is not None
        w.noisy, w.noise_next, w.noise_rows = int(noisy), 0, 0
        if not noisy:
            walk.noise[:] = 0.0     # z = 0, as this model's own buffer (a noisy robot's walk left draws)
        bits, chunk_start = self.rng.bit_generator, None
        try:
            while True:
                status = walk.run(self._c)
                if status == lib.SIM2D_NEED_NOISE:     # the rows of the next phases, as walk_cycles draws them
                    chunk_start = bits.state
                    self.rng.standard_normal(out=walk.noise[:w.noise_want])
                    w.noise_next, w.noise_rows = 0, w.noise_want
                elif status == lib.SIM2D_NEED_GOALS:
                    fill_goals(w.miss_slot)
                elif status == lib.SIM2D_BAD_GOAL:
                    raise ValueError(f"goal positions out of 0..1023: {walk.slot_goals[w.miss_slot].tolist()}")
                else:
                    break
        finally:
            self._after_fixed_walk(walk, chunk_start)

    def _after_fixed_walk(self, walk: hotpath.FixedWalk, chunk_start) -> None:
        """Leave the model where walk_cycles, phase after phase, leaves it: the generator, the
        goals, the unmodelled servos' notes, the cycles and registers."""
        w = walk.w
        if w.noisy and w.noise_next < w.noise_rows:  # ended within the rows drawn: as a fall leaves it
            self.rng.bit_generator.state = chunk_start
            self.rng.standard_normal(out=walk.noise[:w.noise_next])
        for goals, ran in zip(walk.step_goals[:w.steps].tolist(), walk.records[1, :w.steps].tolist()):
            if goals != self.goals:     # set_goals' rule: a new list only when the goals change
                self.goals = goals
            self._note_unmodelled_periods(ran)
            self.cycles += ran
        self._registers = self._c.registers()
        self.sag._state = self.lat._state = None

    def _note_unmodelled_periods(self, periods: int) -> None:
        """The unmodelled servos (no body in either plane) move toward their goals at the
        AX-12's no-load speed, one step per control period: noted here, moved when someone
        reads them (present_unmodelled), since only the virtual robot's bus does. set_goals
        replaces self.goals rather than changing it, so the noted list is the goals they had."""
        pending = self._unmodelled_pending
        if pending and pending[-1][0] is self.goals:
            pending[-1][1] += periods
        else:
            pending.append([self.goals, periods])

    @property
    def present_unmodelled(self) -> dict[int, float]:
        """Present position (counts, float) of each unmodelled servo."""
        step = _UNMODELLED_COUNTS_PER_PERIOD
        pres = self._present_unmodelled
        for goals, periods in self._unmodelled_pending:
            for i in B.UNMODELLED_SERVOS:
                p, g = pres[i], goals[i]
                for _ in range(periods):
                    if p == g:
                        break
                    p = g if abs(g - p) <= step else (p + step if g > p else p - step)
                pres[i] = p
        self._unmodelled_pending.clear()
        return pres

    def _period_python(self) -> None:
        """Couple the lateral legs to the sagittal ones, step both planes, read them."""
        lengths = self._lateral_lengths
        for side in (RIGHT, LEFT):
            length = self.leg_length_m(side)
            if abs(length - lengths[side]) > 1e-5:  # skip sub-0.01 mm changes
                lengths[side] = length
                self._lateral_ankle_anchors[side].set((0.0, -length))
        sag, lat = self.sag.batched, self.lat.batched
        dt = self.physics.physics_dt_s
        for _ in range(self.physics.substeps):
            sag.step(dt)
            lat.step(dt)
        self.sag.read_state()
        self.lat.read_state()

    def corner_forces_mN(self) -> list[float]:
        """f1..f4 of the right foot then the left (mN, noise-free): see the module docstring."""
        lat_load, lat_plus = self.lat.sole_loads()
        sag_load, sag_toe = self.sag.sole_loads()
        out = []
        for side in (RIGHT, LEFT):
            # each plane carries the robot's full weight: the foot's load is the mean of the two
            # planes' estimates of it (docs/sim2d.md, 'Virtual force sensors')
            n = 0.5 * (lat_load[side] + sag_load[side]) * 1000.0
            px = lat_plus[side] / lat_load[side] if lat_load[side] > 0 else 0.5
            py = sag_toe[side] / sag_load[side] if sag_load[side] > 0 else 0.5
            toe, heel = n * py, n * (1.0 - py)
            out += [toe * (1.0 - px), toe * px, heel * (1.0 - px), heel * px]
        return out

    def foot_registers(self) -> tuple[list[int], list[int], list[int]]:
        """What the foot boards serve: forces f1..f4 right then left (int mN, 0..65535),
        sole pitch (+ toe up) and roll (+ +x side up) of (right, left) in int cdeg, as of the
        end of the last control period."""
        return self._registers

    def _registers_python(self, noise: list[float] | None):
        forces = self.corner_forces_mN()
        if noise is not None:
            forces = [f + e for f, e in zip(forces, noise)]
        sensors = self.robot.sensors
        if any(s.gain != 1.0 or s.offset_mN for s in sensors):  # as _sensors.c: gain, then offset
            forces = [f * s.gain + s.offset_mN for f, s in zip(forces, sensors)]
        q = self.robot.force_quantum_mN
        sat = P.BUS_FORCE_SATURATED_MN
        if q == 1:
            mN = [0 if f <= 0 else (sat if f >= sat else int(f + 0.5)) for f in forces]
        else:
            mN = [0 if f <= 0 else min(sat, int(f / q + 0.5) * q) for f in forces]
        off = self.terrain.pitch_offset_rad()
        ss, ls = self.sag.state, self.lat.state
        (sr, sl), (lr, ll) = self.sag._foot_rows, self.lat._foot_rows
        pitch = [_cdeg(ss[sr] + off), _cdeg(ss[sl] + off)]
        roll = [_cdeg(ls[lr]), _cdeg(ls[ll])]
        return mN, pitch, roll

    def present_positions(self) -> list[int]:
        """Present position of the 18 servos (counts) as the AX-12s report them."""
        out = [0] * P.ROBOT_SERVO_COUNT
        for plane in (self.sag, self.lat):
            for i, (joint, _) in plane.servos.items():
                a = plane.bodies[joint.child].angle - plane.bodies[joint.parent].angle
                out[i] = min(1023, max(0, present_count(self.robot, joint, a)))
        for i, p in self.present_unmodelled.items():
            out[i] = int(round(p))
        return out

    def apply_torso_impulse(self, sagittal_Ns: float, lateral_Ns: float) -> None:
        """A push (sim2d.disturbances.Push): an impulse on the torso at its centre of mass, in each
        plane its component, horizontal along the terrain (sagittal + forward, lateral + to the
        robot's left); each plane's torso velocity changes by it over the torso's mass at once,
        and the joints and contacts share it out in the next physics step."""
        for plane, j in ((self.sag, sagittal_Ns), (self.lat, lateral_Ns)):
            if j:
                torso = plane.bodies["torso"]
                torso.apply_impulse_at_world_point((float(j), 0.0), torso.local_to_world(torso.center_of_gravity))

    @property
    def distance_m(self) -> float:
        """Forward progress of the torso along the terrain since the model was built."""
        return self.sag.bodies["torso"].position.x - self.start_x_m

    @property
    def board_stage(self) -> int:
        return self.terrain.true_stage()

    def torso_pitch_roll_rad(self) -> tuple[float, float]:
        return self.sag.bodies["torso"].angle + self.terrain.pitch_offset_rad(), self.lat.bodies["torso"].angle

    @property
    def accelerated(self) -> bool:
        """True when step_control_period() runs through the C hot path (sim2d.hotpath)."""
        return self._c is not None

    def _c_hot_path(self) -> hotpath.CHotPath:
        planes = [(pl.batched, pl._foot_rows, pl._foot_id_pair, pl.sole_half_m)
                  for pl in (self.sag, self.lat)]
        servos = [[(pl._goal_setters[i], pl.servos[i][0].sign, self.robot.servos[i].offset_counts)
                   for pl in (self.sag, self.lat) if i in pl.servos] for i in range(P.ROBOT_SERVO_COUNT)]
        return hotpath.CHotPath(planes, self._lateral_ankle_anchors, self._lateral_lengths,
                                self._leg_rows, self.robot, self._noise_z, self.terrain.pitch_offset_rad(),
                                self.physics.substeps, self.physics.physics_dt_s, _CDEG_PER_RAD,
                                servos, self.goals, B.CENTRE_COUNT, B.RAD_PER_COUNT)


def control_cycle(model: BipedModel, goals: list[int] | tuple[int, ...]):
    """ONE control cycle as both the env and the virtual robot run it: set the 18 goals,
    advance one control period, read the foot boards. Returns (forces8_mN, pitch2, roll2)."""
    model.set_goals(goals)
    model.step_control_period()
    return model.foot_registers()


def fallen_by_registers(forces_mN, pitch_cdeg, roll_cdeg) -> bool:
    """Exactly bipedq_core.chain.perceive(...).fallen, cheaper: asked after every control cycle
    (_sensors.c's fallen() is the same rule). Eq. 2 keeps the ZMP of a loaded foot on its
    sole, so a fall is an unloaded support foot or a tilted one."""
    right = forces_mN[0] + forces_mN[1] + forces_mN[2] + forces_mN[3]
    left = forces_mN[4] + forces_mN[5] + forces_mN[6] + forces_mN[7]
    foot, load = (1, left) if left > right else (0, right)
    if load < P.STATE_MIN_SUPPORT_LOAD_MN:
        return True
    return abs(pitch_cdeg[foot]) > P.STATE_FALL_TILT_CDEG or abs(roll_cdeg[foot]) > P.STATE_FALL_TILT_CDEG


def walk_cycles(model, goals: list[int] | tuple[int, ...], cycles: int) -> tuple[tuple, int]:
    """One gait phase: control_cycle(model, goals) up to `cycles` times, stopping after the
    first cycle whose registers show a fall. (registers, cycles run). A BipedModel runs it
    through BipedModel.walk_cycles (one C call); any model with the control_cycle interface
    (sim3d's too) one control_cycle at a time."""
    if isinstance(model, BipedModel):
        return model.walk_cycles(goals, cycles)
    return _walk_cycle_by_cycle(model, goals, cycles)


def hold_cycles(model, goals: list[int] | tuple[int, ...], cycles: int):
    """control_cycle(model, goals) `cycles` times whatever the registers show (a settle in
    the stand pose): the last cycle's registers. One C call on a BipedModel."""
    if isinstance(model, BipedModel):
        return model.walk_cycles(goals, cycles, stop_at_fall=False)[0]
    return _walk_cycle_by_cycle(model, goals, cycles, stop_at_fall=False)[0]


def _walk_cycle_by_cycle(model, goals, cycles: int, stop_at_fall: bool = True) -> tuple[tuple, int]:
    registers, ran = None, 0
    while ran < cycles:
        registers = control_cycle(model, goals)
        ran += 1
        if stop_at_fall and fallen_by_registers(*registers):
            break
    return registers, ran
