"""sim3d.model.Bioloid3D: the interface sim2d's users rely on, its feet, servos and terrains."""
import dataclasses
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from bipedq_core import chain
from bipedq_core import profile as P
from sim2d import terrain as T2
from sim2d.robot import NOMINAL
from sim3d import Sim3dError
from sim3d import mjcf as X
from sim3d.body import NOMINAL_BODY, RAD_PER_COUNT, Body3D
from sim3d.model import Bioloid3D, control_cycle, robot3d

G = 9.81
STAND = list(P.GAIT_STAND_POSE)
SHOULDER_PITCH_R = P.SERVOS_NAMES.index("shoulder_pitch_r")


def stand(model, periods):
    return [control_cycle(model, STAND) for _ in range(periods)]


# ---- the interface ----
def test_a_new_model_serves_a_standing_robot_with_its_cycle_count_at_zero():
    m = Bioloid3D()
    forces, pitch, roll = m.foot_registers()
    assert m.cycles == 0 and m.goals == STAND and m.terrain_name == "flat" and m.robot is NOMINAL
    assert len(forces) == 8 and all(isinstance(f, int) for f in forces)
    assert sum(forces) > 0.9 * 1910 * G and pitch == [0, 0] or max(map(abs, pitch)) < 50
    assert abs(m.distance_m) < 1e-9 and m.board_stage == 1
    assert m.present_positions()[10:14] == STAND[10:14] or max(
        abs(a - b) for a, b in zip(m.present_positions(), STAND)) <= 6


@pytest.mark.parametrize("goals", [[512] * 17, [512] * 17 + [1024], [512] * 17 + [-1]])
def test_bad_goals_are_refused_as_sim2d_refuses_them(goals):
    with pytest.raises(ValueError):
        Bioloid3D().set_goals(goals)


def test_an_unknown_terrain_or_a_slope_off_the_slopes_is_refused():
    with pytest.raises(ValueError, match="unknown terrain"):
        Bioloid3D("ice")
    with pytest.raises(ValueError, match="slope_deg"):
        Bioloid3D("flat", slope_deg=3.0)
    with pytest.raises(ValueError, match="0..15"):
        Bioloid3D("uphill", slope_deg=20.0)


# ---- the feet ----
def _pad_forces_by_mujoco(m: Bioloid3D) -> np.ndarray:
    """Each pad's normal force from MuJoCo's own contact forces (mj_contactForce)."""
    out = np.zeros(8)
    f6 = np.zeros(6)
    for i in range(m.d.ncon):
        c = m.d.contact[i]
        pads = [m._pad_of_geom[g] for g in c.geom if m._pad_of_geom[g] >= 0]
        if pads:
            mujoco.mj_contactForce(m.m, m.d, i, f6)
            out[pads[0]] += f6[0]
    return out


def _foot_normal_force_N(m: Bioloid3D) -> float:
    """Total normal contact force on everything of both feet (any geom of a foot body)."""
    feet = set(m._feet.tolist())
    total, f6 = 0.0, np.zeros(6)
    for i in range(m.d.ncon):
        c = m.d.contact[i]
        if {int(m.m.geom_bodyid[g]) for g in c.geom} & feet:
            mujoco.mj_contactForce(m.m, m.d, i, f6)
            total += f6[0]
    return total


def test_each_pad_reads_the_normal_force_of_its_own_contacts_and_together_all_of_the_soles():
    m = Bioloid3D()
    goals = chain.goal_positions(P.GAIT_KEYFRAMES[0], chain.element_angles_cdeg(4, [0] * 7))
    checked = 0
    for k in range(120):  # standing, then leaning into phase 1: pads loaded unevenly
        control_cycle(m, STAND if k < 40 else goals)
        pads = m.pad_forces_N()
        assert np.allclose(pads, _pad_forces_by_mujoco(m), rtol=1e-9, atol=1e-9)
        assert pads.sum() == pytest.approx(_foot_normal_force_N(m), rel=1e-9, abs=1e-9)
        checked += pads.min() < 0.5 * pads.max()
    assert checked > 10  # the uneven case was exercised
    forces, _, _ = m.foot_registers()
    assert forces == [int(f * 1000 + 0.5) for f in m.pad_forces_N()]


def test_a_standing_robot_weighs_its_mass_on_its_feet_within_one_percent():
    m = Bioloid3D()
    forces = stand(m, 100)[-1][0]
    assert m.total_mass_kg() == pytest.approx(1.91, abs=1e-9)
    assert sum(forces) == pytest.approx(1910 * G, rel=0.01)
    assert sum(forces[:4]) == pytest.approx(sum(forces[4:]), rel=0.05)  # both feet, evenly


def test_sensor_gain_offset_and_quantum_are_applied_to_the_pad_forces():
    robot = NOMINAL.replace("sensors.gain", 1.1).replace("sensors.offset_mN", 50.0)
    robot = robot.replace("force_quantum_mN", 10)
    m = Bioloid3D(robot=robot)
    stand(m, 20)
    raw = m.pad_forces_N() * 1000
    assert m.foot_registers()[0] == [int((f * 1.1 + 50) / 10 + 0.5) * 10 for f in raw]


def test_a_sole_tilted_toe_up_reads_positive_pitch_and_left_side_up_positive_roll():
    up = Bioloid3D("uphill", slope_deg=5.0)
    _, pitch, roll = stand(up, 50)[-1]
    assert all(450 <= p <= 550 for p in pitch) and all(abs(r) < 30 for r in roll)
    down = Bioloid3D("downhill", slope_deg=5.0)
    assert all(-550 <= p <= -450 for p in stand(down, 50)[-1][1])
    leaning = Bioloid3D(robot=NOMINAL.replace("floor.tilt_deg", 2.0))
    assert all(150 <= p <= 250 for p in stand(leaning, 50)[-1][1])


# ---- determinism ----
def test_the_same_seed_and_robot_give_identical_registers():
    robot = NOMINAL.replace("sensors.noise_mN", 30.0).replace("servos.offset_counts", 2)
    runs = []
    for _ in range(2):
        m = Bioloid3D(seed=7, robot=robot)
        regs = stand(m, 30)
        for phase in range(1, 8):
            goals = chain.goal_positions(P.GAIT_KEYFRAMES[phase - 1], chain.element_angles_cdeg(5, [0] * 7))
            regs += [control_cycle(m, goals) for _ in range(P.GAIT_PHASE_CYCLES[phase - 1])]
        runs.append((regs, m.present_positions(), m.distance_m))
    assert runs[0] == runs[1]
    other = Bioloid3D(seed=8, robot=robot)
    assert stand(other, 30) != runs[0][0][:30]  # the seed draws the sensor noise



@pytest.mark.parametrize("terrain, robot", [
    ("flat", NOMINAL),
    ("seesaw", NOMINAL.replace("sensors.noise_mN", 30.0).replace("sensors.gain", 1.05)),
    ("uphill", NOMINAL.replace("floor.tilt_deg", 0.3).replace("servos.offset_counts", 2)),
])
def test_the_c_servo_steps_move_and_read_the_robot_exactly_as_the_python_path(terrain, robot):
    """sim3d.model's optional C path (servo torques, mj_step, foot boards) is the Python path's
    arithmetic: the same registers and the same state to the last bit, goals changing with the
    command latency falling inside and across physics steps."""
    c = Bioloid3D(terrain, seed=3, robot=robot)
    assert c._c is not None, "the C servo steps did not build or load (a C compiler and cffi are installed here)"
    if c._c is None:
        pytest.skip("no C compiler or cffi: the Python path runs alone")
    py = Bioloid3D(terrain, seed=3, robot=robot, accelerated=False)
    theta = chain.element_angles_cdeg(5, [0] * 7)
    for k in range(120):
        goals = chain.goal_positions(P.GAIT_KEYFRAMES[(k // 8) % 7], theta)
        assert control_cycle(c, goals) == control_cycle(py, goals)
    assert np.array_equal(c.d.qpos, py.d.qpos) and np.array_equal(c.d.qvel, py.d.qvel)
    for latency_s in (0.0, 0.0045):     # a goal due at a step's start, and one mid-step
        c, py = Bioloid3D(latency_s=latency_s), Bioloid3D(latency_s=latency_s, accelerated=False)
        for k in range(40):
            goals = chain.goal_positions(P.GAIT_KEYFRAMES[(k // 4) % 7], theta)
            assert control_cycle(c, goals) == control_cycle(py, goals)
        assert np.array_equal(c.d.qpos, py.d.qpos)


# ---- the AX-12A ----
def test_a_servo_follows_a_goal_step_at_no_more_than_its_no_load_speed_and_settles_on_it():
    """The right shoulder (an arm swinging forward) given +200 counts (58.6 deg): the torque
    saturates at the stall torque, the speed stays under 59 rpm (the torque-speed line) and is
    near it mid-swing, so the swing takes at least 200 counts' no-load time, and the arm ends
    within the compliance band of the goal."""
    m = Bioloid3D()
    stand(m, 20)
    goals = list(STAND)
    goals[SHOULDER_PITCH_R] += 200
    dof = m.m.jnt_dofadr[mujoco.mj_name2id(m.m, mujoco.mjtObj.mjOBJ_JOINT, "shoulder_pitch_r")]
    motor = mujoco.mj_name2id(m.m, mujoco.mjtObj.mjOBJ_ACTUATOR, "shoulder_pitch_r")
    no_load = m.r3.no_load_speed_rad_s[SHOULDER_PITCH_R]
    stall = m.r3.stall_torque_nm[SHOULDER_PITCH_R]
    speeds, torques, arrived_s = [], [], None
    for k in range(100):
        control_cycle(m, goals)
        speeds.append(abs(m.d.qvel[dof]))
        torques.append(abs(m.d.actuator_force[motor]))
        if arrived_s is None and abs(m.present_positions()[SHOULDER_PITCH_R] - goals[SHOULDER_PITCH_R]) <= 10:
            arrived_s = (k + 1) * 0.01
    assert max(torques) == pytest.approx(stall, rel=1e-9)       # saturated at the stall torque
    assert 0.7 * no_load < max(speeds) <= 1.02 * no_load         # speed-limited, not torque-limited
    assert arrived_s >= 190 * RAD_PER_COUNT / no_load            # no faster than 59 rpm allows
    assert abs(m.present_positions()[SHOULDER_PITCH_R] - goals[SHOULDER_PITCH_R]) <= 6


def test_the_compliance_curve_is_the_e_manuals_margin_punch_and_slope():
    r = robot3d(NOMINAL, dataclasses.replace(NOMINAL_BODY, servo_backlash_counts=0))  # no play
    table = X.servo_torque_table(r)
    i = SHOULDER_PITCH_R
    torque = lambda e: table[i, e + X.ERROR_SPAN_COUNTS]  # noqa: E731 (sign +1 servo)
    stall = r.stall_torque_nm[i]
    punch = stall * 32 / 1023
    assert torque(0) == torque(1) == torque(-1) == 0.0                 # margin 1: no torque
    assert torque(2) == pytest.approx(punch + (stall - punch) / 32)    # punch, then the slope
    assert torque(17) == pytest.approx(punch + (stall - punch) * 16 / 32)
    assert torque(33) == torque(200) == stall == -torque(-200)         # full past margin + slope
    with_play = X.servo_torque_table(robot3d(NOMINAL.replace("servos.backlash_counts", 1.0)))
    assert with_play[i, 2 + X.ERROR_SPAN_COUNTS] == 0.0               # 2 counts of play: wider band


def test_present_positions_are_whole_counts_of_the_output_angle_with_the_offset_taken_off():
    offsets = [0] * P.ROBOT_SERVO_COUNT
    offsets[SHOULDER_PITCH_R] = 3
    m = Bioloid3D(robot=NOMINAL.replace("servos.offset_counts", offsets))
    stand(m, 50)
    angles = m.joint_angles_rad()
    expected = [int(round(512 + j.sign * a / RAD_PER_COUNT - o)) for j, a, o in zip(X.SERVO_JOINTS, angles, offsets)]
    assert m.present_positions() == expected
    # the horn sits 3 counts off: the arm turns 3 counts further, and reads as the true one does
    true = Bioloid3D()
    stand(true, 50)
    turned_counts = (angles - true.joint_angles_rad())[SHOULDER_PITCH_R] / RAD_PER_COUNT
    assert 2.0 < turned_counts < 4.0
    assert abs(m.present_positions()[SHOULDER_PITCH_R] - true.present_positions()[SHOULDER_PITCH_R]) <= 1


def test_the_same_goals_give_sim2ds_pose_knees_forward_torso_upright():
    m = Bioloid3D()
    stand(m, 50)
    d = m.d
    body = lambda n: d.xpos[mujoco.mj_name2id(m.m, mujoco.mjtObj.mjOBJ_BODY, n)]  # noqa: E731
    for s in X.SIDES:
        knee, hip, ankle = body(f"shank_{s}"), body(f"thigh_{s}"), body(f"ankle_{s}")
        assert knee[0] - hip[0] > 0.02 and knee[0] - ankle[0] > 0.02   # knees bent forward
    assert abs(m.torso_pitch_roll_rad()[0]) < math.radians(3)
    assert body("foot_r")[1] < 0 < body("foot_l")[1]                   # right foot on the right


# ---- terrains ----
@pytest.mark.parametrize("terrain", ["flat", "uphill", "downhill", "seesaw"])
def test_the_stand_pose_stands_for_two_seconds(terrain):
    m = Bioloid3D(terrain)
    for forces, pitch, roll in stand(m, 200):
        assert not chain.perceive(forces, pitch, roll).fallen
    assert abs(m.distance_m) < 0.01


def test_the_seesaw_rests_rising_under_a_robot_on_its_near_half_and_levels_over_the_pivot():
    m = Bioloid3D("seesaw")
    stand(m, 50)
    assert m.board_stage == 0
    assert math.degrees(m.d.qpos[m._board_adr]) == pytest.approx(2.5, abs=0.05)  # on its near end
    pitch = m.foot_registers()[1]
    assert all(chain.seesaw_stage(p) == 0 for p in pitch)
    board = m._board_adr
    dof = m.m.jnt_dofadr[mujoco.mj_name2id(m.m, mujoco.mjtObj.mjOBJ_JOINT, "board")]
    # move the robot over the pivot (its ankles at the pivot): the board levels
    m.d.qpos[m._root_adr] += 0.30 * math.cos(m.d.qpos[board])
    m.d.qvel[dof] = 0.0
    mujoco.mj_forward(m.m, m.d)
    stand(m, 150)
    assert m.board_stage == 1
    assert m.board_stage == chain.seesaw_stage(m.foot_registers()[1][0])


def test_off_the_seesaw_the_stage_is_the_floors_as_in_sim2d():
    assert Bioloid3D("flat").board_stage == 1
    assert Bioloid3D("uphill").board_stage == 0
    assert Bioloid3D("downhill").board_stage == 2


def test_an_uneven_floor_is_sim2ds_bumps_and_the_robot_stands_on_it():
    robot = NOMINAL.replace("floor.unevenness_m", 0.0015).replace("floor.bumps_seed", 11)
    m = Bioloid3D(robot=robot)
    hit = np.zeros(1, dtype=np.int32)
    for x, h in T2._bump_points(robot.floor)[:80]:   # the floor's height at sim2d's bump points
        drop = mujoco.mj_ray(m.m, m.d, np.array([x, 0.3, 0.5]), np.array([0.0, 0.0, -1.0]), None, 1, -1, hit)
        assert 0.5 - drop == pytest.approx(h, abs=1e-6)
        assert mujoco.mj_id2name(m.m, mujoco.mjtObj.mjOBJ_GEOM, hit[0]) == "bumps"
    for regs in stand(m, 100):
        assert not chain.perceive(*regs).fallen


# ---- the robot's differences ----
def test_a_heavier_torso_weighs_more_on_the_feet_by_exactly_its_extra_mass():
    heavy = NOMINAL.replace("torso.mass_kg", NOMINAL.torso.mass_kg * 1.1)
    m = Bioloid3D(robot=heavy)
    extra_kg = 0.1 * (m.r3.body.torso_mass_kg / 1.1 + 2 * m.r3.body.hip_yaw_link_mass_kg / 1.1)
    assert m.total_mass_kg() == pytest.approx(1.91 + extra_kg, rel=1e-9)
    assert sum(stand(m, 100)[-1][0]) == pytest.approx((1.91 + extra_kg) * 1000 * G, rel=0.01)


def test_weaker_servos_give_a_proportionally_lower_torque_limit_and_gain():
    weak = robot3d(NOMINAL.replace("servos.stall_torque_nm", 1.35))
    nominal = robot3d()
    assert weak.stall_torque_nm[0] == pytest.approx(0.9 * nominal.stall_torque_nm[0])
    assert X.servo_gain_nm_rad(weak, 0) == pytest.approx(0.9 * X.servo_gain_nm_rad(nominal, 0))


# ---- bad input ----
def test_a_profile_quantity_missing_is_one_error_naming_it():
    body = {k[len("BODY_"):].lower(): v for k, v in vars(P).items() if k.startswith("BODY_")}
    del body["thigh_mass_g"]
    with pytest.raises(Sim3dError, match=r"robot_profile.toml \[body\] lacks thigh_mass_g"):
        Body3D.from_profile(body)
    body = {k[len("BODY_"):].lower(): v for k, v in vars(P).items() if k.startswith("BODY_")}
    body["torso_box_dmm"] = [600, 1000]
    with pytest.raises(Sim3dError, match="torso_box_dmm"):
        Body3D.from_profile(body)


def test_an_mjcf_that_does_not_compile_is_one_error_naming_what():
    xml = X.mjcf(robot3d(), X.scene_for("flat", 0.0))
    assert X.compile_mjcf(xml).nu == P.ROBOT_SERVO_COUNT
    bad = xml.replace('armature="', 'armature="x', 1)
    with pytest.raises(Sim3dError, match="armature"):
        X.compile_mjcf(bad)


def test_sim3d_imports_nothing_of_bipedq():
    code = ("import sys, sim3d.model, sim3d.mjcf, sim3d.terrain\n"
            "bad = sorted(m for m in sys.modules if m == 'bipedq' or m.startswith('bipedq.'))\n"
            "assert not bad, bad\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


@pytest.mark.parametrize("action", range(len(P.ACTIONS_NAMES)))
def test_each_paradigm_action_moves_the_standing_robots_zmp_its_way(action):
    """The profile's actions (Fig. 6: direction d at d * 45 deg from +x) on the stand pose: the
    ZMP under each foot moves that way (within 50 deg). Fails when a servo's axis or sign is not
    the firmware's."""
    m = Bioloid3D()
    before = stand(m, 30)[-1][0]
    goals = chain.goal_positions(STAND, chain.element_angles_cdeg(action, [0] * 7))
    after = [control_cycle(m, goals) for _ in range(50)][-1][0]
    direction = math.radians(action // 2 * 45)
    for k in (0, 4):
        (x0, y0), (x1, y1) = chain.zmp_dmm(*before[k:k + 4]), chain.zmp_dmm(*after[k:k + 4])
        dx, dy = x1 - x0, y1 - y0
        assert dx * math.cos(direction) + dy * math.sin(direction) > 10    # 1 mm its way at least
        off = math.degrees(math.atan2(dy, dx) - direction)
        assert abs((off + 180) % 360 - 180) < 50


# sim2d/body.py's words: "Right side: count up = shoulder forward, hip flexion, knee flexion, ankle
# dorsiflexion; the left side mirrors. Roll servos are not mirrored: count up = shoulder swings the
# hand to +x, hip roll tilts the torso to +x relative to the leg, ankle roll tilts the leg to -x."
# (+x = the robot's left = sim3d's +y.) Each: (servo, body whose motion shows it, measure, sign).
def _pos(m, body, axis):
    return m.d.xpos[mujoco.mj_name2id(m.m, mujoco.mjtObj.mjOBJ_BODY, body)][axis]


def _foot_axis_up(m, body, axis):  # z of a body axis: + when that axis tips up
    return m.d.xmat[mujoco.mj_name2id(m.m, mujoco.mjtObj.mjOBJ_BODY, body)].reshape(3, 3)[2, axis]


CONVENTION = [
    ("shoulder_pitch_r", lambda m: _pos(m, "forearm_r", 0) - _pos(m, "shoulder_r", 0), +1),  # hand forward
    ("shoulder_pitch_l", lambda m: _pos(m, "forearm_l", 0) - _pos(m, "shoulder_l", 0), -1),  # mirrored
    ("shoulder_roll_r", lambda m: _pos(m, "forearm_r", 1), +1),                                # hand to the left
    ("shoulder_roll_l", lambda m: _pos(m, "forearm_l", 1), +1),
    ("hip_pitch_r", lambda m: _pos(m, "shank_r", 0), +1),                                      # knee forward
    ("hip_pitch_l", lambda m: _pos(m, "shank_l", 0), -1),
    ("knee_r", lambda m: _pos(m, "ankle_r", 0) - _pos(m, "shank_r", 0), -1),                  # shank back
    ("knee_l", lambda m: _pos(m, "ankle_l", 0) - _pos(m, "shank_l", 0), +1),
    ("ankle_pitch_r", lambda m: _foot_axis_up(m, "foot_r", 0), +1),                            # toe up
    ("ankle_pitch_l", lambda m: _foot_axis_up(m, "foot_l", 0), -1),
    ("hip_roll_r", lambda m: _pos(m, "foot_r", 1), -1),             # torso to the left of the leg
    ("hip_roll_l", lambda m: _pos(m, "foot_l", 1), -1),
    ("ankle_roll_r", lambda m: _foot_axis_up(m, "foot_r", 1), -1),  # leg to the right of the foot
    ("ankle_roll_l", lambda m: _foot_axis_up(m, "foot_l", 1), -1),
]


@pytest.mark.parametrize("servo, measure, sign", CONVENTION, ids=[c[0] for c in CONVENTION])
def test_a_count_up_moves_each_joint_as_sim2d_and_the_firmware_say(servo, measure, sign):
    m = Bioloid3D()
    def at(goals):
        m.d.qpos[m._root_adr:m._root_adr + 7] = (0, 0, 0, 1, 0, 0, 0)
        m.d.qpos[m._motor_adr] = m._angles_of(goals)
        mujoco.mj_kinematics(m.m, m.d)
        return measure(m)
    zero = [512] * P.ROBOT_SERVO_COUNT
    up = list(zero)
    up[P.SERVOS_NAMES.index(servo)] += 50
    assert sign * (at(up) - at(zero)) > 1e-3


def test_a_goal_acts_after_the_command_latency():
    """With 15 ms of latency the arm holds still through the first control period after the goal
    is set and moves by the end of the third; with none it moves within the first."""
    def swing_rad(latency_s):
        m = Bioloid3D(latency_s=latency_s)
        stand(m, 20)
        goals = list(STAND)
        goals[SHOULDER_PITCH_R] += 100
        start = m.joint_angles_rad()[SHOULDER_PITCH_R]
        moved = []
        for _ in range(3):
            control_cycle(m, goals)
            moved.append(m.joint_angles_rad()[SHOULDER_PITCH_R] - start)
        return moved
    late = swing_rad(0.015)
    assert abs(late[0]) < 1e-4 and late[2] > 2e-3
    assert swing_rad(0.0)[0] > 2e-3
    with pytest.raises(ValueError, match="latency"):
        Bioloid3D(latency_s=-0.001)
