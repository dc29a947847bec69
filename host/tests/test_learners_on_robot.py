"""What learning on the robot needs of the learners and the trainer, on the toy env (no
firmware): a step the env flags `fallback` is not learned from, and --init starts a learner
from a trained run (checkpoint or table)."""
from __future__ import annotations

import numpy as np
import pytest

from learners_toyenv import ToyEnv, toy_factory

from bipedq.errors import UserError
from bipedq.learners import common
from bipedq.training import episode_loop
from bipedq import training
from bipedq.learners.daq import DAQ


class FallbackEveryOther(ToyEnv):
    """Every second step is flagged as the firmware's own action (RobotEnv's info)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        self.flagged = getattr(self, "flagged", 0) + 1
        return obs, reward, terminated, truncated, {**info, "fallback": self.flagged % 2 == 0}


def test_a_step_flagged_fallback_is_not_learned_from(monkeypatch):
    learned = []
    daq_learn = DAQ.learn
    monkeypatch.setattr(DAQ, "learn", lambda self, *a: (learned.append(a), daq_learn(self, *a)))
    r = episode_loop.run_episode(FallbackEveryOther(), DAQ(), 0, 0, 40)
    assert r.steps > 2
    assert r.fallback_steps == r.steps // 2
    assert len(learned) == r.steps - r.fallback_steps


def _trained(tmp_path, algo="daq"):
    cfg = training.RunConfig(algo=algo, terrain="flat", episodes=30, seed=2, eval_every=10)
    training.train(cfg, tmp_path / algo, progress=False, env_factory=toy_factory, generation=3)
    return tmp_path / algo


def test_init_starts_from_the_runs_best_policy_or_its_table(tmp_path):
    run = _trained(tmp_path)
    meta, _ = training.read_checkpoint(run / "checkpoint.npz")
    learner = DAQ()
    assert training.init_learner(learner, run) == 30
    assert np.array_equal(learner.q, meta["best_arrays"]["q"])
    table_only = tmp_path / "table_only"
    table_only.mkdir()
    (table_only / "table.bin").write_bytes((run / "table.bin").read_bytes())
    from_table = DAQ()
    assert training.init_learner(from_table, table_only) == 0
    greedy = lambda q: q.argmax(axis=-1)   # noqa: E731 the quantised table keeps every greedy action
    assert np.array_equal(greedy(from_table.q), greedy(learner.q))
    caq = training.make_learner(training.RunConfig(algo="caq", terrain="flat", episodes=1))
    training.init_learner(caq, run)         # a DAQ run starts CAQ with no bias
    assert np.array_equal(caq.q, learner.q) and not caq.bias_mean_cdeg.any()
    with pytest.raises(UserError, match="neither checkpoint.npz nor table.bin"):
        training.init_learner(DAQ(), tmp_path / "nothing")


def test_a_run_from_init_continues_exploration_from_the_init_runs_episodes(tmp_path):
    run = _trained(tmp_path)
    cfg = training.RunConfig(algo="daq", terrain="flat", episodes=2, seed=2, init=str(run), episode_offset=30)
    training.train(cfg, tmp_path / "tuned", progress=False, env_factory=toy_factory, greedy_evals=False)
    log = training.read_log(tmp_path / "tuned" / "log.csv")
    assert log["epsilon"][0] == pytest.approx(common.greedy_probability(30, DAQ().config.decay_T), abs=1e-6)
    assert training.read_eval_log(tmp_path / "tuned" / "eval.csv")["episode"].size == 0
    assert (tmp_path / "tuned" / "table.bin").is_file()


def test_the_robots_env_has_sim2ds_spaces():
    # the learners run on the robot unchanged: RobotEnv's spaces are BioloidEnv's (one function)
    from bipedq.robot_env import RobotEnv
    from sim2d.env import BioloidEnv
    robot, sim = RobotEnv(link=None), BioloidEnv("flat")
    assert robot.observation_space == sim.observation_space and robot.action_space == sim.action_space


def test_fine_tuning_goes_on_with_the_init_runs_learner_parameters_unless_set(tmp_path):
    from bipedq.cli import build_parser
    from bipedq.commands.train import build_config
    cfg = training.RunConfig(algo="caq", terrain="flat", episodes=3, seed=2,
                            hyper={"alpha": 0.1, "prior_action": 14, "prior_margin": 0.3, "beta_p": 0.1})
    training.train(cfg, tmp_path / "sim", progress=False, env_factory=toy_factory, greedy_evals=False)
    train = lambda *extra: build_config(build_parser().parse_args(   # noqa: E731
        ["train", "--init", str(tmp_path / "sim"), "--terrain", "flat", "--episodes", "5",
         "--out", str(tmp_path / "robot"), *extra]))
    tuned = train("--algo", "caq", "--set", "beta_p=0.2", "--set", "beta_n=-0.2")
    assert tuned.hyper == {"alpha": 0.1, "prior_action": 14, "prior_margin": 0.3,
                           "beta_p": 0.2, "beta_n": -0.2}
    assert tuned.episode_offset == 3
    # a CAQ run starting a DAQ learner keeps the parameters DAQ has
    assert train("--algo", "daq").hyper == {"alpha": 0.1, "prior_action": 14, "prior_margin": 0.3}
