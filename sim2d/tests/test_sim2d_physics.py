"""sim2d.PhysicsSettings: the solver's settings are a parameter of the model and the env (no
module constant patched at run time). The default is the model as it was; another setting
changes the run, on both the C and the Python path alike; a bad value is refused by name."""
import numpy as np
import pytest

import sim2d
from sim2d import hotpath
from sim_helpers import gait_run
from sim2d.env import BioloidEnv
from sim2d.model import BipedModel, PhysicsSettings


def env_run(env, steps=40, action=12):
    obs, info = env.reset(seed=4)
    out = [(obs["forces_mN"].tolist(), obs["state"], info["distance_m"])]
    for _ in range(steps):
        obs, r, term, _, info = env.step({"action": action, "bias_cdeg": np.zeros(7, np.float32)})
        out.append((obs["forces_mN"].tolist(), obs["state"], r, info["distance_m"]))
        if term:
            break
    return out


def test_physics_settings_is_exported_and_its_default_is_the_documented_model():
    assert sim2d.PhysicsSettings is PhysicsSettings
    p = PhysicsSettings()
    assert (p.substeps, p.solver_iterations, p.collision_slop_m, p.collision_bias) == (1, 10, 0.0005, None)
    assert p.physics_dt_s == 0.01
    m = BipedModel("flat", physics=PhysicsSettings(solver_iterations=30, collision_slop_m=0.002,
                                                    collision_bias=0.1))
    for plane in (m.sag, m.lat):
        assert plane.space.iterations == 30
        assert plane.space.collision_slop == 0.002
        assert plane.space.collision_bias == 0.1
    default_bias = BipedModel("flat").sag.space.collision_bias
    assert 0.0017 < default_bias < 0.0019   # pymunk's own, left alone by collision_bias=None


def test_the_default_settings_give_the_no_argument_run():
    assert gait_run(BipedModel("flat", physics=PhysicsSettings()), 300) == gait_run(BipedModel("flat"), 300)
    assert env_run(BioloidEnv("flat", physics=PhysicsSettings())) == env_run(BioloidEnv("flat"))


@pytest.mark.parametrize("physics", [PhysicsSettings(solver_iterations=30), PhysicsSettings(substeps=2),
                                     PhysicsSettings(collision_slop_m=0.002),
                                     PhysicsSettings(collision_bias=0.1)])
def test_a_non_default_setting_changes_the_run(physics):
    base = gait_run(BipedModel("flat"), 300)
    assert gait_run(BipedModel("flat", physics=physics), 300) != base
    assert env_run(BioloidEnv("flat", physics=physics)) != env_run(BioloidEnv("flat"))


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python path exists")
@pytest.mark.parametrize("physics", [PhysicsSettings(substeps=3), PhysicsSettings(solver_iterations=30,
                                                                                  collision_bias=1e-4)])
def test_the_c_hot_path_honours_the_settings_bit_identically(physics):
    runs = []
    for accelerated in (True, False):
        m = BipedModel("flat", rng=np.random.default_rng(3), accelerated=accelerated, physics=physics)
        assert m.accelerated == accelerated
        runs.append(gait_run(m, 300))
    assert runs[0] == runs[1]


@pytest.mark.parametrize("field, value", [
    ("substeps", 0), ("substeps", -1), ("substeps", 1.5), ("substeps", True),
    ("solver_iterations", 0), ("collision_slop_m", -0.001), ("collision_slop_m", float("nan")),
    ("collision_bias", -0.1), ("collision_bias", 1.5), ("collision_bias", "soft")])
def test_a_bad_setting_is_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"PhysicsSettings.{field} "):
        PhysicsSettings(**{field: value})


def test_the_model_and_the_env_take_only_physics_settings():
    with pytest.raises(ValueError, match="physics must be a sim2d.PhysicsSettings"):
        BipedModel("flat", physics={"substeps": 2})
    with pytest.raises(ValueError, match="physics must be a sim2d.PhysicsSettings"):
        BioloidEnv("flat", physics=2)
    with pytest.raises(Exception):   # frozen: a setting is changed by building a new one
        PhysicsSettings().substeps = 2
