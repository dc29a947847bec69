"""Disturbances as data: set files and their errors, reproducible draws and separate streams,
pushes on the torso and ground changes in the floor, applied alike by step() and the C walks."""
import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sim2d import hotpath
from sim2d import terrain as T
from sim2d.disturbances import (DISTURBANCE_DIR, DisturbanceError, EpisodeDisturbances, GroundChange, Push,
                                load_disturbances)
from sim2d.env import BioloidEnv
from sim2d.model import BipedModel
from sim2d.robot import NOMINAL
from test_sim2d_env import ZERO_BIAS, _after_walk, _falling, _Learning, _learning_step_by_step, _steady

SE_SHORT = {"action": 14, "bias_cdeg": ZERO_BIAS}


def _constant(*key):
    return SE_SHORT


def _write(tmp_path, text, name="d.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ---- files ----
def test_the_shipped_sets_load_and_every_range_says_why():
    pushes = load_disturbances("pushes")
    assert load_disturbances(DISTURBANCE_DIR / "pushes.toml") == pushes
    (push,) = pushes.entries
    sim2d, sim3d = push.ranges("sim2d"), push.ranges("sim3d")
    assert (sim2d["impulse_Ns"].low, sim2d["impulse_Ns"].high) == (0.5, 1.0)
    assert (sim3d["impulse_Ns"].low, sim3d["impulse_Ns"].high) == (0.4, 0.9)   # calibrated per simulator
    assert (sim2d["step"].low, sim2d["step"].high) == (20, 200) and sim2d["direction"].choice == "both"
    ground = load_disturbances("ground")
    assert ground.has_ground and not pushes.has_ground
    assert {e.kind for e in ground.entries} == {"step", "friction", "slope"}
    for dset in (pushes, ground):
        assert all(why for _, why in dset.whys())
        for e in dset.entries:
            for sim in ("sim2d", "sim3d"):
                assert all(r.why for r in e.ranges(sim).values()), (dset.name, e.where)


_PUSH = '[push]\nstep = { value = [20, 200], why = "w" }\ndirection = { value = "both", why = "w" }\n'


@pytest.mark.parametrize("text, words", [
    (_PUSH + 'impulse_Ns = { value = [1.0, 0.5], why = "w" }\n', ["push.impulse_Ns", "min 1.0 > max 0.5"]),
    (_PUSH + 'impulse_Ns = { value = [0.5, 1.0] }\n', ["push.impulse_Ns", "'why' is required"]),
    (_PUSH + 'impulse_Ns = { value = [0.5, 1.0], why = "w", spread = 2 }\n', ["push.impulse_Ns", "unknown key", "spread"]),
    (_PUSH + 'impulse_Ns = { value = [0.5, 1.0], why = "w" }\nangle = { value = 3, why = "w" }\n',
     ["push", "unknown key", "angle"]),
    (_PUSH + 'impulse_Ns = { value = [-1.0, 1.0], why = "w" }\n', ["push.impulse_Ns", "within [0.0, 10.0]"]),
    (_PUSH.replace('"both"', '"up"') + 'impulse_Ns = { value = 1, why = "w" }\n', ["push.direction", "'up'"]),
    (_PUSH.replace("[20, 200]", "[20.5, 200]") + 'impulse_Ns = { value = 1, why = "w" }\n', ["push.step", "whole number"]),
    (_PUSH + '[push.sim2d]\nimpulse_Ns = { value = [0.5, 1.0], why = "w" }\n', ["push.impulse_Ns", "required", "sim3d"]),
    (_PUSH + '[push.sim3d]\nimpulse_Ns = { value = [0.5, 1.0], why = "w" }\ncolour = 3\n', ["push.sim3d", "unknown key", "colour"]),
    ('[[ground]]\nkind = "hole"\n', ["ground[0].kind", "'hole'"]),
    ('[[ground]]\nkind = "step"\nat_m = { value = [0.4, 1.0], why = "w" }\n', ["ground[0].height_m", "required"]),
    ('[[ground]]\nkind = "step"\nat_m = { value = [0.0, 1.0], why = "w" }\nheight_m = { value = 0.003, why = "w" }\n',
     ["ground[0].at_m", "within [0.1, 4.0]"]),
    ('[[ground]]\nkind = "slope"\nat_m = { value = 1, why = "w" }\nlength_m = { value = 0.2, why = "w" }\n'
     'grade_deg = { value = [2, 30], why = "w" }\n', ["ground[0].grade_deg", "within [-15.0, 15.0]"]),
])
def test_a_bad_file_gets_one_error_naming_the_file_and_the_field(tmp_path, text, words):
    path = _write(tmp_path, f'name = "t"\n{text}')
    with pytest.raises(DisturbanceError) as e:
        load_disturbances(path)
    assert str(path) in str(e.value)
    for w in words:
        assert w in str(e.value)


def test_a_file_without_a_name_or_entries_or_with_unknown_keys_or_no_file_is_refused(tmp_path):
    with pytest.raises(DisturbanceError, match="unknown key.*pulls"):
        load_disturbances(_write(tmp_path, 'name = "t"\npulls = 3\n'))
    with pytest.raises(DisturbanceError, match="'name'"):
        load_disturbances(_write(tmp_path, _PUSH + 'impulse_Ns = { value = 1, why = "w" }\n'))
    with pytest.raises(DisturbanceError, match="at least one"):
        load_disturbances(_write(tmp_path, 'name = "t"\n'))
    with pytest.raises(DisturbanceError, match="not valid TOML"):
        load_disturbances(_write(tmp_path, 'name = \n'))
    with pytest.raises(DisturbanceError, match="no such file.*pushes"):
        load_disturbances("no-such-set")
    assert isinstance(DisturbanceError("x"), ValueError)
    with pytest.raises(DisturbanceError, match="name, a path or a DisturbanceSet"):
        BioloidEnv("flat", disturbances=3)


# ---- draws ----
def test_draws_are_reproducible_and_the_held_out_stream_is_not_trainings():
    dset = load_disturbances("pushes")
    held = dset.held_out(8, seed=0)
    assert held == load_disturbances(DISTURBANCE_DIR / "pushes.toml").held_out(8, seed=0)
    assert held != dset.held_out(8, seed=1)
    assert len({p for e in held for p in e.pushes}) == 8
    assert held != dset.selection(8) and held != dset.confirmation(8) and dset.selection(8) != dset.confirmation(8)
    for e in held:
        (p,) = e.pushes
        assert 20 <= p.step <= 200 and 0.5 <= p.impulse_Ns <= 1.0 and e.simulator == "sim2d"
        assert math.isclose(math.hypot(p.sagittal_Ns, p.lateral_Ns), p.impulse_Ns, rel_tol=1e-12)
        assert math.isclose(math.degrees(math.atan2(p.lateral_Ns, p.sagittal_Ns)) % 360, p.direction_deg)
    # training draws come from env.reset(seed=...): the same seed the same episode, none a held-out one
    env = BioloidEnv("flat", disturbances=dset)
    training = []
    for seed in (0, 1, 0):
        info = env.reset(seed=seed)[1]
        training.append(env.episode_disturbances)
        assert info["disturbances"] == []       # nothing applied before the first phase
    assert training[0] == training[2] != training[1]
    assert not set(training) & set(held)
    # the same draw on both simulators: same steps and directions, each simulator's magnitudes
    for two, three in zip(held, dset.held_out(8, seed=0, simulator="sim3d")):
        (p2,), (p3,) = two.pushes, three.pushes
        assert (p2.step, p2.direction_deg) == (p3.step, p3.direction_deg)
        assert math.isclose(p2.impulse_Ns - 0.5, p3.impulse_Ns - 0.4, abs_tol=1e-12)


def test_sagittal_and_lateral_pushes_stay_in_their_plane_and_fixed_directions_are_exact(tmp_path):
    for direction, axis in (("sagittal", 0), ("lateral", 1)):
        path = _write(tmp_path, f'name = "t"\n{_PUSH}impulse_Ns = {{ value = 1.0, why = "w" }}\n'
                      .replace('"both"', f'"{direction}"').replace("[push]", '[push]\ncount = { value = [1, 3], why = "w" }'))
        episodes = load_disturbances(path).held_out(30)
        pushes = [p for e in episodes for p in e.pushes]
        assert {len(e.pushes) for e in episodes} == {1, 2, 3}
        components = {(abs(p.sagittal_Ns), abs(p.lateral_Ns)) for p in pushes}
        assert components == {(1.0, 0.0)} if axis == 0 else components == {(0.0, 1.0)}
        signs = {math.copysign(1, p.sagittal_Ns if axis == 0 else p.lateral_Ns) for p in pushes}
        assert signs == {-1.0, 1.0}
    assert (Push.toward(3, 0.5, "left").sagittal_Ns, Push.toward(3, 0.5, "left").lateral_Ns) == (0.0, 0.5)
    assert (Push.toward(3, 0.5, "backward").sagittal_Ns, Push.toward(3, 0.5, "backward").lateral_Ns) == (-0.5, 0.0)
    assert Push.toward(3, 0.5, "right").at_impulse(2.0).lateral_Ns == -2.0
    with pytest.raises(ValueError, match="step must be an int"):
        Push.toward(-1, 0.5, "left")


# ---- pushes ----
def test_a_push_changes_the_torsos_velocity_by_impulse_over_mass_in_its_direction():
    model = BipedModel("flat")
    for _ in range(30):
        model.step_control_period()
    before = {(plane.name, name): (tuple(b.velocity), b.angular_velocity)
              for plane in (model.sag, model.lat) for name, b in plane.bodies.items()}
    model.apply_torso_impulse(0.3, -0.2)   # forward and to the robot's right
    m = NOMINAL.torso.mass_kg
    for plane, (dvx, dvy) in ((model.sag, (0.3 / m, 0.0)), (model.lat, (-0.2 / m, 0.0))):
        torso = plane.bodies["torso"]
        (vx, vy), w = before[(plane.name, "torso")]
        assert math.isclose(torso.velocity.x - vx, dvx, rel_tol=1e-9) and math.isclose(torso.velocity.y - vy, dvy, abs_tol=1e-12)
        assert math.isclose(torso.angular_velocity, w, abs_tol=1e-12)   # at its centre of mass: no turn
        for name, b in plane.bodies.items():
            if name != "torso":
                assert (tuple(b.velocity), b.angular_velocity) == before[(plane.name, name)]


def test_info_reports_each_push_at_the_step_and_phase_it_came_and_the_walk_differs_from_there():
    episode = EpisodeDisturbances((Push.toward(10, 0.3, "forward"), Push.toward(17, 0.2, 135.0)))
    pushed, plain = BioloidEnv("flat"), BioloidEnv("flat")
    obs, info = pushed.reset(seed=0, options={"disturbances": episode})
    plain.reset(seed=0)
    assert info["disturbances"] == [] and pushed.episode_disturbances == episode
    for step in range(20):
        phase, cycles = obs["phase"], info["cycles"]
        obs, _, _, _, info = pushed.step(SE_SHORT)
        plain_obs = plain.step(SE_SHORT)[0]
        applied = info["disturbances"]
        assert len(applied) == (step >= 10) + (step >= 17)
        if step in (10, 17):
            record = applied[-1]
            assert (record["kind"], record["step"], record["phase"], record["cycles"]) == ("push", step, phase, cycles)
            assert record["impulse_Ns"] == (0.3 if step == 10 else 0.2)
        same = all(np.array_equal(obs[k], plain_obs[k]) for k in obs)
        assert same == (step < 10), step     # the push acts within its own phase, not before
    assert applied[1]["direction_deg"] == 135.0
    assert math.isclose(applied[1]["sagittal_Ns"], -0.2 / math.sqrt(2)) and math.isclose(applied[1]["lateral_Ns"], 0.2 / math.sqrt(2))


def test_a_big_push_makes_the_nominal_robot_fall_where_it_walked_without():
    env = BioloidEnv("flat")
    env.reset(seed=0)
    assert env.walk_fixed(_constant, 300)[0] == 300 and not env.fallen
    for direction in ("forward", "left"):
        env.reset(seed=0, options={"disturbances": EpisodeDisturbances((Push.toward(50, 2.0, direction),))})
        walked, _ = env.walk_fixed(_constant, 300)
        assert env.fallen and 50 <= walked < 70, (direction, walked)
        assert env._info()["disturbances"][0]["step"] == 50


def test_pushes_walk_the_seesaw_but_ground_changes_do_not():
    env = BioloidEnv("seesaw", disturbances="pushes")
    env.reset(seed=0)
    assert env.episode_disturbances.pushes
    with pytest.raises(ValueError, match="seesaw"):
        BioloidEnv("seesaw", disturbances="ground")
    with pytest.raises(ValueError, match="seesaw"):
        env.reset(seed=0, options={"disturbances": EpisodeDisturbances(ground=(GroundChange("step", 0.5, height_m=0.003),))})
    with pytest.raises(ValueError, match="EpisodeDisturbances"):
        env.reset(seed=0, options={"disturbances": [Push.toward(3, 1.0, "left")]})
    with pytest.raises(ValueError, match="sim3d"):
        env.reset(seed=0, options={"disturbances": load_disturbances("pushes").held_out(1, simulator="sim3d")[0]})


# ---- ground changes ----
def test_ground_changes_shape_the_sagittal_floor_and_leave_the_standing_floor_and_the_lateral_plane_alone():
    changes = (GroundChange("step", 0.5, height_m=0.004), GroundChange("slope", 1.0, length_m=0.2, grade_deg=3.0),
               GroundChange("friction", 0.7, length_m=0.2, friction_scale=0.5))
    pieces = T.surface_profile(None, changes)
    def height(x):   # the floor's top under x
        return next(a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0]) for a, b, _ in pieces if a[0] <= x < b[0])
    rise = 0.2 * math.tan(math.radians(3.0))
    assert height(0.0) == 0.0 and height(0.49) == 0.0 and height(0.51) == 0.004
    assert math.isclose(height(1.1), 0.004 + rise / 2) and math.isclose(height(2.0), 0.004 + rise)
    assert [s for a, b, s in pieces if a[0] >= 0.7 and b[0] <= 0.9] == [0.5] and \
        {s for a, b, s in pieces if not (a[0] >= 0.7 and b[0] <= 0.9)} == {1.0}
    assert any(a[0] == b[0] == 0.5 for a, b, _ in pieces)     # the step's riser
    model = BipedModel("flat", ground=changes)
    assert model.sag.ground.frictions.count(0.5) == 1 and len(model.sag.ground.parts) == 3
    assert model.lat.ground.segments == BipedModel("flat").lat.ground.segments
    with pytest.raises(ValueError, match="seesaw"):
        BipedModel("seesaw", ground=changes)
    # an uneven floor keeps its bumps, the changes added on top of them
    floor = NOMINAL.replace("floor.unevenness_m", 0.0015).floor
    bumps = T.surface_profile(floor, ())
    segments, r, _ = T.ground_segments(floor)
    assert [((a[0], a[1] - r), (b[0], b[1] - r)) for a, b, _ in bumps] == segments   # the floor ground_segments makes
    both = T.surface_profile(floor, changes[:1])
    assert len(both) == len(bumps) + 2     # the piece at 0.5 m split, and the riser
    assert [p for p in both if p[1][0] < 0.5] == [p for p in bumps if p[1][0] < 0.5]
    assert [(a[0], round(a[1] - 0.004, 12)) for a, _, _ in both if a[0] > 0.5] == \
        [(a[0], round(a[1], 12)) for a, _, _ in bumps if a[0] > 0.5]


def test_a_step_up_is_in_the_floor_the_robot_walks_on():
    env = BioloidEnv("flat")
    env.reset(seed=0)
    env.walk_fixed(_constant, 300)
    walked_plain = env.model.distance_m
    env.reset(seed=0, options={"disturbances": EpisodeDisturbances(ground=(GroundChange("step", 0.3, height_m=0.012),))})
    walked, _ = env.walk_fixed(_constant, 300)
    assert env.fallen and env.model.distance_m < walked_plain     # a 12 mm step trips SE_short
    assert env._info()["disturbances"] == [{"kind": "step", "at_m": 0.3, "height_m": 0.012}]


# ---- the walks ----
def _set_file(tmp_path):
    """A set with pushes (two kinds, up to three an episode, some early) and ground changes."""
    return _write(tmp_path, 'name = "mixed"\n'
                  '[[push]]\ncount = { value = [1, 2], why = "w" }\nstep = { value = [0, 30], why = "w" }\n'
                  'direction = { value = "both", why = "w" }\nimpulse_Ns = { value = [0.1, 0.6], why = "w" }\n'
                  '[[push]]\nstep = { value = [30, 60], why = "w" }\ndirection = { value = "lateral", why = "w" }\n'
                  'impulse_Ns = { value = [0.2, 0.5], why = "w" }\n'
                  '[[ground]]\nkind = "step"\nat_m = { value = [0.15, 0.3], why = "w" }\nheight_m = { value = [-0.003, 0.003], why = "w" }\n'
                  '[[ground]]\nkind = "friction"\nat_m = { value = [0.1, 0.3], why = "w" }\nlength_m = { value = 0.2, why = "w" }\n'
                  'friction_scale = { value = [0.3, 0.6], why = "w" }\n')


# (terrain, family, disturbances, policy, max_steps): pushes alone, ground alone, both, a fall
_CASES = [
    ("flat", "bioloid", "pushes", lambda *k: SE_SHORT, 300),
    ("flat", None, "ground", _steady, 300),
    ("uphill", "bioloid", "mixed", _steady, 80),
    ("flat", "bioloid", "mixed", _falling, 120),
    ("seesaw", None, "pushes", lambda *k: {"action": 0, "bias_cdeg": [0.0] * 7}, 100),
]


def _envs(tmp_path, terrain, family, disturbances, count):
    dset = load_disturbances(_set_file(tmp_path) if disturbances == "mixed" else disturbances)
    kwargs = {"robots": family} if family else {}
    return [BioloidEnv(terrain, disturbances=dset, **kwargs) for _ in range(count)]


def _state(env):
    return _after_walk(env), env._disturbance_log, env._pushes


def _episodes(env, seed):
    """reset(seed)'s own draw, and a given one with pushes just before and at the first step."""
    yield {}
    episode = env.disturbances.held_out(1, seed, "sim2d")[0]
    yield {"disturbances": EpisodeDisturbances((Push.toward(0, 0.3, "left"), Push.toward(1, 0.2, "forward"),
                                                Push.toward(1, 0.1, 200.0), *episode.pushes), episode.ground)}


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python loop exists")
@pytest.mark.parametrize("terrain, family, disturbances, policy, max_steps", _CASES)
def test_walk_fixed_in_c_with_disturbances_is_its_python_loop(tmp_path, terrain, family, disturbances, policy,
                                                               max_steps):
    envs = _envs(tmp_path, terrain, family, disturbances, 2)
    applied = 0
    for seed in (11, 12):
        for options in _episodes(envs[0], seed):
            for env in envs:
                env.reset(seed=seed, options=options)
            assert envs[0].model.accelerated
            keys = [[], []]
            walks = [envs[0].walk_fixed(policy, max_steps, keys[0]), envs[1]._walk_fixed_python(policy, max_steps, keys[1])]
            assert walks[0] == walks[1] and walks[0][0] > 0 and keys[0] == keys[1]
            assert _state(envs[0]) == _state(envs[1])
            applied += sum(d["kind"] == "push" for d in envs[0]._disturbance_log)
            if not (envs[0].fallen or envs[0].crossed):   # and walking on is the same walk
                for env, walk in zip(envs, (envs[0].walk_fixed, envs[1]._walk_fixed_python)):
                    walk(policy, 5)
                assert _state(envs[0]) == _state(envs[1])
    assert applied >= 4


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python loop exists")
@pytest.mark.parametrize("terrain, family, disturbances, policy, max_steps", _CASES)
def test_walk_learning_in_c_with_disturbances_is_its_python_loop_and_the_step_by_step_walk(
        tmp_path, terrain, family, disturbances, policy, max_steps):
    envs = _envs(tmp_path, terrain, family, disturbances, 3)
    for seed in (11, 12):
        for options in _episodes(envs[0], seed):
            agents = [_Learning(policy) for _ in envs]
            observations = [env.reset(seed=seed, options=options)[0] for env in envs]
            walks = [envs[0].walk_learning(agents[0].act, agents[0].learn, max_steps),
                     envs[1]._walk_learning_python(agents[1].act, agents[1].learn, max_steps),
                     _learning_step_by_step(envs[2], agents[2], max_steps, observations[2])]
            assert walks[0] == walks[1] == walks[2] and walks[0][0] > 0
            assert agents[0].calls == agents[1].calls == agents[2].calls
            assert _state(envs[0]) == _state(envs[1]) == _state(envs[2])


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python loop exists")
def test_a_walk_cut_short_by_max_steps_at_a_push_leaves_it_for_the_next_walk():
    episode = EpisodeDisturbances((Push.toward(20, 0.4, "left"),))
    envs = [BioloidEnv("flat", robots="bioloid") for _ in range(2)]
    for env in envs:
        env.reset(seed=3, options={"disturbances": episode})
    assert envs[0].walk_fixed(_steady, 20) == envs[1]._walk_fixed_python(_steady, 20)
    assert envs[0]._disturbance_log == [] and envs[0]._next_push_step == 20   # not walked: not applied
    assert envs[0].walk_fixed(_steady, 30) == envs[1]._walk_fixed_python(_steady, 30)
    assert _state(envs[0]) == _state(envs[1]) and envs[0]._disturbance_log[0]["step"] == 20


def test_no_disturbances_is_the_walk_without_them():
    envs = [BioloidEnv("flat", robots="bioloid"), BioloidEnv("flat", robots="bioloid")]
    envs[0].reset(seed=5)
    envs[1].reset(seed=5, options={"disturbances": EpisodeDisturbances()})
    assert envs[0].walk_fixed(_steady, 300) == envs[1]._walk_fixed_python(_steady, 300)
    assert _after_walk(envs[0]) == _after_walk(envs[1]) and envs[0]._info()["disturbances"] == []


@pytest.mark.parametrize("name", ["pushes", "ground"])
def test_gymnasiums_checker_passes_with_disturbances_on(name):
    check_env(BioloidEnv("flat", disturbances=name), skip_render_check=False)
