"""The foot sensors: Eq. 2 on the virtual sensors is the centre of pressure of the contacts."""
import numpy as np
import pytest

from bipedq_core import chain
from bipedq_core import profile as P
from sim2d.model import BipedModel, control_cycle
from sim2d.robot import NOMINAL

RIGHT, LEFT = 0, 1


def contact_cop_m(plane, foot):
    """Centre of pressure along the sole (m from the ankle), from pymunk's own arbiters:
    public API only, independent of the batch path the sensors use."""
    out = {"m": 0.0, "n": 0.0}

    def visit(arb):
        n = abs(arb.total_impulse.dot(arb.normal))
        for pt in arb.contact_point_set.points:
            p = (pt.point_a + pt.point_b) / 2
            out["m"] += n / len(arb.contact_point_set.points) * foot.world_to_local(p).x
            out["n"] += n / len(arb.contact_point_set.points)

    foot.each_arbiter(visit)
    return out["m"] / out["n"] if out["n"] > 0 else None


def walk_samples(terrain, cycles):
    m = BipedModel(terrain)
    goals_by_phase = [chain.goal_positions(P.GAIT_KEYFRAMES[k], chain.element_angles_cdeg(4, [0] * 7))
                      for k in range(7)]
    clock = chain.GaitClock()
    for _ in range(cycles):
        goals = P.GAIT_STAND_POSE if clock.phase == 0 else goals_by_phase[clock.phase - 1]
        registers = control_cycle(m, goals)
        clock.tick()
        yield m, registers


@pytest.mark.parametrize("terrain", ["flat", "seesaw"])
def test_eq2_zmp_of_the_sensors_is_the_contact_centre_of_pressure(terrain):
    checked = 0
    for m, (forces, pitch, roll) in walk_samples(terrain, 150):
        per = chain.perceive(forces, pitch, roll)
        if per.fallen:
            break
        foot = per.support_foot
        cop_y = contact_cop_m(m.sag, m.sag.feet[foot])
        cop_x = contact_cop_m(m.lat, m.lat.feet[foot])
        if cop_x is None or cop_y is None:
            continue
        # Eq. 2 truncates to 0.1 mm and the sensors round to 1 mN: allow 0.3 mm
        assert per.zmp_x_dmm == pytest.approx(cop_x * 1e4, abs=3)
        assert per.zmp_y_dmm == pytest.approx(cop_y * 1e4, abs=3)
        checked += 1
    assert checked > 100


def test_the_sensors_carry_the_robots_weight_standing():
    m = BipedModel("flat")
    for _ in range(50):
        forces, _, _ = control_cycle(m, P.GAIT_STAND_POSE)
    weight_mN = 1.91 * 9.81 * 1000
    assert sum(forces) == pytest.approx(weight_mN, rel=0.03)
    # both feet share it (double support is statically indeterminate: not exactly half each)
    assert 0.3 < sum(forces[:4]) / sum(forces) < 0.7


def test_sensor_noise_bias_and_quantisation():
    clean = BipedModel("flat")
    robot = NOMINAL.replace("sensors.noise_mN", 100.0).replace("sensors.offset_mN", 500.0) \
        .replace("force_quantum_mN", 50)
    noisy = BipedModel("flat", robot=robot, rng=np.random.default_rng(1))
    for _ in range(20):
        a = control_cycle(clean, P.GAIT_STAND_POSE)[0]
        b = control_cycle(noisy, P.GAIT_STAND_POSE)[0]
    assert all(v % 50 == 0 for v in b)
    diff = np.array(b) - np.array(a)
    assert 200 < diff.mean() < 800 and diff.std() > 20


def test_a_lifted_foot_reads_zero_and_the_tilt_is_reported():
    lifted = 0
    for m, (forces, pitch, roll) in walk_samples("flat", 90):
        if m.cycles > 40 and sum(forces[4:]) == 0:   # phase 2 lifts the left foot
            lifted += 1
    assert lifted > 0
    m = BipedModel("uphill", slope_deg=5.0)
    _, pitch, _ = control_cycle(m, P.GAIT_STAND_POSE)
    assert pitch[0] == pytest.approx(500, abs=30)       # toe up on an uphill slope, cdeg
