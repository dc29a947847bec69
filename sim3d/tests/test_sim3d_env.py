"""sim3d behind sim2d's interfaces: the Gymnasium envs (checker, spaces, determinism) and the
host's --sim switch."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim2d
import sim3d
from sim3d.env import Bioloid3DEnv
from sim_helpers import rollout

ZERO_BIAS = np.zeros(7, np.float32)


@pytest.mark.parametrize("env_id", [v[0] for v in sim3d.ENV_IDS.values()])
def test_every_registered_sim3d_env_passes_gymnasiums_checker(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


def test_the_ids_time_limits_and_spaces_are_sim2ds():
    for terrain, (id3, steps3) in sim3d.ENV_IDS.items():
        id2, steps2 = sim2d.ENV_IDS[terrain]
        assert id3 == id2.replace("sim2d/", "sim3d/") and steps3 == steps2
        assert gym.spec(id3).max_episode_steps == steps2
    e2, e3 = sim2d.BioloidEnv("flat"), Bioloid3DEnv("flat")
    assert e3.observation_space == e2.observation_space
    assert e3.action_space == e2.action_space


def test_same_seed_and_actions_replay_identically_even_with_sensor_noise():
    rng = np.random.default_rng(5)
    actions = [(int(rng.integers(16)), rng.normal(0, 150, 7).astype(np.float32)) for _ in range(8)]
    first = rollout(Bioloid3DEnv, 3, actions, noise=50.0)
    assert len(first) > 1
    assert rollout(Bioloid3DEnv, 3, actions, noise=50.0) == first
    assert rollout(Bioloid3DEnv, 4, actions, noise=50.0) != first  # the seed reaches the sensor noise


def test_the_env_walks_sim3ds_model_not_sim2ds():
    from sim3d.model import Bioloid3D
    env = Bioloid3DEnv("flat")
    env.reset(seed=0)
    assert isinstance(env.model, Bioloid3D)
    two = sim2d.BioloidEnv("flat")
    obs2, _ = two.reset(seed=0)
    obs3, _ = env.reset(seed=0)
    assert obs2["forces_mN"].tolist() != obs3["forces_mN"].tolist()


def test_sim2ds_pymunk_settings_are_refused_not_ignored():
    with pytest.raises(ValueError, match="physics= sets sim2d's pymunk solver"):
        Bioloid3DEnv("flat", physics=sim2d.PhysicsSettings(substeps=2))


def test_stepping_after_the_episode_ended_says_so():
    env = Bioloid3DEnv("flat")
    env.reset(seed=0)
    term = False
    for _ in range(300):
        # the long lateral action, held: the robot tips over its sole's edge sooner or later
        _, _, term, _, info = env.step({"action": 9, "bias_cdeg": np.full(7, -3000.0, np.float32)})
        if term:
            break
    assert term and info["fallen"]
    with pytest.raises(RuntimeError, match="fallen"):
        env.step({"action": 0, "bias_cdeg": ZERO_BIAS})


def test_the_host_trains_and_evaluates_on_sim3d_when_asked():
    from bipedq.errors import UserError
    from bipedq import envs
    assert isinstance(envs.make_env("flat", sim="sim3d"), Bioloid3DEnv)
    assert type(envs.make_env("flat")) is sim2d.BioloidEnv
    with pytest.raises(UserError, match="unknown simulator 'sim4d'"):
        envs.make_env("flat", sim="sim4d")


def test_a_gif_of_a_sim3d_walk_is_rendered_offscreen(tmp_path):
    # make setup installs OSMesa, so the frames must render here; where no GL exists the
    # command says so instead (sim3d.render.RenderUnavailable)
    from PIL import Image

    from sim3d import gif
    out = tmp_path / "walk.gif"
    assert gif.main(["--phases", "3", "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 4 and im.size == (480, 360)
        im.seek(3)
        assert len(im.convert("L").getcolors()) > 8, "a blank frame"   # distinct grey levels
