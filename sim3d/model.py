"""Bioloid3D: the MuJoCo Bioloid behind sim2d.model.BipedModel's per-cycle interface.

set_goals(18 counts) -> step_control_period() (10 ms) -> foot_registers() (forces f1..f4 right
then left in mN, sole pitch and roll of (right, left) in cdeg, exactly sim2d's convention).

## The AX-12A as sim3d models it (ROBOTIS e-manual, AX-12A; profile [body] servo_*)
Each physics step (1/300 s, sim3d.mjcf.TIMESTEP_S) every servo reads its position as the AX-12 does, in whole counts
(0.29 deg, its calibration offset included), and drives the torque its compliance curve gives
for the whole-count error to its goal (sim3d.mjcf.servo_torque_table, one vectorised lookup):
- no torque within the compliance margin (1 count); past it, the punch (32/1023 of full) rising
  linearly to the stall torque over the compliance slope (32 counts, 9.4 deg): about
  1.5 N m / 0.164 rad = 9.2 N m/rad, limited to +/-1.5 N m;
- the torque-speed line: the hinge's damping is stall torque / no-load speed (0.24 N m s/rad,
  the DC motor's back-EMF), so the torque left at speed w is 1.5 (1 - w / 59 rpm);
- backlash: half the gear play widens the margin (a dead band: the pot is on the output shaft);
- armature (reflected rotor inertia) and gear friction on the hinge: profile [body], sourced;
- command latency: a goal acts servo_latency_us (1 ms) after it is set; the physics step it
  arrives in drives the time-weighted mean of the old and new torques.
Not modelled: the torque limit register, temperature and voltage sag (RobotParams' stall
torque scale stands in for a low battery); the servo's own loop rate (sim3d's is 300 Hz).

## RobotParams: what sim3d takes from it (its differences from sim2d.robot.NOMINAL)
Mapped: link masses and lengths of torso, arm, thigh, shank, foot as ratios to NOMINAL's
(applied to the [body] links that make up each: torso + hip-yaw links; shoulder link, upper arm,
forearm; hip-roll link + thigh; shank; ankle link + foot), the torso's com_m ratio; torso COM
offsets (added); per servo offset_counts and backlash_counts (added), stall torque and no-load
speed (ratios), damping_nm_s_rad (added to the back-EMF damping), error_left_per_s as a
stiffness ratio ln(x)/ln(x_nominal) of the gain (the same relative softness); sole.friction and
floor.friction (ratios of sim3d's own sole friction); floor tilt (gravity), unevenness,
bump_spacing_m and bumps_seed (a height field through sim2d's bump points); sensors' gain,
offset, noise and the quantum (directly, as sim2d: reading = gain * (force + noise) + offset).
Ignored, with reason: velocity_kept_per_s (sim2d's stand-in for the dissipation its rigid model
lacks; sim3d has the servos' own damping and friction), sole.toe_heel_rise_m / edge_rise_m and
sole.ankle_error_left_per_s (sim2d's stand-ins for the rubber sole; sim3d's sole is four pads),
the com_m of the limbs (sim3d puts each limb's COM at its box centre); the links' widths and
inertias are sim3d's own boxes.
"""
from __future__ import annotations

import dataclasses
import functools
import glob
import math
import os
import time
from pathlib import Path

import mujoco
import numpy as np

from bipedq_core import chain
from bipedq_core import profile as P
from sim2d._accel import build_dir, build_library
from sim2d.robot import NOMINAL, RobotParams

from . import mjcf as X
from . import terrain as T
from .body import CENTRE_COUNT, NOMINAL_BODY, RAD_PER_COUNT, Body3D, Sim3dError

CONTROL_PERIOD_S = P.ROBOT_CONTROL_PERIOD_MS / 1000.0
SUBSTEPS = round(CONTROL_PERIOD_S / X.TIMESTEP_S)
_CDEG_PER_RAD = 18000.0 / math.pi
_SAT = P.BUS_FORCE_SATURATED_MN


# ---- the servo bank's physics steps and the foot boards in C (optional, bit-identical) ----
# The Python path's servo torques (four numpy calls on 18 servos per physics step), mj_step calls
# and foot-board arithmetic were about a quarter of a control period's time; the same arithmetic
# in C (no FMA contraction, so the same doubles; libm's asin, as Python's math.asin), calling
# MuJoCo's own mj_step, takes a fraction of that. Built once with
# the system C compiler into the user's cache and loaded with cffi, as sim2d's hot path is;
# without a compiler, cffi or MuJoCo's shared library (or with SIM3D_PURE_PYTHON=1) the Python
# path runs, with the same results (sim3d/tests/test_sim3d_model.py compares them bit for bit).
# MuJoCo's warnings (an unstable step, a full contact buffer) are the same on both paths; a fatal
# mju_error inside the C steps, which the bindings would raise as mujoco.FatalError, ends the
# process instead (none arises in this model's steps).
_SERVO_STEPS_C = Path(__file__).with_name("_servos.c")
_SERVO_STEPS_H = _SERVO_STEPS_C.with_name("_servos.h")   # the C declarations, also the cffi cdef


@functools.lru_cache(maxsize=1)
def _servo_steps():
    """(ffi, lib, mj_step) of the C servo steps, or None for the Python path."""
    if os.environ.get("SIM3D_PURE_PYTHON") == "1":
        return None
    try:
        import cffi
        here = os.path.dirname(mujoco.__file__)
        libmujoco = sorted(glob.glob(os.path.join(here, "libmujoco.so*")) + glob.glob(os.path.join(here, "libmujoco*.dylib")))
        path = build_library(_SERVO_STEPS_C, _SERVO_STEPS_H, "sim3d_servos",
                             build_dir("bipedq-sim3d", "SIM3D_BUILD_DIR"))
        if path is None or not libmujoco:
            return None
        ffi = cffi.FFI()
        ffi.cdef(_SERVO_STEPS_H.read_text() + "void mj_step(const void *m, void *d);")
        mj = ffi.dlopen(libmujoco[0])   # the library the bindings loaded: the same mj_step
        return ffi, ffi.dlopen(str(path)), mj.mj_step
    except Exception:  # any build or load problem: the Python path is always there
        return None


def robot3d(robot: RobotParams = NOMINAL, body: Body3D = NOMINAL_BODY) -> X.Robot3D:
    """This robot's differences from the nominal one, applied to sim3d's own nominal body."""
    n = NOMINAL
    mass = {k: getattr(robot, k).mass_kg / getattr(n, k).mass_kg for k in ("torso", "arm", "thigh", "shank", "foot")}
    length = {k: getattr(robot, k).length_m / getattr(n, k).length_m for k in ("torso", "arm", "thigh", "shank", "foot")}
    b = dataclasses.replace(
        body,
        torso_mass_kg=body.torso_mass_kg * mass["torso"],
        hip_yaw_link_mass_kg=body.hip_yaw_link_mass_kg * mass["torso"],
        shoulder_link_mass_kg=body.shoulder_link_mass_kg * mass["arm"],
        upper_arm_mass_kg=body.upper_arm_mass_kg * mass["arm"],
        forearm_mass_kg=body.forearm_mass_kg * mass["arm"],
        hip_roll_link_mass_kg=body.hip_roll_link_mass_kg * mass["thigh"],
        thigh_mass_kg=body.thigh_mass_kg * mass["thigh"],
        shank_mass_kg=body.shank_mass_kg * mass["shank"],
        ankle_link_mass_kg=body.ankle_link_mass_kg * mass["foot"],
        foot_mass_kg=body.foot_mass_kg * mass["foot"],
        thigh_length_m=body.thigh_length_m * length["thigh"],
        shank_length_m=body.shank_length_m * length["shank"],
        ankle_height_m=body.ankle_height_m * length["foot"],
        upper_arm_length_m=body.upper_arm_length_m * length["arm"],
        forearm_length_m=body.forearm_length_m * length["arm"],
        shoulder_above_hip_m=body.shoulder_above_hip_m * length["torso"],
        torso_com_above_hip_m=body.torso_com_above_hip_m * robot.torso.com_m / n.torso.com_m,
    )
    servos, nominal = robot.servos, n.servos
    softness = [math.log(s.error_left_per_s) / math.log(m.error_left_per_s) for s, m in zip(servos, nominal)]
    friction = body.sole_friction * robot.sole.friction / n.sole.friction * robot.floor.friction / n.floor.friction
    bumps = None
    if robot.floor.unevenness_m > 0:
        x0, heights = T.bump_heights_m(robot.floor)
        bumps = (x0, robot.floor.bump_spacing_m, heights)
    return X.Robot3D(
        body=b,
        stall_torque_nm=tuple(body.servo_stall_torque_nm * s.stall_torque_nm / m.stall_torque_nm for s, m in zip(servos, nominal)),
        no_load_speed_rad_s=tuple(body.servo_no_load_speed_rad_s * s.no_load_speed_rad_s / m.no_load_speed_rad_s
                                  for s, m in zip(servos, nominal)),
        gain_scale=tuple(softness),
        extra_damping_nm_s_rad=tuple(s.damping_nm_s_rad for s in servos),
        backlash_counts=tuple(body.servo_backlash_counts + s.backlash_counts for s in servos),
        friction=friction,
        torso_com_offset_m=(robot.torso_com_forward_m, robot.torso_com_left_m),
        gravity_m_s2=tuple(T.gravity_m_s2(robot.floor.tilt_deg)),
        floor_bumps=bumps,
    )


# ---- ground changes (sim2d.disturbances.GroundChange) as floor boxes ----
# With ground changes the floor the robot walks on is a row of static boxes along the walk, one
# per piece of sim2d.terrain.surface_profile (the same profile as sim2d's floor, the bumps of an
# uneven floor included, which then are boxes too rather than the height field): a step's riser
# is the end face of the higher box, a slope's piece a tilted box, a friction patch a box whose
# friction rules its pad contacts (priority above the pads'). The boxes stand on the floor plane
# (mjcf's, left as it is), all of it raised so that every box top is at least
# GROUND_CLEARANCE_M above the plane: no pad ever touches two coincident surfaces.
GROUND_BOX_THICKNESS_M = 0.05
GROUND_BOX_HALF_WIDTH_M = 1.0
GROUND_CLEARANCE_M = 0.005
_GROUND_ATTRS = 'contype="1" conaffinity="2"'   # as the floor's: the pads' friction rules


def ground_boxes(r3: X.Robot3D, scene: X.Scene, floor, changes) -> tuple[str, float]:
    """(MJCF geoms of the floor boxes, how far the walking surface is raised above the plane)."""
    from sim2d import terrain as T2
    pieces = T2.surface_profile(floor, changes)
    raise_m = GROUND_CLEARANCE_M - min(0.0, min(min(a[1], b[1]) for a, b, _ in pieces))
    t, mu = GROUND_BOX_THICKNESS_M, r3.friction
    torsion = 2.0 / 3.0 * r3.body.pad_radius_m * mu     # as the pads' own (sim3d.mjcf._leg)
    geoms = []
    for k, ((x0, h0), (x1, h1), scale) in enumerate(pieces):
        if x0 == x1:
            continue    # a step's riser: the end face of the higher box beside it
        angle = math.atan2(h1 - h0, x1 - x0)
        local = T.rot_about_minus_y(angle)
        top = np.array([(x0 + x1) / 2, 0.0, (h0 + h1) / 2 + raise_m])
        centre = scene.origin + scene.rot @ (top - local[:, 2] * t / 2)
        quat = T.quat_of(scene.rot @ local)
        half = (math.hypot(x1 - x0, h1 - h0) / 2, GROUND_BOX_HALF_WIDTH_M, t / 2)
        friction = (f'priority="2" condim="4" friction="{mu * scale:.9g} {torsion * scale:.9g} 0"'
                    if scale != 1.0 else 'friction="0.1 0.005 0.0001"')
        geoms.append(f'<geom name="ground_{k}" type="box" size="{X._f(*half)}" pos="{X._f(*centre)}" '
                     f'quat="{X._f(*quat)}" {_GROUND_ATTRS} {friction} rgba="0.75 0.75 0.7 1"/>')
    return "\n".join(geoms) + "\n", raise_m


def _tilt_cdeg(sin_tilt: float) -> int:
    """A tilt from its sine, in int centidegrees rounded half away from zero (as sim2d's boards)."""
    x = math.asin(-1.0 if sin_tilt < -1.0 else (1.0 if sin_tilt > 1.0 else sin_tilt)) * _CDEG_PER_RAD
    return int(x + 0.5) if x >= 0 else -int(-x + 0.5)


class Bioloid3D:
    """One robot (RobotParams: its differences from the nominal robot) on a terrain, in MuJoCo.
    `rng` (or `seed`) draws the force sensors' noise. latency_s overrides the profile's
    servo_latency_us (the command latency of the servos). accelerated=False runs the servos'
    physics steps in Python even where the C ones are available (the same results). `ground`:
    changes of the floor (sim2d.disturbances.GroundChange) as floor boxes (ground_boxes)."""

    def __init__(self, terrain: str = "flat", seed: int = 0, slope_deg: float | None = None,
                 robot: RobotParams = NOMINAL, pose: tuple[int, ...] | None = None,
                 rng: np.random.Generator | None = None, body: Body3D = NOMINAL_BODY,
                 latency_s: float | None = None, accelerated: bool = True, ground=()):
        slope = T.slope_for(terrain, slope_deg)
        if ground and terrain == "seesaw":
            raise ValueError("ground changes apply to the floor of flat ground and the slopes, not the seesaw's board")
        self.terrain_name = terrain
        self.robot = robot
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        pose = tuple(P.GAIT_STAND_POSE if pose is None else pose)
        self._check_goals(pose)
        self.r3 = robot3d(robot, body)
        self.scene = X.scene_for(terrain, slope)
        if ground:      # the floor as boxes (bumps included): no height field under them
            self.r3 = dataclasses.replace(self.r3, floor_bumps=None)
            boxes, raise_m = ground_boxes(self.r3, self.scene, robot.floor, tuple(ground))
            self.scene.origin = self.scene.origin + self.scene.rot @ np.array([0.0, 0.0, raise_m])
            xml = X.mjcf(self.r3, self.scene)
            if xml.count("<worldbody>\n") != 1:
                raise Sim3dError("sim3d MJCF: no <worldbody> line to add the floor boxes to")
            self.mjcf = xml.replace("<worldbody>\n", "<worldbody>\n" + boxes, 1)
        else:
            self.mjcf = X.mjcf(self.r3, self.scene)
        self.m = X.model_of(self.mjcf)
        self.d = mujoco.MjData(self.m)
        self._index_model()
        self._sensors(robot)
        latency = body.servo_latency_s if latency_s is None else latency_s
        if latency < 0:
            raise ValueError(f"latency_s must be >= 0, got {latency}")
        self._latency_steps = latency / X.TIMESTEP_S
        self._pending: list[tuple[float, np.ndarray]] = []
        self._step = 0
        self.goals = list(pose)
        self._goal_index = self._goal_index_of(pose)
        self._boards = None
        self._c = self._c_servo_steps() if accelerated else None
        self._place(pose)
        self.cycles = 0
        # One control period of contact before anyone looks, so the foot boards serve a
        # standing robot's forces from the first read (as sim2d).
        self.step_control_period()
        self.cycles = 0
        self._start = self._torso_pos().copy()

    # ---- construction ----
    def _index_model(self) -> None:
        m = self.m
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self._root_adr = int(m.jnt_qposadr[jid("root")])
        self._motor_adr = np.array([m.jnt_qposadr[jid(j.name)] for j in X.SERVO_JOINTS])
        self._sign = np.array([j.sign for j in X.SERVO_JOINTS], dtype=float)
        self._offset = np.array([s.offset_counts for s in self.robot.servos], dtype=float)
        # The servo bank in tree order (slot k = servo tree_servo[k]): their joints' qpos is one
        # slice, their actuators are ctrl[0:18] in the same order.
        tree = X.SERVOS_IN_TREE_ORDER
        self._tree_servo = np.array([j.index for j in tree])
        first = int(m.jnt_qposadr[jid(tree[0].name)])
        n = len(tree)
        adr = [int(m.jnt_qposadr[jid(j.name)]) for j in tree]
        acts = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, k) for k in range(m.nu)]
        if adr != list(range(first, first + n)) or acts != [j.name for j in tree]:
            raise Sim3dError("sim3d MJCF: the servo hinges or actuators are not in tree order")
        self._q = self.d.qpos[first:first + n]           # views into MjData: no copies per step
        self._ctrl = self.d.ctrl
        # the AX-12's own reading: counts = round(reading_gain * angle + reading_bias)
        self._reading_gain = (self._sign / RAD_PER_COUNT)[self._tree_servo]
        self._reading_bias = (CENTRE_COUNT - self._offset)[self._tree_servo]
        table = X.servo_torque_table(self.r3)[self._tree_servo]
        self._torque_of_error = table.ravel()
        self._row_start = np.arange(n) * table.shape[1] + X.ERROR_SPAN_COUNTS
        self._pad_of_geom = np.full(m.ngeom, -1, dtype=np.int64)
        for k, (side, pad) in enumerate((s, p) for s in X.SIDES for p in X.PAD_NAMES):
            self._pad_of_geom[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"pad_{side}_{pad}")] = k
        body = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)  # noqa: E731
        self._torso = body("torso")
        self._feet = np.array([body("foot_r"), body("foot_l")])
        self._ankles = np.array([body("ankle_r"), body("ankle_l")])
        self._board_adr = m.jnt_qposadr[jid("board")] if self.terrain_name == "seesaw" else -1
        g = np.array(m.opt.gravity)
        self._up = -g / np.linalg.norm(g)
        self._gravity_vertical = bool(g[0] == 0.0 and g[1] == 0.0)
        # forward along the terrain: the slope's plane; on the seesaw, the floor (as sim2d's x)
        self._forward = self.scene.rot[:, 0] if self.terrain_name != "seesaw" else np.array([1.0, 0.0, 0.0])

    def _sensors(self, robot: RobotParams) -> None:
        s = robot.sensors
        self._gain = np.array([x.gain for x in s])
        self._gain_mN_per_N = self._gain * 1000.0
        self._offset_mN = np.array([x.offset_mN for x in s])
        self._ideal_sensors = bool((self._gain == 1.0).all() and not self._offset_mN.any())
        noise = np.array([x.noise_mN for x in s])
        self._noise_mN = noise if noise.any() else None
        self._quantum = robot.force_quantum_mN

    def _c_servo_steps(self):
        """(lib, struct) of the C servo steps over this model's MjData, or None. The struct's
        goal_index points at self._goal_index (updated in place, never rebound). Also sets
        self._boards: (lib, struct, unpack) of the C foot boards where they apply (a force
        quantum of 1 mN), else None."""
        self._boards = None
        hot = _servo_steps()
        if hot is None:
            return None
        ffi, lib, mj_step = hot
        ptr = lambda a: ffi.cast("double *", a.ctypes.data)  # noqa: E731
        if self._quantum == 1:
            b = ffi.new("sim3d_boards *")
            self._noise_c = np.zeros(8)
            b.sd, b.gain_mN_per_N, b.offset_mN = ptr(self.d.sensordata), ptr(self._gain_mN_per_N), ptr(self._offset_mN)
            b.gain, b.noise = ptr(self._gain), ptr(self._noise_c)
            b.noisy, b.vertical = self._noise_mN is not None, self._gravity_vertical
            b.ideal = self._ideal_sensors and not b.noisy
            b.saturated_mN, b.cdeg_per_rad = _SAT, _CDEG_PER_RAD
            self._boards = lib, b, ffi.unpack
        s = ffi.new("sim3d_servos *")
        s.step, s.m, s.d = mj_step, ffi.cast("void *", self.m._address), ffi.cast("void *", self.d._address)
        s.q, s.torque = ptr(self._q), ptr(self._ctrl)
        s.gain, s.goal_index = ptr(self._reading_gain), ptr(self._goal_index)
        s.table, s.table_size = ptr(self._torque_of_error), self._torque_of_error.size
        s.n = len(self._q)
        return lib, s

    def _angles_of(self, goals) -> np.ndarray:
        """The joint angles these goals turn the servos to (calibration offsets included)."""
        return self._sign * (np.asarray(goals, dtype=float) + self._offset - CENTRE_COUNT) * RAD_PER_COUNT

    def _goal_index_of(self, goals) -> np.ndarray:
        """Per tree slot, where its error row is entered for these goals: the torque table's index
        is floor(this - reading_gain * angle), i.e. the row at the rounded error goal - reading."""
        return self._row_start + np.asarray(goals, dtype=float)[self._tree_servo] - self._reading_bias + 0.5

    def _servo_torques(self, goal_index: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Each servo's torque now (tree order): its compliance curve at its whole-count error."""
        index = (goal_index - self._q * self._reading_gain).astype(np.intp)
        return self._torque_of_error.take(index, out=out, mode="clip")

    def _place(self, pose) -> None:
        """The robot in `pose`, its lowest pad on the surface under it, its ankles over the
        start point; servos holding the pose."""
        m, d = self.m, self.d
        d.qpos[:] = m.qpos0
        d.qpos[self._motor_adr] = self._angles_of(pose)
        if self._board_adr >= 0:
            d.qpos[self._board_adr] = T.SEESAW_REST_RAD
        root = self._root_adr
        d.qpos[root:root + 3] = 0.0
        d.qpos[root + 3:root + 7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_kinematics(m, d)
        pads = self._pad_of_geom >= 0
        lowest = float((d.geom_xpos[pads, 2] - m.geom_size[pads, 0]).min())
        ankles = d.xpos[self._ankles].mean(axis=0)
        local = np.array([-ankles[0], -ankles[1], -lowest])
        d.qpos[root:root + 3] = self.scene.origin + self.scene.rot @ local
        d.qpos[root + 3:root + 7] = T.quat_of(self.scene.rot)
        mujoco.mj_forward(m, d)

    # ---- the per-cycle interface ----
    @staticmethod
    def _check_goals(goals) -> None:
        if len(goals) != P.ROBOT_SERVO_COUNT:
            raise ValueError(f"expected {P.ROBOT_SERVO_COUNT} goal positions, got {len(goals)}")
        for i, g in enumerate(goals):
            if not 0 <= g <= 1023:
                raise ValueError(f"goal position of servo {i + 1} out of 0..1023: {g}")

    def set_goals(self, goals) -> None:
        """18 goal positions (AX-12 counts), servo ID order; they act after the command latency."""
        if list(goals) == self.goals:
            return  # the env holds one goal set for a whole phase
        self._check_goals(goals)
        self.goals = list(goals)
        self._pending.append((self._step + self._latency_steps, self._goal_index_of(goals)))

    def step_control_period(self) -> None:
        """Advance one control period (SUBSTEPS physics steps, the servos' torques computed at
        the start of each) and read the foot boards."""
        m, d, pending, ctrl, c = self.m, self.d, self._pending, self._ctrl, self._c
        if c is not None and not pending:  # the usual period: no goal arrives, all of it in C
            c[0].sim3d_servo_steps(c[1], SUBSTEPS)
        else:
            q, gain, torque_of_error, intp = self._q, self._reading_gain, self._torque_of_error, np.intp
            for now in range(self._step, self._step + SUBSTEPS):
                if pending and pending[0][0] < now + 1:  # a goal arrives within this step
                    torque = self._servo_torques(self._goal_index)
                    while pending and pending[0][0] < now + 1:
                        due, goal_index = pending.pop(0)
                        late = max(0.0, due - now)
                        torque = late * torque + (1.0 - late) * self._servo_torques(goal_index)
                        self._goal_index[:] = goal_index   # in place: the C steps read it
                    ctrl[:] = torque
                    mujoco.mj_step(m, d)
                elif c is not None:
                    c[0].sim3d_servo_steps(c[1], 1)
                else:  # _servo_torques, inlined: this line runs 300 times per simulated second
                    torque_of_error.take((self._goal_index - q * gain).astype(intp), out=ctrl, mode="clip")
                    mujoco.mj_step(m, d)
        self._step += SUBSTEPS
        self.cycles += 1
        noise = None if self._noise_mN is None else self.rng.normal(0.0, self._noise_mN)
        self._registers = self._read_registers(noise)

    def pad_forces_N(self) -> np.ndarray:
        """Normal force on each pad (right f1..f4, left f1..f4), N: the pads' touch sensors
        (MuJoCo sums the normal forces of the contacts at each pad) at the last physics step."""
        return self.d.sensordata[:8]

    def _read_registers(self, noise):
        if self._boards is not None:
            lib, b, unpack = self._boards
            if noise is not None:
                self._noise_c[:] = noise
            lib.sim3d_read_boards(b)
            if b.vertical:
                return unpack(b.mN, 8), unpack(b.pitch, 2), unpack(b.roll, 2)
            fr, lr, fl, ll = (self.d.sensordata[8:20].reshape(4, 3) @ self._up).tolist()
            return unpack(b.mN, 8), [_tilt_cdeg(fr), _tilt_cdeg(fl)], [_tilt_cdeg(lr), _tilt_cdeg(ll)]
        sd = self.d.sensordata
        if self._ideal_sensors and noise is None:
            forces = (sd[:8] * 1000.0).tolist()
        else:
            forces = sd[:8] * self._gain_mN_per_N + self._offset_mN
            if noise is not None:
                forces += noise * self._gain
            forces = forces.tolist()
        q = self._quantum
        if q == 1:
            mN = [0 if f <= 0 else (_SAT if f >= _SAT else int(f + 0.5)) for f in forces]
        else:
            mN = [0 if f <= 0 else min(_SAT, int(f / q + 0.5) * q) for f in forces]
        # gravity's up along each foot's forward (pitch) and left (roll) axes (frame axis sensors)
        if self._gravity_vertical:
            fr, lr, fl, ll = sd[10:20:3].tolist()
        else:
            fr, lr, fl, ll = (sd[8:20].reshape(4, 3) @ self._up).tolist()
        return mN, [_tilt_cdeg(fr), _tilt_cdeg(fl)], [_tilt_cdeg(lr), _tilt_cdeg(ll)]

    def foot_registers(self) -> tuple[list[int], list[int], list[int]]:
        """What the foot boards serve: forces f1..f4 right then left (int mN, 0..65535), sole
        pitch (+ toe up) and roll (+ +x side up) of (right, left) in int cdeg."""
        return self._registers

    def joint_angles_rad(self) -> np.ndarray:
        """Each servo's joint angle (servo ID order), rad, sim2d's convention."""
        out = np.empty(len(self._tree_servo))
        out[self._tree_servo] = self._q
        return out

    def present_positions(self) -> list[int]:
        """Present position of the 18 servos (counts) as the AX-12s read and report it (their
        calibration offsets included): what their position loops act on."""
        out = np.empty(len(self._tree_servo))
        out[self._tree_servo] = np.floor(self._q * self._reading_gain + self._reading_bias + 0.5)
        return np.clip(out, 0, P.SERVOS_POSITION_COUNTS - 1).astype(int).tolist()

    def _torso_pos(self) -> np.ndarray:
        return self.d.xpos[self._torso]

    def apply_torso_impulse(self, sagittal_Ns: float, lateral_Ns: float) -> None:
        """A push (sim2d.disturbances.Push): an impulse p on the torso at its centre of mass,
        horizontal along the terrain (sagittal + forward, lateral + to the robot's left), applied
        at once between two control periods as sim2d applies it: the joint velocities change by
        M^-1 J^T p (M the mass matrix, armature included; J the torso's centre-of-mass Jacobian),
        the articulated robot's own response to that impulse, so the robot's momentum changes by
        p. (The free joint's velocity += p / mass would push every link alike, feet included;
        xfrc_applied would need a hook inside the control period's physics steps, run in C.)
        Computed on a scratch MjData at the robot's pose: self.d changes only in qvel."""
        if not (sagittal_Ns or lateral_Ns):
            return
        m = self.m
        p = sagittal_Ns * self._forward + lateral_Ns * np.array([0.0, 1.0, 0.0])
        scratch = mujoco.MjData(m)
        scratch.qpos[:] = self.d.qpos
        mujoco.mj_fwdPosition(m, scratch)
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jacBodyCom(m, scratch, jacp, None, self._torso)
        dq = np.zeros((1, m.nv))
        mujoco.mj_solveM(m, scratch, dq, np.ascontiguousarray((jacp.T @ p).reshape(1, -1)))
        self.d.qvel[:] += dq[0]

    @property
    def distance_m(self) -> float:
        """Forward progress of the torso along the terrain since the model was built."""
        return float((self._torso_pos() - self._start) @ self._forward)

    @property
    def board_stage(self) -> int:
        """The true Fig. 10 stage of the ground under the robot (as sim2d: the board on the
        seesaw, the floor's slope elsewhere)."""
        if self._board_adr >= 0:
            return T.stage_of_angle(float(self.d.qpos[self._board_adr]))
        return T.stage_of_angle(self.scene.slope_rad + math.radians(self.robot.floor.tilt_deg))

    def torso_pitch_roll_rad(self) -> tuple[float, float]:
        """Torso pitch (+ leaning back: its forward axis up, as sim2d's angle) and roll (+ its
        left side up) against true gravity."""
        frame = self.d.xmat[self._torso].reshape(3, 3)
        up = frame.T @ self._up
        return math.asin(max(-1.0, min(1.0, up[0]))), math.asin(max(-1.0, min(1.0, up[1])))

    def heading_rad(self) -> float:
        """The torso's heading about the vertical, + turned to the left (0 at the start)."""
        frame = self.d.xmat[self._torso].reshape(3, 3)
        fwd = self.scene.rot.T @ frame[:, 0]    # in the terrain's frame
        return math.atan2(fwd[1], fwd[0])

    def total_mass_kg(self) -> float:
        return float(self.m.body_mass[self.m.body_rootid == self._torso].sum())


def control_cycle(model: Bioloid3D, goals):
    """ONE control cycle as the env and the virtual robot run it (as sim2d.model.control_cycle)."""
    model.set_goals(goals)
    model.step_control_period()
    return model.foot_registers()


# ---- measurements for the report and `bipedq bench sim` ----
def periods_per_second(terrain: str = "flat", n: int = 2000, robot: RobotParams = NOMINAL,
                       action: int | None = None) -> float:
    """Control periods simulated per CPU second of this process (time.process_time, so other
    load on the machine does not count; x real time = this * CONTROL_PERIOD_S): standing in the
    stand pose, or with `action` walking that paradigm action's constant gait (a fall rebuilds
    the robot, outside the timing)."""
    model = Bioloid3D(terrain, robot=robot)
    clock = chain.GaitClock()
    theta = None if action is None else chain.element_angles_cdeg(action, [0] * len(P.ELEMENTS_NAMES))
    spent = 0.0
    for _ in range(n):
        phase = clock.phase
        if theta is None or phase == 0:
            goals = P.GAIT_STAND_POSE
        else:
            goals = chain.goal_positions(P.GAIT_KEYFRAMES[phase - 1], theta)
        t0 = time.process_time()
        registers = control_cycle(model, goals)
        spent += time.process_time() - t0
        clock.tick()
        if theta is not None and chain.perceive(*registers).fallen:
            model, clock = Bioloid3D(terrain, robot=robot), chain.GaitClock()
    return n / spent


def walk_constant(action: int, terrain: str = "flat", phases: int = 300, robot: RobotParams = NOMINAL,
                  slope_deg: float | None = None, seed: int = 0) -> dict:
    """Walk one paradigm action held constant, as sim2d.env.BioloidEnv steps do: settle in the
    stand pose, then each phase's goals = chain.goal_positions(keyframe, element angles of the
    action, no bias) for its phase_cycles, stopping at perceive().fallen (or, on the seesaw,
    at the board's far end). Returns phases walked (not ending fallen), distance along the
    terrain, fallen, crossed (the seesaw), the torso's heading at the end (deg, + left)."""
    model = Bioloid3D(terrain, seed=seed, slope_deg=slope_deg, robot=robot)
    clock = chain.GaitClock()
    registers = None
    while clock.phase == 0:
        registers = control_cycle(model, P.GAIT_STAND_POSE)
        clock.tick()
    fallen = chain.perceive(*registers).fallen
    theta = chain.element_angles_cdeg(action, [0] * len(P.ELEMENTS_NAMES))
    walked = 0
    while not fallen and walked < phases:
        phase = clock.phase
        goals = chain.goal_positions(P.GAIT_KEYFRAMES[phase - 1], theta)
        for _ in range(clock.phase_cycles[phase - 1]):
            registers = control_cycle(model, goals)
            clock.tick()
            if chain.perceive(*registers).fallen:
                fallen = True
                break
        if not fallen:
            walked += 1
            if terrain == "seesaw" and model.distance_m >= T.SEESAW_FINISH_M:
                break
    crossed = terrain == "seesaw" and not fallen and model.distance_m >= T.SEESAW_FINISH_M
    return {"action": action, "name": P.ACTIONS_NAMES[action], "phases": walked,
            "distance_m": model.distance_m, "fallen": fallen, "crossed": crossed,
            "heading_deg": math.degrees(model.heading_rad()), "cycles": model.cycles}
