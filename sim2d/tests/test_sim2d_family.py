"""Robot parameters as data and robot families: reproducible draws, clear errors, and robots
that are physically what their parameters say."""
import math

import numpy as np
import pytest

from sim2d import BioloidEnv
from sim2d.family import FAMILY_DIR, FamilyError, load_family
from sim2d.model import BipedModel, control_cycle
from sim2d.robot import NOMINAL, RobotParams
from bipedq_core import profile as P


def test_the_nominal_robot_is_the_default_and_weighs_the_papers_1_91_kg():
    import sim2d
    assert sim2d.RobotParams() == NOMINAL == sim2d.NOMINAL
    assert math.isclose(NOMINAL.total_mass_kg, P.ROBOT_MASS_G / 1000, rel_tol=0.01)
    assert BioloidEnv("flat").reset(seed=0)[1]["robot_id"] == "nominal"


def test_a_family_draws_the_same_robots_from_the_same_seed_and_others_from_another():
    family = load_family("bioloid")
    assert family.held_out(5, seed=0) == load_family(FAMILY_DIR / "bioloid.toml").held_out(5, seed=0)
    assert family.held_out(5, seed=0) != family.held_out(5, seed=1)
    assert len({repr(r) for r in family.held_out(5, seed=0)}) == 5
    # the held-out and selection streams never give the robots training draws
    assert family.held_out(3) != family.selection(3)


def test_the_env_draws_a_new_robot_at_each_reset_and_says_which():
    env = BioloidEnv("flat", robots="bioloid")
    ids = [env.reset(seed=s)[1]["robot_id"] for s in (0, 1, 0)]
    assert ids[0] == ids[2] != ids[1]
    assert ids[0].startswith("bioloid-")
    info = env.reset(seed=0)[1]
    assert isinstance(info["robot"], RobotParams) and info["robot"] != NOMINAL
    # a given robot for one episode (held-out judging)
    chosen = load_family("bioloid").held_out(1)[0]
    assert env.reset(seed=5, options={"robot": chosen})[1]["robot"] == chosen


def test_every_range_of_the_bioloid_family_says_why_and_stays_a_possible_robot():
    family = load_family("bioloid")
    assert all(r.why for r in family.ranges)
    ends = family.extremes()
    assert len(ends) == 2 * len(family.ranges)
    for (r, _, low), (_, _, high) in zip(ends[::2], ends[1::2]):
        assert low.get(r.path) != high.get(r.path), r.path   # each range spans something


def _write(tmp_path, text):
    path = tmp_path / "f.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("vary, words", [
    ('"torso.mass_kg" = { scale = [-1.0, 1.1], why = "x" }', ["torso.mass_kg", "at its min", "> 0"]),
    ('"sole.friction" = { value = [1.0, 0.5], why = "x" }', ["sole.friction", "min 1.0 > max 0.5"]),
    ('"torso.mass_kg" = { scale = [0.9, 1.1], why = "x", spread = 2 }', ["torso.mass_kg", "unknown key", "spread"]),
    ('"torso.colour" = { value = [0, 1], why = "x" }', ["torso.colour", "no field"]),
    ('"arm.mass_kg" = { scale = [0.9, 1.1] }', ["arm.mass_kg", "'why' is required"]),
    ('"arm.mass_kg" = { scale = [0.9, 1.1], add = [0, 1], why = "x" }', ["exactly one of"]),
    ('"sensors.gain" = { value = [0.0, 1.1], why = "x" }', ["sensors.gain", "gain must be > 0"]),
])
def test_a_bad_family_file_gets_one_error_naming_the_file_and_the_field(tmp_path, vary, words):
    path = _write(tmp_path, f'name = "t"\n[vary]\n{vary}\n')
    with pytest.raises(FamilyError) as e:
        load_family(path)
    assert str(path) in str(e.value)
    for w in words:
        assert w in str(e.value)


def test_a_family_file_with_an_unknown_top_level_key_or_no_file_is_refused(tmp_path):
    with pytest.raises(FamilyError, match="unknown key.*robots"):
        load_family(_write(tmp_path, 'name = "t"\nrobots = 3\n[vary]\n"arm.mass_kg" = { scale = [1, 1], why = "x" }\n'))
    with pytest.raises(FamilyError, match="no such file.*bioloid"):
        load_family("no-such-family")


def test_a_robot_is_what_its_parameters_say():
    heavy = NOMINAL.replace("torso.mass_kg", 1.2)
    m = BipedModel("flat", robot=heavy)
    assert m.sag.bodies["torso"].mass == 1.2 and m.lat.bodies["torso"].mass == 1.2
    standing = [sum(control_cycle(m, P.GAIT_STAND_POSE)[0]) for _ in range(60)][-1]
    # settled, the feet carry the robot's weight, the extra 0.23 kg of torso included
    assert standing == pytest.approx(9810 * heavy.total_mass_kg, rel=0.01)
    with pytest.raises(ValueError, match="torso.mass_kg must be > 0"):
        NOMINAL.replace("torso.mass_kg", -0.1)


def test_many_changes_at_once_are_the_same_robot_as_one_after_another():
    # a family draw builds its robot once (RobotParams.replaced), not once per range
    changes = [("torso.mass_kg", 1.1), ("servos.offset_counts", [2.0] * 18), ("sensors.gain", 0.9),
               ("servos.backlash_counts", 1.5), ("servos.offset_counts", [-1.0] * 17 + [3.0]),
               ("floor.friction", 0.8), ("velocity_kept_per_s", 0.25), ("torso.mass_kg", 1.05)]
    one_by_one = NOMINAL
    for path, value in changes:
        one_by_one = one_by_one.replace(path, value)
    at_once = NOMINAL.replaced(changes)
    assert at_once == one_by_one and repr(at_once) == repr(one_by_one)
    assert at_once.servos[17].offset_counts == 3.0 and at_once.torso.mass_kg == 1.05
    with pytest.raises(KeyError, match="no field 'mass'"):
        NOMINAL.replaced([("torso.mass_kg", 1.1), ("torso.mass", 1.0)])
    with pytest.raises(ValueError, match="torso.mass_kg must be > 0"):
        NOMINAL.replaced([("torso.mass_kg", -1.0)])


def test_a_miscalibrated_servo_reports_its_own_reading_while_the_joint_sits_off():
    off = NOMINAL.replace("servos.offset_counts", [0.0] * 10 + [6.0] + [0.0] * 7)   # hip_pitch_r
    a, b = BipedModel("flat"), BipedModel("flat", robot=off)
    for _ in range(50):
        control_cycle(a, P.GAIT_STAND_POSE)
        control_cycle(b, P.GAIT_STAND_POSE)
    # both servos report about their goal, but the torso leans differently
    assert abs(a.present_positions()[10] - b.present_positions()[10]) <= 1
    assert abs(a.sag.bodies["torso"].angle - b.sag.bodies["torso"].angle) > math.radians(0.5)


def test_sensor_gain_and_offset_scale_and_shift_the_readings():
    robot = NOMINAL.replace("sensors.gain", 1.1).replace("sensors.offset_mN", 50.0)
    a, b = BipedModel("flat"), BipedModel("flat", robot=robot)
    fa = np.array(control_cycle(a, P.GAIT_STAND_POSE)[0], float)
    fb = np.array(control_cycle(b, P.GAIT_STAND_POSE)[0], float)
    loaded = fa > 1000
    assert np.allclose(fb[loaded], 1.1 * fa[loaded] + 50, atol=1.5)


def test_an_uneven_floor_changes_the_walk_and_a_level_one_does_not():
    env = BioloidEnv("flat")
    zero = {"action": 3, "bias_cdeg": np.zeros(7)}

    def distance(robot):
        env.reset(seed=0, options={"robot": robot})
        for _ in range(30):
            _, _, term, _, info = env.step(zero)
            if term:
                break
        return info["distance_m"]
    assert distance(NOMINAL.replace("floor.bumps_seed", 7)) == distance(NOMINAL)
    assert distance(NOMINAL.replace("floor.unevenness_m", 0.0015)) != distance(NOMINAL)
