"""The model: its C hot path equals the pure Python path; servo limits; input checks."""
import math
import shutil

import numpy as np
import pytest

from bipedq_core import profile as P
from sim2d import body as B
from sim2d import hotpath
from sim_helpers import gait_run
from sim2d import model as M
from sim2d.model import BipedModel, control_cycle
from sim2d.robot import NOMINAL


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python path exists")
@pytest.mark.parametrize("terrain, robot", [
    ("flat", NOMINAL),
    ("seesaw", NOMINAL.replace("sensors.noise_mN", 80.0).replace("sensors.offset_mN", 300.0)
     .replace("force_quantum_mN", 20)),
    ("flat", NOMINAL.replace("sensors.gain", [0.9, 1.1, 1.0, 0.95, 1.05, 1.0, 0.8, 1.2])
     .replace("sensors.offset_mN", [-50.0, 0, 0, 0, 0, 0, 0, 70.0])),
    ("downhill", NOMINAL),
    # calibration offsets and gear backlash: each servo's goal angle and dead band, set in C
    ("uphill", NOMINAL.replace("servos.offset_counts", [3.0, -2.5, 0.5] + [1.0, -1.0] * 7 + [2.0])
     .replace("servos.backlash_counts", 2.0))])
def test_the_c_hot_path_and_the_python_path_give_bit_identical_runs(terrain, robot):
    runs = []
    for accelerated in (True, False):
        m = BipedModel(terrain, robot=robot, rng=np.random.default_rng(3), accelerated=accelerated)
        assert m.accelerated == accelerated
        runs.append(gait_run(m, 400))
    assert runs[0] == runs[1]


def test_a_servo_moves_no_faster_than_the_ax12s_no_load_speed():
    m = BipedModel("flat")
    goals = list(P.GAIT_STAND_POSE)
    goals[2] += 300                     # right shoulder roll, ~88 degrees away
    start = m.present_positions()[2]
    last = start
    max_step = B.SERVO_MAX_SPEED_RAD_S * M.CONTROL_PERIOD_S / B.RAD_PER_COUNT   # 12.1 counts
    for _ in range(100):
        control_cycle(m, goals)
        now = m.present_positions()[2]
        assert abs(now - last) <= max_step + 1
        last = now
    assert abs(last - goals[2]) <= 3


def test_servo_torque_is_limited_to_the_stall_torque():
    m = BipedModel("flat")
    for plane in (m.sag, m.lat):
        for joint, gear in plane.servos.values():
            assert gear.max_force == B.SERVO_STALL_TORQUE_NM
            assert gear.max_bias == pytest.approx(59 * 2 * math.pi / 60)


def test_the_model_has_the_papers_mass():
    assert B.TOTAL_MASS_KG == pytest.approx(P.ROBOT_MASS_G / 1000)
    m = BipedModel("flat")
    for plane in (m.sag, m.lat):
        assert sum(b.mass for b in plane.space.bodies) == pytest.approx(B.TOTAL_MASS_KG)


def test_bad_goals_and_terrains_are_refused_clearly():
    m = BipedModel("flat")
    with pytest.raises(ValueError, match="18 goal positions"):
        m.set_goals([512] * 17)
    bad = list(P.GAIT_STAND_POSE)
    bad[4] = 2000
    with pytest.raises(ValueError, match="servo 5"):
        m.set_goals(bad)
    with pytest.raises(ValueError, match="unknown terrain"):
        BipedModel("mud")


def test_slopes_tilt_the_soles_and_report_their_stage():
    up = BipedModel("uphill", slope_deg=5.0)
    down = BipedModel("downhill", slope_deg=5.0)
    assert up.foot_registers()[1][0] > 400 and down.foot_registers()[1][0] < -400
    assert (up.board_stage, BipedModel("flat").board_stage, down.board_stage) == (0, 1, 2)


def _phases(model, action: int, one_call: bool, phases: int = 60):
    """The open-loop gait phase by phase until a fall: per phase (registers, cycles, present
    positions, the rng's state), walked by walk_cycles or by control_cycle one cycle at a time."""
    from bipedq_core import chain
    goals = [chain.goal_positions(P.GAIT_KEYFRAMES[k], chain.element_angles_cdeg(action, [0] * 7))
             for k in range(7)]
    out, phase = [], 1
    for _ in range(phases):
        cycles = P.GAIT_PHASE_CYCLES[phase - 1]
        if one_call:
            registers, ran = model.walk_cycles(goals[phase - 1], cycles)
        else:
            ran = 0
            while ran < cycles:
                registers = control_cycle(model, goals[phase - 1])
                ran += 1
                if M.fallen_by_registers(*registers):
                    break
        out.append((registers, ran, model.present_positions(), model.cycles,
                    model.rng.bit_generator.state["state"]))
        if M.fallen_by_registers(*registers):
            break
        phase = 2 if phase == 7 else phase + 1
    return out


@pytest.mark.parametrize("accelerated", [True, False] if hotpath.AVAILABLE else [False])
def test_a_phase_walked_in_one_call_is_the_cycle_by_cycle_run_noise_and_fall_included(accelerated):
    # NW_long on a noisy robot with a heavy torso falls 5 cycles into its 48th phase: the C
    # loop must stop on the same cycle and leave the noise generator where per-cycle draws do
    robot = (NOMINAL.replace("sensors.noise_mN", [20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0])
             .replace("torso.mass_kg", NOMINAL.torso.mass_kg * 1.3))
    runs = [_phases(BipedModel("flat", robot=robot, rng=np.random.default_rng(7), accelerated=accelerated),
                    action=7, one_call=one_call) for one_call in (True, False)]
    assert runs[0] == runs[1]
    registers, ran = runs[0][-1][:2]
    assert M.fallen_by_registers(*registers) and ran < max(P.GAIT_PHASE_CYCLES), \
        "the walk should end in a fall before its phase's last cycle"


@pytest.mark.parametrize("accelerated", [True, False] if hotpath.AVAILABLE else [False])
def test_holding_a_pose_runs_every_cycle_through_a_fall_as_control_cycle_does(accelerated):
    # the env's settle (hold_cycles): no stop at a fall, the same cycles, noise and registers
    robot = (NOMINAL.replace("sensors.noise_mN", [20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0])
             .replace("torso.mass_kg", NOMINAL.torso.mass_kg * 1.3))
    runs = []
    for one_call in (True, False):
        model = BipedModel("flat", robot=robot, rng=np.random.default_rng(7), accelerated=accelerated)
        registers = _phases(model, action=7, one_call=True)[-1][0]
        assert M.fallen_by_registers(*registers), "the walk should end in a fall"
        held_from = model.cycles
        if one_call:
            registers = M.hold_cycles(model, P.GAIT_STAND_POSE, 40)
        else:
            for _ in range(40):
                registers = control_cycle(model, P.GAIT_STAND_POSE)
        assert model.cycles == held_from + 40
        runs.append((registers, model.present_positions(), model.rng.bit_generator.state["state"],
                     model.distance_m))
    assert runs[0] == runs[1]


def test_the_unmodelled_servos_move_at_no_load_speed_however_seldom_they_are_read():
    # they are moved when read: walking 20 phases unread ends where moving them every period does
    from bipedq_core import chain
    model = BipedModel("flat")
    present = {i: float(P.GAIT_STAND_POSE[i]) for i in B.UNMODELLED_SERVOS}
    step = M._UNMODELLED_COUNTS_PER_PERIOD
    phase = 1
    for k in range(20):
        goals = chain.goal_positions(P.GAIT_KEYFRAMES[phase - 1], chain.element_angles_cdeg(k % 16, [0] * 7))
        _, ran = model.walk_cycles(goals, P.GAIT_PHASE_CYCLES[phase - 1])
        for _ in range(ran):          # the AX-12's no-load speed, one period at a time
            for i in present:
                p, g = present[i], goals[i]
                present[i] = g if abs(g - p) <= step else (p + step if g > p else p - step)
        phase = 2 if phase == 7 else phase + 1
    assert model.present_unmodelled == present
    positions = model.present_positions()
    assert [positions[i] for i in sorted(present)] == [int(round(present[i])) for i in sorted(present)]


@pytest.mark.parametrize("accelerated", [True, False] if hotpath.AVAILABLE else [False])
def test_a_goal_out_of_range_is_refused_by_name_and_the_goals_before_it_are_kept(accelerated):
    m = BipedModel("flat", accelerated=accelerated)
    goals = list(P.GAIT_STAND_POSE)
    goals[4] += 5
    goals[9] = 1024
    with pytest.raises(ValueError, match="servo 10 out of 0..1023: 1024"):
        m.set_goals(goals)
    assert m.goals == list(P.GAIT_STAND_POSE), "a refused goal set is not the model's goals"
    goals[9] = P.GAIT_STAND_POSE[9]
    m.set_goals(goals)
    assert m.goals == goals


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler here")
def test_with_a_compiler_the_c_hot_path_builds_with_the_firmwares_perception():
    # _sensors.c is built with firmware/core's state.c and zmp.c; a broken include or source
    # list would fall back to the Python path silently, three times slower
    from sim2d import _accel
    assert hotpath.AVAILABLE and all(p.is_file() for p in _accel._FIRMWARE_SOURCES + _accel._FIRMWARE_HEADERS)


def test_the_floor_built_through_chipmunks_calls_is_the_floor_pymunks_segments_build():
    # pymunk_batch.StaticSegments makes the floor's segments without pymunk Shapes: a box
    # dropped and pushed along an uneven floor moves bit for bit as on pymunk's own segments,
    # and the segments leave the space when their holder goes (the box then falls through).
    import gc

    import pymunk

    from sim2d import pymunk_batch as PB
    from sim2d import terrain as T
    from sim2d.robot import Floor

    segments, radius, friction = T.ground_segments(Floor(unevenness_m=0.0015, bumps_seed=7, friction=0.8))
    ground = pymunk.ShapeFilter(categories=T.CAT_GROUND)

    def slide(space, steps=400):
        space.gravity = (0.0, -9.81)
        box = pymunk.Body(0.1, pymunk.moment_for_box(0.1, (0.05, 0.02)))
        box.position = (0.1, 0.02)
        shape = pymunk.Poly.create_box(box, (0.05, 0.02))
        shape.friction = 1.0
        space.add(box, shape)
        trace = []
        for k in range(steps):
            box.apply_force_at_local_point((1.5 if k < 300 else 0.0, 0.0))
            space.step(0.01)
            trace.append((box.position.x, box.position.y, box.angle))
        return trace

    theirs = pymunk.Space()
    for a, b in segments:
        seg = pymunk.Segment(theirs.static_body, a, b, radius)
        seg.friction, seg.filter = friction, ground
        theirs.add(seg)
    ours = pymunk.Space()
    kept = PB.StaticSegments(ours, segments, radius, friction, ground)
    walked = slide(ours)
    assert walked == slide(theirs) and walked[-1][0] > 0.5 and walked[-1][1] > -0.01
    del kept
    gc.collect()
    assert slide(pymunk.Space(), 50)[-1][1] < -0.1           # an empty space: it falls
    assert slide(ours, 50)[-1][1] < -0.1                      # the floor is gone from ours too
