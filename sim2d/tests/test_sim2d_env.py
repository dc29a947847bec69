"""The Gymnasium envs: API conformance, determinism, Eq. 9 reward, the time limits."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim2d
from bipedq_core import chain
from bipedq_core import profile as P
from bipedq_core import task
from sim2d import hotpath
from sim2d.env import BioloidEnv, in_stable_region, reward_eq9
from sim2d.terrain import SEESAW_FINISH_M
from sim_helpers import rollout

ZERO_BIAS = np.zeros(7, np.float32)


@pytest.mark.parametrize("env_id", [v[0] for v in sim2d.ENV_IDS.values()])
def test_every_registered_env_passes_gymnasiums_checker(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=False)


def test_time_limits_are_the_papers_episode_lengths():
    assert gym.spec("sim2d/BioloidFlat-v0").max_episode_steps == 300
    for name in ("Uphill", "Downhill", "Seesaw"):
        assert gym.spec(f"sim2d/Bioloid{name}-v0").max_episode_steps == 100


def test_same_seed_and_actions_replay_identically_even_with_sensor_noise():
    rng = np.random.default_rng(5)
    actions = [(int(rng.integers(16)), rng.normal(0, 150, 7).astype(np.float32)) for _ in range(25)]
    first = rollout(BioloidEnv, 3, actions, noise=50.0)
    assert rollout(BioloidEnv, 3, actions, noise=50.0) == first
    assert rollout(BioloidEnv, 4, actions, noise=50.0) != first  # the seed reaches the sensor noise


def test_reset_rebuilds_the_world_so_a_second_episode_replays_the_first():
    env = BioloidEnv("seesaw")
    actions = [(4, ZERO_BIAS)] * 8
    runs = []
    for _ in range(2):
        env.reset(seed=11)
        runs.append([env.step({"action": a, "bias_cdeg": b})[0]["forces_mN"].tolist() for a, b in actions])
    assert runs[0] == runs[1]


def test_reset_settles_in_the_stand_pose_and_returns_phase_one():
    env = BioloidEnv("flat")
    obs, info = env.reset(seed=0)
    assert obs["phase"] == 1 and info["cycles"] == P.GAIT_SETTLE_CYCLES
    assert not info["fallen"] and obs["state"] != chain.FALLEN
    weight_mN = sim2d.body.TOTAL_MASS_KG * sim2d.body.GRAVITY_M_S2 * 1000
    assert sum(obs["forces_mN"]) == pytest.approx(weight_mN, rel=0.05)


def test_one_env_step_runs_one_whole_gait_phase():
    env = BioloidEnv("flat")
    env.reset(seed=0)
    _, _, _, _, info = env.step({"action": 4, "bias_cdeg": ZERO_BIAS})
    assert info["cycles"] == P.GAIT_SETTLE_CYCLES + P.GAIT_PHASE_CYCLES[0]
    obs, _, _, _, info = env.step({"action": 4, "bias_cdeg": ZERO_BIAS})
    assert obs["phase"] == 3 and info["cycles"] == P.GAIT_SETTLE_CYCLES + sum(P.GAIT_PHASE_CYCLES[:2])


def test_reward_is_eq9():
    centre = 4 * 9 + 4
    calm = chain.Perception(0, centre, 10, -10, False)
    assert in_stable_region(centre) and reward_eq9(calm, 2, 0.3) == 0.0
    off = chain.Perception(0, 0, -300, -400, False)       # 50 mm from the ideal (0, 0)
    assert reward_eq9(off, 2, 0.3) == pytest.approx(-0.3 * 5.0)
    assert reward_eq9(chain.Perception(0, 81, 0, 0, True), 2, 0.3) == -10.0


def test_the_registered_envs_reward_with_the_learners_lambda():
    # bipedq trains with task.REWARD_LAMBDA; gym.make must hand out the same Eq. 9.
    assert task.REWARD_LAMBDA == 0.1
    assert gym.make("sim2d/BioloidFlat-v0").unwrapped.reward_lambda == task.REWARD_LAMBDA
    assert BioloidEnv("seesaw").reward_lambda == task.REWARD_LAMBDA


def test_the_open_loop_gait_walks_with_some_constant_actions_and_falls_with_others():
    """Something to learn: N_long (5) walks 120 phases forward, W_short (8) falls within a few
    cycles of the gait, and the fall comes from the action, not from the start."""
    outcomes = {}
    for a in (5, 8):
        env = BioloidEnv("flat")
        env.reset(seed=0)
        for n in range(1, 121):
            _, _, term, _, info = env.step({"action": a, "bias_cdeg": ZERO_BIAS})
            if term:
                break
        outcomes[a] = (n, info["distance_m"], term)
    assert outcomes[5][0] == 120 and not outcomes[5][2] and outcomes[5][1] > 1.0, outcomes
    assert outcomes[8][2] and 7 <= outcomes[8][0] <= 30, outcomes
    assert info["fallen"] and not info["crossed"]
    with pytest.raises(RuntimeError, match="fallen"):
        env.step({"action": 8, "bias_cdeg": ZERO_BIAS})


def test_the_seesaw_board_passes_fig10s_three_stages_and_the_episode_ends_crossed():
    env = BioloidEnv("seesaw")
    env.reset(seed=0)
    stages = set()
    for _ in range(100):
        _, _, term, _, info = env.step({"action": 0, "bias_cdeg": ZERO_BIAS})   # E_short
        stages.add(info["board_stage"])
        if term:
            break
    assert stages == {0, 1, 2}
    # E_short walks the 2.5-deg board to its far end: the episode ends there, not as a fall
    assert term and info["crossed"] and not info["fallen"], info
    assert info["distance_m"] >= SEESAW_FINISH_M
    with pytest.raises(RuntimeError, match="crossed"):
        env.step({"action": 0, "bias_cdeg": ZERO_BIAS})


def test_only_the_seesaw_ends_at_a_distance():
    env = BioloidEnv("flat")
    env.reset(seed=0)
    for _ in range(100):
        _, _, term, _, info = env.step({"action": 0, "bias_cdeg": ZERO_BIAS})
    assert not term and not info["crossed"] and info["distance_m"] > SEESAW_FINISH_M


@pytest.mark.parametrize("kwargs, message", [
    ({"terrain": "ice"}, "unknown terrain"),
    ({"terrain": "uphill", "slope_deg": 40}, "slope_deg"),
    ({"terrain": "flat", "slope_deg": 5}, "slope_deg"),
    ({"reward_lambda": 0.9}, "reward_lambda"),
    ({"sensor_noise_mN": -1}, "sensor_noise_mN"),
])
def test_bad_constructor_arguments_are_refused_clearly(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BioloidEnv(**kwargs)


def test_bad_actions_are_refused_clearly():
    env = BioloidEnv("flat")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action index"):
        env.step({"action": 16, "bias_cdeg": ZERO_BIAS})
    with pytest.raises(ValueError, match="bias_cdeg"):
        env.step({"action": 1, "bias_cdeg": np.zeros(3)})
    for bad in (np.inf, -np.inf, np.nan):
        bias = np.zeros(7)
        bias[3] = bad
        with pytest.raises(ValueError, match="7 finite numbers"):
            env.step({"action": 1, "bias_cdeg": bias})
    _, _, _, _, info = env.step({"action": 1, "bias_cdeg": [0.5, 1.5, -0.5, -2.5, 2.4, 0, 0]})
    assert not info["fallen"]       # a refused action changed nothing: the episode goes on


def test_rgb_array_draws_both_planes():
    env = BioloidEnv("seesaw", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (320, 640, 3) and frame.dtype == np.uint8
    left, right = frame[:, :320], frame[:, 320:]
    robot = np.array([40, 70, 160])
    assert (left == robot).all(axis=2).sum() > 100 and (right == robot).all(axis=2).sum() > 100


def test_a_good_action_walks_the_whole_300_phase_episode_on_flat_ground():
    env = gym.make("sim2d/BioloidFlat-v0")
    env.reset(seed=0)
    for n in range(1, 400):
        _, _, term, trunc, info = env.step({"action": 5, "bias_cdeg": ZERO_BIAS})  # N_long
        if term or trunc:
            break
    assert trunc and not term and n == 300
    assert info["distance_m"] > 2.0


def test_the_envs_per_cycle_fall_check_is_exactly_perceives():
    from sim2d.model import fallen_by_registers
    rng = np.random.default_rng(0)
    for _ in range(20000):
        forces = rng.integers(0, 3000, 8) * rng.integers(0, 2, 8)
        pitch, roll = rng.integers(-4000, 4000, 2), rng.integers(-4000, 4000, 2)
        args = (forces.tolist(), pitch.tolist(), roll.tolist())
        assert fallen_by_registers(*args) == chain.perceive(*args).fallen, args


def test_the_gif_command_writes_an_animated_episode(tmp_path):
    from PIL import Image

    from sim2d import gif
    out = tmp_path / "episode.gif"
    assert gif.main(["--terrain", "seesaw", "--phases", "3", "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 4 and im.size == (640, 320)


def test_the_profiles_keyframes_are_what_sim2d_gait_derives():
    from sim2d import gait
    frames, stand = gait.keyframes()
    assert [list(f) for f in P.GAIT_KEYFRAMES] == frames
    assert list(P.GAIT_STAND_POSE) == stand == list(P.GAIT_SAFE_POSE)


def _after_walk(env):
    """Everything a walk leaves in the env and its model, the noise generator's place included."""
    m = env.model
    pending = [[list(goals), periods] for goals, periods in m._unmodelled_pending]
    return (env._steps, env.clock.phase, env.clock.cycle_in_phase, tuple(env.clock.phase_cycles),
            env.perception, env.registers, env.fallen, env.crossed, list(m.goals), m.cycles, pending,
            m.present_unmodelled, m.distance_m, m.rng.bit_generator.state)


def _steady(phase, state, stage):
    """A policy that walks: SE_short, its bias by state and stage."""
    return {"action": 14, "bias_cdeg": [(state % 5 - 2) * 40.0, stage * 30.0, 0, 0, -25.5, 0, 0]}


def _falling(phase, state, stage):
    return {"action": (3 * phase + state + 5 * stage) % 16, "bias_cdeg": [150.0 * (state % 3)] * 7}


def _start_gait():
    from sim2d.gait import GaitTable, StartCycle
    base = GaitTable.profile()
    return base.replace(start=(StartCycle(phase_cycles=(24, 12, 12, 11, 12, 12, 11)), StartCycle()),
                        extra_settle_cycles=7)


# The C walks' cases: (terrain, family, policy, max_steps, gait)
_C_WALK_CASES = [
    ("flat", "bioloid", _steady, 300, None),        # noisy sensors, the whole episode
    ("flat", "bioloid", _falling, 300, None),       # a fall mid-chunk: the generator rewound
    ("seesaw", "bioloid", lambda *k: {"action": 0, "bias_cdeg": [0.0] * 7}, 100, None),  # the far end
    ("uphill", "bioloid", _steady, 37, None),       # stopped within a chunk of noise
    ("downhill", None, _steady, 45, None),          # the nominal robot: no sensor noise
    ("flat", "bioloid", _steady, 60, _start_gait()),  # start cycles with their own phase cycles
]


def _envs(terrain, family, gait, count):
    kwargs = {"robots": family} if family else {}
    if gait is not None:
        kwargs["gait"] = gait
    return [BioloidEnv(terrain, **kwargs) for _ in range(count)]


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python loop exists")
@pytest.mark.parametrize("terrain, family, policy, max_steps, gait", _C_WALK_CASES)
def test_walk_fixed_in_c_leaves_what_its_python_loop_leaves(terrain, family, policy, max_steps, gait):
    envs = _envs(terrain, family, gait, 2)
    for seed in (11, 12):
        for env in envs:
            env.reset(seed=seed)
        assert envs[0].model.accelerated
        c_walk = envs[0].walk_fixed(policy, max_steps)
        py_walk = envs[1]._walk_fixed_python(policy, max_steps)
        assert c_walk == py_walk and c_walk[0] > 0
        assert _after_walk(envs[0]) == _after_walk(envs[1])
        if not (envs[0].fallen or envs[0].crossed):   # and stepping on from there is the same walk
            for a in range(3):
                steps = [env.step({"action": 14 - a, "bias_cdeg": ZERO_BIAS}) for env in envs]
                assert repr(steps[0][:4]) == repr(steps[1][:4])
            assert _after_walk(envs[0]) == _after_walk(envs[1])


class _Learning:
    """A policy that changes at every phase, as a learner's does: a base policy's action with
    a bias that turns on the phases asked and the last reward; every call to it recorded."""

    def __init__(self, base):
        self.base, self.calls, self.last_reward = base, [], 0.0

    def act(self, phase, state, stage):
        self.calls.append(("act", phase, state, stage))
        action = self.base(phase, state, stage)
        bias = list(action["bias_cdeg"])
        bias[1] += (len(self.calls) % 5 - 2) * 15.0 + 10.0 * self.last_reward
        bias[2] += 0.5 * (len(self.calls) % 4)        # halves: rounded to even
        # a learner's float64 array (goals made in C), and now and then a list (the env's path)
        return {"action": action["action"], "bias_cdeg": bias if len(self.calls) % 3 == 0 else np.array(bias)}

    def learn(self, reward, phase, state, stage, terminal):
        self.calls.append(("learn", reward, phase, state, stage, terminal))
        self.last_reward = reward


def _learning_step_by_step(env, agent, max_steps, obs):
    """walk_learning's walk through step(), from reset()'s observation."""
    steps, total = 0, 0.0
    while steps < max_steps:
        obs, reward, terminated, _, _ = env.step(agent.act(obs["phase"], obs["state"], obs["stage"]))
        agent.learn(reward, obs["phase"], obs["state"], obs["stage"], terminated)
        steps, total = steps + 1, total + reward
        if terminated:
            break
    return steps, total


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python loop exists")
@pytest.mark.parametrize("terrain, family, policy, max_steps, gait", _C_WALK_CASES)
def test_walk_learning_in_c_is_its_python_loop_and_the_step_by_step_walk(terrain, family, policy, max_steps,
                                                                         gait):
    # A learner's episode: asked at every phase, told each phase's reward and next (phase,
    # state, stage) before the next is asked. The C walk, its Python loop and step() give the
    # same calls, walk and return, and leave the env and model the same.
    envs = _envs(terrain, family, gait, 3)
    ended = set()
    for seed in (11, 12):
        agents = [_Learning(policy) for _ in envs]
        observations = [env.reset(seed=seed)[0] for env in envs]
        assert envs[0].model.accelerated
        walks = [envs[0].walk_learning(agents[0].act, agents[0].learn, max_steps),
                 envs[1]._walk_learning_python(agents[1].act, agents[1].learn, max_steps),
                 _learning_step_by_step(envs[2], agents[2], max_steps, observations[2])]
        assert walks[0] == walks[1] == walks[2] and walks[0][0] > 0
        assert agents[0].calls == agents[1].calls == agents[2].calls
        assert sum(call[0] == "act" for call in agents[0].calls) == walks[0][0]   # asked at every phase
        assert _after_walk(envs[0]) == _after_walk(envs[1]) == _after_walk(envs[2])
        ended.add("fallen" if envs[0].fallen else "crossed" if envs[0].crossed else "walked")
    expected = {"seesaw": "crossed", "flat": "fallen" if policy is _falling else "walked"}.get(terrain, "walked")
    assert expected in ended


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python loop exists")
def test_a_gait_beyond_the_firmwares_counts_has_its_learning_walks_goals_made_by_the_env():
    # The firmware's goal positions read a keyframe as uint16 counts: a gait with a count
    # outside them (clamped by the servo limits either way) walks its goals through the
    # env's own path, the same walk as the Python loop.
    from sim2d.gait import GaitTable
    base = GaitTable.profile()
    frames = [list(f) for f in base.keyframes]
    frames[2][10] = -40                       # hip_pitch_r of phase 3: below 0 counts

    def lean_back(phase, state, stage):       # in phase 3, leg_r's bias moves that servo about +300
        action = _steady(phase, state, stage)  # counts: -40 + 300 = 260, a keyframe read as 0 would give 300
        if phase == 3:
            action["bias_cdeg"][1] = -8800.0
        return action
    gait = base.replace(keyframes=tuple(tuple(f) for f in frames))
    envs = [BioloidEnv("flat", robots="bioloid", gait=gait) for _ in range(2)]
    agents = [_Learning(lean_back) for _ in envs]
    for env in envs:
        env.reset(seed=3)
    walks = [envs[0].walk_learning(agents[0].act, agents[0].learn, 40),
             envs[1]._walk_learning_python(agents[1].act, agents[1].learn, 40)]
    assert walks[0] == walks[1] and walks[0][0] > 3 and agents[0].calls == agents[1].calls
    assert envs[0]._fixed_walk[0].goals_in_c is False
    assert _after_walk(envs[0]) == _after_walk(envs[1])


@pytest.mark.skipif(not hotpath.AVAILABLE, reason="no C compiler: only the Python loop exists")
def test_a_policy_that_raises_mid_walk_leaves_the_c_walk_where_the_python_loop_leaves_it():
    def policy(phase, state, stage):       # walks, until the walk meets phase 5 a third time
        seen.append(phase)
        if seen.count(5) == 3:
            return {"action": 99, "bias_cdeg": [0.0] * 7}
        return _steady(phase, state, stage)
    envs = [BioloidEnv("flat", robots="bioloid") for _ in range(2)]
    for env, walk in zip(envs, (envs[0].walk_fixed, envs[1]._walk_fixed_python)):
        seen = []
        env.reset(seed=4)
        with pytest.raises(ValueError, match="action index"):
            walk(policy, 300)
    assert envs[0]._steps > 6
    assert _after_walk(envs[0]) == _after_walk(envs[1])
