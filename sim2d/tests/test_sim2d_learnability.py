"""sim2d.learnability: the gait's learnability figures; trial levers leave nothing behind."""
from __future__ import annotations

import pytest

from bipedq_core import profile as P
from sim2d import body as B
from sim2d import env as E
from sim2d import learnability as LB
from sim2d import model as M


def _values():
    return (P.GAIT_KEYFRAMES, P.GAIT_STAND_POSE, P.ACTIONS_DELTA_CDEG, P.GAIT_PHASE_CYCLES,
            M.VELOCITY_KEPT_PER_S, B.SERVO_ERROR_LEFT_PER_S, B.SERVO_MAX_SPEED_RAD_S,
            E.BioloidEnv._obs)


def test_trial_levers_apply_inside_and_are_restored_after_even_on_error():
    before = _values()
    levers = LB.Levers(lean_deg=6.0, step_m=0.05, action_scale=2.0, damping=0.5,
                       servo_error_left_per_s=0.2, servo_speed_rad_s=3.0,
                       phase_cycles=(20, 10, 10, 10, 10, 10, 10), state_blind=True)
    with pytest.raises(RuntimeError, match="inside"):
        with LB.overrides(levers):
            assert P.ACTIONS_DELTA_CDEG[0][0] == 2 * before[2][0][0]
            assert P.GAIT_KEYFRAMES != before[0] and M.VELOCITY_KEPT_PER_S == 0.5
            assert B.SERVO_ERROR_LEFT_PER_S == 0.2 and P.GAIT_PHASE_CYCLES[0] == 20
            raise RuntimeError("inside")
    assert _values() == before


def test_a_blind_env_reports_one_state_until_it_falls():
    with LB.overrides(LB.Levers(state_blind=True)):
        env = E.BioloidEnv("flat")
        n, columns, _ = LB.walk(env, lambda t, rng: 1, seed=0, max_phases=60)   # E_long falls
    assert n < 60 and set(columns) == {0}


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
        with LB.overrides(LB.Levers(phase_cycles=(10, 10))):
            pass
