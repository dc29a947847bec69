"""sim2d.learnability: the gait's learnability figures; trial levers are passed to the env as a
RobotParams and a GaitTable, so nothing is patched and sim2d needs no learner."""
from __future__ import annotations

import subprocess
import sys

import pytest

from bipedq_core import profile as P
from sim2d import env as E
from sim2d import learnability as LB
from sim2d.gait import GaitTable
from sim2d.robot import NOMINAL

_OWN_OBS = E.BioloidEnv.__dict__["_obs"]


def test_levers_become_a_robot_and_a_gait_and_change_the_figures():
    before = (P.GAIT_KEYFRAMES, P.GAIT_STAND_POSE, P.ACTIONS_DELTA_CDEG, P.GAIT_PHASE_CYCLES)
    levers = LB.Levers(lean_deg=6.0, action_scale=2.0, damping=1.0, servo_speed_rad_s=3.0,
                       phase_cycles=(20, 12, 10, 10, 10, 10, 10), toe_heel_rise_m=0.0)
    robot, table = LB.trial(levers)
    assert robot == NOMINAL.replace("velocity_kept_per_s", 1.0).replace(
        "servos.no_load_speed_rad_s", 3.0).replace("sole.toe_heel_rise_m", 0.0)
    assert table.action_delta_cdeg[0][0] == 2 * P.ACTIONS_DELTA_CDEG[0][0]
    assert table.keyframes != tuple(P.GAIT_KEYFRAMES) and table.phase_cycles[1] == 12
    assert LB.trial(LB.Levers()) == (NOMINAL, GaitTable.profile())
    undamped = LB.measure(LB.Levers(damping=1.0), random_episodes=0)["const"]
    assert undamped != LB.measure(random_episodes=0)["const"]
    after = (P.GAIT_KEYFRAMES, P.GAIT_STAND_POSE, P.ACTIONS_DELTA_CDEG, P.GAIT_PHASE_CYCLES)
    assert after == before and E.BioloidEnv.__dict__["_obs"] is _OWN_OBS


def test_a_blind_env_reports_one_state_until_it_falls():
    env = LB.make_env(LB.Levers(state_blind=True))
    assert isinstance(env, LB.StateBlind) and isinstance(env.unwrapped, E.BioloidEnv)
    n, columns, _ = LB.walk(env, lambda t, rng: 1, seed=0, max_phases=60)   # E_long falls
    assert n < 60 and set(columns) == {0}
    assert E.BioloidEnv.__dict__["_obs"] is _OWN_OBS


def test_the_figures_describe_the_profile_gait():
    r = LB.measure(random_episodes=3)
    assert len(r["const"]) == len(P.ACTIONS_NAMES) == len(r["const_distance_m"])
    assert r["const"][5] == LB.FLAT_PHASES and r["const_distance_m"][5] > 1.0    # N_long walks
    assert min(r["const"]) < LB.FLAT_PHASES                                      # others fall
    assert 0.0 <= r["edge_share"] <= 1.0 and len(r["columns"]) == P.STATE_GRID_COLS
    assert 0 < r["random_mean"] <= LB.FLAT_PHASES


def test_without_actions_every_constant_action_walks_alike():
    r = LB.measure(LB.Levers(action_scale=0.0), random_episodes=1)
    assert len(set(r["const"])) == 1 and len(set(r["const_distance_m"])) == 1


def test_bad_phase_cycles_are_refused_clearly():
    with pytest.raises(ValueError, match="phase_cycles needs 7"):
        LB.trial(LB.Levers(phase_cycles=(10, 10)))
    with pytest.raises(ValueError, match="gait must be a sim2d.gait.GaitTable"):
        E.BioloidEnv("flat", gait=P.GAIT_KEYFRAMES)


def test_sim2d_learnability_does_not_import_the_learners():
    code = ("import sim2d.learnability, sys; "
            "assert not any(m == 'bipedq' or m.startswith('bipedq.') for m in sys.modules)")
    subprocess.run([sys.executable, "-c", code], check=True)
