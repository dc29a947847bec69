"""The learners' rules and the training run's files, on a tiny stand-in env (learners_toyenv)
so they run in seconds; test_learners_sim.py trains against the real sim2d."""
from __future__ import annotations

import math

import numpy as np
import pytest

from bipedq.cli import main
from bipedq.errors import UserError
from bipedq.learners import common
from bipedq.training import episode_loop
from bipedq.learners.caq import CAQ, CAQConfig
from bipedq.learners.common import Decision
from bipedq.learners.daq import DAQ, DAQConfig
from bipedq.learners.ktl import KTL, Experience, cells_moved, ktl_reward
from bipedq.training import (Finalists, RunConfig, read_checkpoint,
                             read_eval_log, read_log, save_checkpoint, train)
from bipedq.training.export import separate_greedy
from learners_toyenv import toy_factory


def obs(phase, state, stage=1):
    return {"phase": phase, "state": state, "stage": stage}


def test_exploration_is_the_papers_rule_half_random_at_episode_zero():
    assert common.greedy_probability(0, 300) == 0.5
    assert common.greedy_probability(3000, 300) == pytest.approx(1 / (1 + math.exp(-10)))
    rng = common.episode_rng(0, 0)
    randoms = sum(common.explore(rng, 0, 300) for _ in range(4000))
    assert 1800 < randoms < 2200          # P(random) = 1 - eps = 0.5 at E = 0
    late = sum(common.explore(rng, 3000, 300) for _ in range(4000))
    assert late < 5


def test_daq_update_is_eq1_per_phase():
    daq = DAQ(DAQConfig(q_init=0.0))             # Q_old = 0 keeps the arithmetic readable
    daq.q[2, 10] = -1.0                           # phase 3, state 10: best next value is -1
    d = Decision({"action": 4, "bias_cdeg": np.zeros(7)}, False, 4)
    daq.learn(obs(2, 40), d, -0.5, obs(3, 10), terminal=False)
    assert daq.q[1, 40, 4] == pytest.approx(0.9 * (-0.5 + 0.9 * -1.0))
    daq.learn(obs(2, 41), d, -10.0, obs(3, 81), terminal=True)      # a fall: no bootstrap
    assert daq.q[1, 41, 4] == pytest.approx(0.9 * -10.0)
    assert np.count_nonzero(daq.q) == 16 + 2      # nothing else moved


@pytest.mark.parametrize("learner, config_class", [(DAQ, DAQConfig), (CAQ, CAQConfig)])
def test_a_prior_margin_keeps_the_prior_greedy_until_another_action_beats_it_by_the_margin(learner, config_class):
    config = config_class(prior_action=14, prior_q=-2.6, prior_margin=0.3)
    agent = learner(config)
    agent.q[0, 5, 3] = -2.4                      # 0.2 above the prior: not enough
    agent.q[0, 6, 3] = -2.2                      # 0.4 above: the greedy action
    assert act(agent, obs(1, 5)) == 14 and act(agent, obs(1, 6)) == 3
    table = agent.policy().q[0]                  # the firmware's argmax agrees
    assert table[0, 5].argmax() == 14 and table[0, 6].argmax() == 3
    # Eq. 5's bootstrap is the greedy action's own value: -2.6 in state 5 (not -2.4, not -2.3)
    d = Decision({"action": 1, "bias_cdeg": np.zeros(7)}, False, 1, np.zeros(7))
    agent.learn(obs(2, 40), d, -0.5, obs(1, 5), terminal=False)
    q_old = config.q_init
    assert agent.q[1, 40, 1] == pytest.approx(q_old + config.alpha * (-0.5 + 0.9 * -2.6 - q_old))
    plain = learner(config_class(prior_action=14, prior_q=-2.6))
    plain.q[0, 5, 3] = -2.4
    assert act(plain, obs(1, 5)) == 3             # without a margin, the paper's argmax


def act(agent, observation) -> int:
    return agent.act(observation, 0, None, greedy_only=True).choice


PHASE_GAIT = (1, 13, 0, 14, 14, 14, 14)      # E_long, S_long, E_short, then SE_short


@pytest.mark.parametrize("learner, config_class", [(DAQ, DAQConfig), (CAQ, CAQConfig)])
def test_a_prior_of_one_action_per_phase_is_each_phases_greedy_action_with_its_margin(learner, config_class):
    config = config_class(prior_action=[float(a) for a in PHASE_GAIT], prior_q=-2.6, prior_margin=0.3)  # --set: floats
    agent = learner(config)
    assert [act(agent, obs(phase, 40)) for phase in range(1, 8)] == list(PHASE_GAIT)
    for p, a in enumerate(PHASE_GAIT):           # Q starts at prior_q on each phase's own action only
        assert np.all(agent.q[p, :, a] == -2.6)
        assert np.all(np.delete(agent.q[p], a, axis=1) == config.q_init)
    agent.q[1, 5, 3] = -2.4                       # phase 2's prior is S_long (13): 0.2 is not enough
    agent.q[1, 6, 3] = -2.2                       # 0.4 is
    assert act(agent, obs(2, 5)) == 13 and act(agent, obs(2, 6)) == 3
    table = agent.policy().q[0]                   # the firmware's argmax reads the same choices
    assert [table[p, 40].argmax() for p in range(7)] == list(PHASE_GAIT)
    assert table[1, 5].argmax() == 13 and table[1, 6].argmax() == 3
    # Eq. 5 bootstraps on the next phase's own prior value, not the raised one
    d = Decision({"action": 2, "bias_cdeg": np.zeros(7)}, False, 2, np.zeros(7))
    agent.learn(obs(1, 40), d, -0.5, obs(2, 5), terminal=False)
    q_old = config.q_init
    assert agent.q[0, 40, 2] == pytest.approx(q_old + config.alpha * (-0.5 + 0.9 * -2.6 - q_old))


def test_one_prior_action_is_the_same_prior_in_every_phase_and_bad_priors_are_refused():
    from bipedq.learners.daq import initial_q, prior_actions
    assert prior_actions(DAQConfig()) is None
    assert prior_actions(DAQConfig(prior_action=14.0)) == (14,) * 7
    assert np.array_equal(initial_q(DAQConfig(prior_action=14)), initial_q(DAQConfig(prior_action=[14] * 7)))
    assert prior_actions(DAQConfig(prior_action=list(PHASE_GAIT))) == PHASE_GAIT
    for wrong in (16, -2, 1.5, [1, 2, 3], [14] * 6 + [16], "SE_short", [-1] * 7):
        with pytest.raises(UserError, match="prior_action must be -1, a paradigm action 0..15 or 7"):
            DAQ(DAQConfig(prior_action=wrong))
    bias = [10.0] * 7                              # a prior bias goes with each phase's prior action
    caq = CAQ(CAQConfig(prior_action=list(PHASE_GAIT), prior_bias_cdeg=bias))
    for p, a in enumerate(PHASE_GAIT):
        assert caq.bias_mean_cdeg[p, a].tolist() == bias
        assert not np.delete(caq.bias_mean_cdeg[p], a, axis=0).any()


def test_caq_bias_mean_moves_faster_toward_a_good_bias_than_a_bad_one():
    cfg = CAQConfig(max_mean_step=1.0)
    good, bad = CAQ(cfg), CAQ(cfg)
    b = np.full(7, 100.0)
    d = Decision({"action": 3, "bias_cdeg": b}, False, 3, b)
    good.q[0, 5, 3] = -1.0      # dQ = 0 - (-1) = +1 >= 0: beta_p (Eq. 7)
    bad.q[0, 5, 3] = +1.0       # dQ = -1 < 0: beta_n
    good.learn(obs(1, 5), d, 0.0, obs(2, 6), terminal=True)
    bad.learn(obs(1, 5), d, 0.0, obs(2, 6), terminal=True)
    assert good.bias_mean_cdeg[0, 3] == pytest.approx(np.full(7, 0.6 * 1 * 100))   # Eq. 6
    assert bad.bias_mean_cdeg[0, 3] == pytest.approx(np.full(7, 0.4 * 1 * 100))
    # Eq. 8: Bv <- Bv + beta_v (|dQ| - Bv) = 1 + 0.1 * (1 - 1)
    assert good.bias_var_deg2[0, 3] == pytest.approx(np.full(7, 1.0))
    assert np.all(good.bias_mean_cdeg[1:] == 0) and np.all(good.bias_mean_cdeg[0, :3] == 0)


def test_caq_keeps_bias_physical_after_a_fall():
    caq = CAQ()
    b = np.full(7, 250.0)
    d = Decision({"action": 0, "bias_cdeg": b}, False, 0, b)
    for _ in range(50):
        caq.learn(obs(1, 40), d, -10.0, obs(2, 81), terminal=True)
    assert np.all(caq.bias_var_deg2[0, 0] <= caq.config.bv_max_deg2)
    # |dQ| = 10 would make Eq. 6's step 4x past B; the capped step stops at B
    assert np.all(caq.bias_mean_cdeg[0, 0] <= 250.0)


def test_a_negative_beta_n_moves_the_bias_mean_away_from_a_worse_bias_and_keeps_it_in_range():
    caq = CAQ(CAQConfig(beta_p=0.1, beta_n=-0.1))     # Eq. 6 as Bm += 0.1 dQ (B - Bm)
    caq.bias_mean_cdeg[0, 3] = 50.0
    b = np.full(7, 150.0)
    d = Decision({"action": 3, "bias_cdeg": b}, False, 3, b)
    caq.q[0, 5, 3] = +2.0                              # dQ = -2: B did worse than expected
    caq.learn(obs(1, 5), d, 0.0, obs(2, 6), terminal=True)
    assert caq.bias_mean_cdeg[0, 3] == pytest.approx(np.full(7, 50.0 - 0.1 * 2 * 100))
    # a fall's |dQ| = 10 caps the step at 1: away by B - Bm at most, and never past the limit
    caq.bias_mean_cdeg[0, 3] = -250.0
    caq.q[0, 5, 3] = 0.0
    caq.learn(obs(1, 5), d, -10.0, obs(2, 6), terminal=True)
    assert caq.bias_mean_cdeg[0, 3] == pytest.approx(np.full(7, -caq.config.bm_limit_cdeg))


def test_a_prior_bias_is_the_prior_actions_greedy_bias_in_every_phase_and_bad_ones_are_refused():
    bias = [-70.0, -30.0, -30.0, -88.0, -88.0, 106.0, -106.0]
    caq = CAQ(CAQConfig(prior_action=14.0, prior_q=-2.6, prior_margin=0.3, prior_bias_cdeg=bias))  # --set gives floats
    for phase in range(1, 8):
        d = caq.act(obs(phase, 40), 0, common.episode_rng(0, 0), greedy_only=True)
        assert d.choice == 14 and d.bias_cdeg.tolist() == bias
    assert not caq.bias_mean_cdeg[:, :14].any() and not caq.bias_mean_cdeg[:, 15].any()
    for wrong, says in (([1.0] * 6, "7 numbers"), ([float("nan")] * 7, "7 numbers"),
                        ([400.0] + [0.0] * 6, "bm_limit_cdeg")):
        with pytest.raises(UserError, match=says):
            CAQ(CAQConfig(prior_action=14, prior_bias_cdeg=wrong))
    with pytest.raises(UserError, match="needs prior_action"):
        CAQ(CAQConfig(prior_bias_cdeg=bias))


def test_caq_samples_bias_around_the_mean_with_the_variance_spread():
    caq = CAQ()
    caq.bias_mean_cdeg[0, :, :] = 50.0
    rng = common.episode_rng(1, 0)
    samples = np.array([caq.act(obs(1, 40), 10_000, rng).bias_cdeg for _ in range(3000)])
    assert samples.mean() == pytest.approx(50.0, abs=5)
    assert samples.std() == pytest.approx(100.0 * math.sqrt(caq.config.bv_init_deg2), rel=0.05)


def test_ktl_reward_is_eq10_with_c_the_cells_moved():
    assert cells_moved(40, 40) == 0
    assert cells_moved(40, 41) == 1 and cells_moved(40, 50) == 1      # one cell right, diagonal
    assert cells_moved(0, 80) == 8                                    # corner to corner
    assert ktl_reward(40, 40) == 0.0
    assert ktl_reward(40, 42) == pytest.approx(math.exp(-2) - 1)
    assert ktl_reward(40, 81) == -10.0


def test_ktl_scores_an_episode_that_ends_crossed_by_eq10_not_as_a_fall():
    ktl = KTL([_expert(+1), _expert(-1)])
    d = Decision({"action": 0, "bias_cdeg": np.zeros(7)}, False, 1)
    ktl.learn(obs(3, 40, stage=2), d, 0.0, obs(4, 40, stage=2), terminal=True)   # crossed
    assert ktl.ktl_q[2, 1] == pytest.approx(0.0)                  # alpha * (e^0 - 1), no bootstrap
    ktl.learn(obs(3, 40, stage=2), d, 0.0, obs(4, 81, stage=2), terminal=True)   # fell
    assert ktl.ktl_q[2, 1] == pytest.approx(0.9 * -10.0)


def test_the_best_policy_prefers_a_crossing_to_a_longer_walk_that_falls():
    best, learner = Finalists(), DAQ()
    best.offer(25, episode_loop.EpisodeResult(25, 78, 0.69, True, -12.0, 0), learner)
    best.offer(50, episode_loop.EpisodeResult(50, 71, 0.71, False, -3.0, 0, crossed=True), learner)
    best.offer(75, episode_loop.EpisodeResult(75, 100, 0.65, False, -4.0, 0), learner)   # slow, no cross
    assert (best.table.episode, best.table.crossed) == (50, True)


def test_finalists_keep_the_best_evaluations_earlier_first_on_ties_and_survive_a_checkpoint(tmp_path):
    finalists, learner = Finalists(3), DAQ()
    for episode, steps, distance in [(0, 280.0, 2.1), (25, 300.0, 2.0), (50, 250.0, 3.0),
                                     (75, 300.0, 2.0), (100, 290.0, 1.0), (125, 300.0, 2.5)]:
        learner.q[:] = episode          # each evaluation's policy is told apart by its Q
        finalists.offer(episode, episode_loop.EpisodeResult(episode, int(steps), distance, False, 0.0, 0), learner)
    assert [c.episode for c in finalists.kept] == [125, 25, 75]   # 75 ties 25: the earlier stays ahead
    assert finalists.table.episode == 125 and np.all(finalists.table.arrays["q"] == 125)
    finalists.chosen = finalists.kept[2]                         # as confirm_finalists would
    cfg = RunConfig("daq", "flat", 125, robots="bioloid")
    save_checkpoint(tmp_path / "c.npz", cfg, learner, 125, finalists=finalists)
    meta, _ = read_checkpoint(tmp_path / "c.npz")
    assert meta["best"]["episode"] == 75 and np.all(meta["best_arrays"]["q"] == 75)   # table.bin's
    again = Finalists.from_checkpoint(3, meta)
    assert [(c.episode, c.steps, float(c.arrays["q"][0, 0, 0])) for c in again.kept] == \
        [(125, 300, 125.0), (25, 300, 25.0), (75, 300, 75.0)]


def _expert(drift_y):
    """An experience whose greedy action pushes the ZMP against a stage's drift (toy env)."""
    return Experience.constant(12 if drift_y > 0 else (4 if drift_y < 0 else 0))


def test_ktl_learns_which_experience_suits_each_seesaw_stage():
    # the toy seesaw drifts +y (stage 0), none (1), -y (2); experiences: counter +y, counter -y
    ktl = KTL([_expert(+1), _expert(-1)])
    env = toy_factory("seesaw", 0.3)
    for ep in range(80):
        episode_loop.run_episode(env, ktl, ep, seed=3, max_steps=30)
    assert np.argmax(ktl.ktl_q[0]) == 0 and np.argmax(ktl.ktl_q[2]) == 1


def _train(tmp_path, name, **kw):
    cfg = RunConfig(**{"algo": "caq", "terrain": "flat", "episodes": 60, "seed": 5,
                       "hyper": {"decay_T": 20.0}, "checkpoint_every": 20, **kw})
    train(cfg, tmp_path / name, progress=False, env_factory=toy_factory)
    return read_log(tmp_path / name / "log.csv"), read_checkpoint(tmp_path / name / "checkpoint.npz")[1]


@pytest.mark.parametrize("algo", ["daq", "caq"])
def test_training_improves_steps_per_episode(tmp_path, algo):
    log, _ = _train(tmp_path, algo, algo=algo, episodes=200, hyper={"decay_T": 30.0})
    first, last = log["steps"][:50].mean(), log["steps"][-50:].mean()
    assert last >= 1.5 * first, (first, last)


def test_same_seed_same_log_and_tables_other_seed_differs(tmp_path):
    a_log, a = _train(tmp_path, "a")
    b_log, b = _train(tmp_path, "b")
    c_log, _ = _train(tmp_path, "c", seed=6)
    assert all(np.array_equal(a_log[k], b_log[k]) for k in a_log)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    body = [(tmp_path / n / "table.bin").read_bytes()[32:] for n in ("a", "b", "c")]   # past the header
    assert body[0] == body[1] != body[2]
    assert not np.array_equal(a_log["return"], c_log["return"])


def test_resumed_run_equals_uninterrupted_run(tmp_path):
    whole_log, whole = _train(tmp_path, "whole")
    _train(tmp_path, "part", episodes=40)
    cfg = RunConfig(algo="caq", terrain="flat", episodes=60, seed=5, hyper={"decay_T": 20.0})
    train(cfg, tmp_path / "part", resume=True, progress=False, env_factory=toy_factory)
    part_log = read_log(tmp_path / "part" / "log.csv")
    part = read_checkpoint(tmp_path / "part" / "checkpoint.npz")[1]
    assert all(np.array_equal(whole_log[k], part_log[k]) for k in whole_log)
    assert all(np.array_equal(whole[k], part[k]) for k in whole)


def test_resume_refuses_other_settings_and_fresh_run_refuses_a_used_dir(tmp_path):
    _train(tmp_path, "r", episodes=20)
    cfg = RunConfig(algo="caq", terrain="flat", episodes=40, seed=99, hyper={"decay_T": 20.0})
    with pytest.raises(UserError, match="different seed"):
        train(cfg, tmp_path / "r", resume=True, progress=False, env_factory=toy_factory)
    with pytest.raises(UserError, match="already holds a run"):
        train(cfg, tmp_path / "r", progress=False, env_factory=toy_factory)


def test_separated_q_keeps_greedy_actions_through_quantisation():
    rng = np.random.default_rng(0)
    q = np.round(rng.normal(-1, 0.01, (7, 82, 16)), 3)
    q[0, 0, :] = 0.0
    q[0, 0, 9] = 1e-9                 # greedy 9 by a hair: rounding would tie it with 0..8
    sep = separate_greedy(q, margin=2 * 2.0 ** -8)
    quantised = np.round(sep * 256)
    assert np.array_equal(quantised.argmax(axis=-1), q.argmax(axis=-1))
    assert np.abs(sep - q).max() <= 2 * 2.0 ** -8


def _cli_error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    return err


def test_cli_bad_input_is_one_clear_line(tmp_path, capsys):
    assert "invalid choice: 'moon'" in _cli_error(
        capsys, ["train", "--algo", "caq", "--terrain", "moon", "--episodes", "5", "--out", str(tmp_path / "x")])
    assert "--algo ktl" in _cli_error(
        capsys, ["train", "--algo", "caq", "--terrain", "seesaw", "--episodes", "5", "--out", str(tmp_path / "x")])
    assert "no table.bin" in _cli_error(
        capsys, ["train", "--algo", "ktl", "--terrain", "seesaw", "--episodes", "5",
                 "--experience", str(tmp_path / "nothing"), "--out", str(tmp_path / "k")])
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "checkpoint.npz").write_bytes(b"PK\x03\x04 not really a zip")
    assert "is corrupt" in _cli_error(capsys, ["train", "--resume", "--out", str(bad)])
    assert "no checkpoint" in _cli_error(capsys, ["train", "--resume", "--out", str(tmp_path / "none")])
    assert "not a valid TOML" in _cli_error(capsys, ["train", "--config", str(bad / "checkpoint.npz"),
                                                   "--out", str(tmp_path / "y")])
    assert "no-such-family" in _cli_error(
        capsys, ["train", "--algo", "daq", "--terrain", "flat", "--episodes", "5", "--robots",
                 "no-such-family", "--out", str(tmp_path / "z")])
    assert "prior_bias_cdeg must be 7 numbers" in _cli_error(
        capsys, ["train", "--algo", "caq", "--terrain", "flat", "--episodes", "5", "--set", "prior_action=14",
                 "--set", "prior_bias_cdeg=10,-10", "--out", str(tmp_path / "pb")])
    assert "'1,x' is not a number or a comma list" in _cli_error(
        capsys, ["train", "--algo", "caq", "--terrain", "flat", "--episodes", "5",
                 "--set", "prior_bias_cdeg=1,x", "--out", str(tmp_path / "pb2")])
    family = tmp_path / "fam.toml"
    family.write_text('name = "f"\n[vary]\n"foot.mass_kg" = { scale = [1.2, 1.1], why = "x" }\n')
    assert f"{family}: vary.'foot.mass_kg': min 1.2 > max 1.1" in _cli_error(
        capsys, ["evaluate", str(tmp_path), "--terrain", "flat", "--robots", str(family)])


def test_ctrl_c_finishes_the_episode_checkpoints_and_resumes_exactly(tmp_path):
    import os
    import signal

    class InterruptedEnv:
        """The toy env, with a Ctrl-C arriving in the middle of the 31st training episode (the
        33rd reset: the greedy evaluations at episodes 0 and 25 reset it too)."""
        def __init__(self, terrain, reward_lambda):
            self.env, self.resets = toy_factory(terrain, reward_lambda), 0

        def reset(self, seed=None):
            self.resets += 1
            return self.env.reset(seed=seed)

        def step(self, action):
            if self.resets == 33 and self.env.steps == 2:
                os.kill(os.getpid(), signal.SIGINT)
            return self.env.step(action)

    whole_log, whole = _train(tmp_path, "whole")
    cfg = RunConfig(algo="caq", terrain="flat", episodes=60, seed=5, hyper={"decay_T": 20.0},
                    checkpoint_every=20)
    s = train(cfg, tmp_path / "cut", progress=False, env_factory=InterruptedEnv)
    assert s.interrupted and s.episodes_done == 31
    assert not (tmp_path / "cut" / "table.bin").exists()
    assert read_checkpoint(tmp_path / "cut" / "checkpoint.npz")[0]["episodes_done"] == 31
    train(cfg, tmp_path / "cut", resume=True, progress=False, env_factory=toy_factory)
    assert all(np.array_equal(whole_log[k], read_log(tmp_path / "cut" / "log.csv")[k]) for k in whole_log)
    whole_eval, cut_eval = (read_eval_log(tmp_path / n / "eval.csv") for n in ("whole", "cut"))
    assert list(whole_eval["episode"]) == [0, 25, 50, 60]
    assert all(np.array_equal(whole_eval[k], cut_eval[k]) for k in whole_eval)
    cut = read_checkpoint(tmp_path / "cut" / "checkpoint.npz")[1]
    assert all(np.array_equal(whole[k], cut[k]) for k in whole)
    assert (tmp_path / "cut" / "table.bin").exists()


def test_a_checkpoint_of_another_shape_is_refused_in_one_line(tmp_path, capsys):
    _train(tmp_path, "daq", algo="daq", episodes=20)
    path = tmp_path / "daq" / "checkpoint.npz"
    with np.load(path) as z:
        parts = dict(z)
    parts["learner_q"] = np.zeros((7, 81, 16))
    np.savez(path, **parts)
    assert "shape (7, 81, 16)" in _cli_error(capsys, ["train", "--resume", "--episodes", "30",
                                                      "--out", str(tmp_path / "daq")])


def test_every_training_config_builds_its_learner():
    # a config's typo (an unknown key, a prior of 6 phases) shows here, not an hour into a run
    from pathlib import Path

    from bipedq.training import load_config_file, make_learner
    configs = sorted((Path(__file__).resolve().parents[2] / "configs").glob("*.toml"))
    assert any(p.name == "flat_daq_family_phases.toml" for p in configs)
    for path in configs:
        cfg = RunConfig(**load_config_file(path))
        if cfg.algo != "ktl":                       # KTL's experiences are trained runs
            learner = make_learner(cfg)
            assert learner.name == cfg.algo, path.name
