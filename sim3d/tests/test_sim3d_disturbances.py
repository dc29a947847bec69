"""Disturbances on sim3d: the same set files as sim2d's, sim3d's own magnitudes, a push as an
impulse on the MuJoCo torso, ground changes as floor boxes."""
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sim3d.env import Bioloid3DEnv   # first: importing sim3d chooses MuJoCo's GL backend
from sim2d.disturbances import EpisodeDisturbances, GroundChange, Push, load_disturbances
from sim3d.model import GROUND_CLEARANCE_M, Bioloid3D

import mujoco  # noqa: E402  (after sim3d)

N_LONG = {"action": 5, "bias_cdeg": np.zeros(7)}   # sim3d's constant gait that walks 300 flat phases


def _n_long(*key):
    return N_LONG


def _momentum(model):
    """The robot's linear momentum (kg m/s) and its torso's centre-of-mass velocity, from qvel
    (the Jacobians at qpos: MjData's own are a physics step old after mj_step)."""
    m, d = model.m, mujoco.MjData(model.m)
    d.qpos[:], d.qvel[:] = model.d.qpos, model.d.qvel
    mujoco.mj_fwdPosition(m, d)
    jac = np.zeros((3, m.nv))
    total = np.zeros(3)
    torso_v = None
    for body in range(1, m.nbody):
        if m.body_rootid[body] != model._torso:
            continue
        mujoco.mj_jacBodyCom(m, d, jac, None, body)
        v = jac @ d.qvel
        total += m.body_mass[body] * v
        if body == model._torso:
            torso_v = v
    return total, torso_v


def test_the_push_file_draws_sim3ds_magnitudes_and_info_reports_each_push_at_its_phase():
    env = Bioloid3DEnv("flat", disturbances="pushes")
    assert env.simulator == "sim3d"
    obs, info = env.reset(seed=0)
    (push,) = env.episode_disturbances.pushes
    assert env.episode_disturbances.simulator == "sim3d" and 0.4 <= push.impulse_Ns <= 0.9
    assert 20 <= push.step <= 200 and info["disturbances"] == []
    episode = EpisodeDisturbances((Push.toward(6, 0.3, "left"),))
    obs, info = env.reset(seed=0, options={"disturbances": episode})
    for step in range(8):
        if step == 6:
            when = {"phase": int(obs["phase"]), "cycles": info["cycles"]}
        obs, _, terminated, _, info = env.step(N_LONG)
        assert len(info["disturbances"]) == (step >= 6) and not terminated
    record = info["disturbances"][0]
    assert (record["kind"], record["step"], record["impulse_Ns"], record["lateral_Ns"]) == ("push", 6, 0.3, 0.3)
    assert {k: record[k] for k in when} == when
    # a draw made with sim2d's magnitudes is refused
    with pytest.raises(ValueError, match="sim2d"):
        env.reset(seed=0, options={"disturbances": load_disturbances("pushes").held_out(1)[0]})


@pytest.mark.parametrize("terrain", ["flat", "uphill"])
def test_a_push_changes_the_robots_momentum_by_the_impulse_and_moves_the_torso_its_way(terrain):
    model = Bioloid3D(terrain)
    for _ in range(30):
        model.step_control_period()
    qpos = model.d.qpos.copy()
    before, torso_before = _momentum(model)
    model.apply_torso_impulse(0.3, -0.2)     # forward (along the slope) and to the robot's right
    after, torso_after = _momentum(model)
    p = 0.3 * model._forward + np.array([0.0, -0.2, 0.0])
    assert np.allclose(after - before, p, atol=1e-9)
    dv = torso_after - torso_before
    assert dv @ p > 0 and np.linalg.norm(np.cross(dv, p)) < 0.05 * np.linalg.norm(dv) * np.linalg.norm(p)
    assert np.array_equal(model.d.qpos, qpos)          # an impulse: velocities only


def test_a_big_push_makes_the_nominal_robot_fall_where_it_walked_without():
    env = Bioloid3DEnv("flat")
    env.reset(seed=0)
    assert env.walk_fixed(_n_long, 300)[0] == 300 and not env.fallen
    for direction in ("forward", "left"):
        env.reset(seed=0, options={"disturbances": EpisodeDisturbances((Push.toward(50, 2.0, direction),))})
        walked, _ = env.walk_fixed(_n_long, 300)
        assert env.fallen and 50 <= walked < 70, (direction, walked)


def test_ground_changes_are_floor_boxes_the_robot_stands_and_walks_on():
    changes = (GroundChange("step", 0.3, height_m=-0.004), GroundChange("friction", 0.6, length_m=0.2, friction_scale=0.5))
    model = Bioloid3D("flat", ground=changes)
    assert model.mjcf.count('name="ground_') == 4 and 'priority="2"' in model.mjcf   # 4 pieces, the riser a face
    lowest_pad = min(model.d.geom_xpos[g, 2] - model.m.geom_size[g, 0] for g in np.flatnonzero(model._pad_of_geom >= 0))
    raised = GROUND_CLEARANCE_M + 0.004       # every box top at least the clearance above the plane
    assert abs(lowest_pad - raised) < 1e-3 and model.r3.floor_bumps is None
    plain = Bioloid3D("flat")
    assert plain.mjcf.count("ground_") == 0
    for m in (model, plain):
        for _ in range(100):
            m.step_control_period()
    assert np.allclose(model.foot_registers()[0], plain.foot_registers()[0], atol=150)   # stands as on the plane
    with pytest.raises(ValueError, match="seesaw"):
        Bioloid3D("seesaw", ground=changes)
    env = Bioloid3DEnv("flat")
    env.reset(seed=0, options={"disturbances": EpisodeDisturbances(ground=(GroundChange("step", 0.3, height_m=0.012),))})
    walked, _ = env.walk_fixed(_n_long, 300)
    assert env.fallen and walked < 300       # a 12 mm step trips N_long, which walks 300 phases without


@pytest.mark.parametrize("name", ["pushes", "ground"])
def test_gymnasiums_checker_passes_with_disturbances_on(name):
    check_env(Bioloid3DEnv("flat", disturbances=name), skip_render_check=True)
