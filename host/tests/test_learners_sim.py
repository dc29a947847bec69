"""Short trainings against the real simulator (sim2d): each learner improves, and `bipedq
evaluate` walks the exported table as the firmware would. Same seed, same run is stated once per
package: the trainer's in test_learners_core.py, the env's in sim2d/tests/test_sim2d_env.py."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bipedq.cli import main
from bipedq.evaluate import evaluate_table, load_table
from bipedq.learners import common
from bipedq import envs
from bipedq.training import episode_loop
from bipedq.training import RunConfig, read_checkpoint, read_eval_log, read_log, train
from bipedq_core import task

pytest.importorskip("sim2d")

# Short schedules: T scaled to the episode count as `bipedq report` does (300 per 2500). 600
# episodes is about a minute per learner; at 150 the learning is still lost in the exploration.
FLAT_EPISODES = 600
FLAT_T = task.decay_T_for(FLAT_EPISODES)


def _train(out, algo, terrain="flat", episodes=FLAT_EPISODES, seed=0, **kw):
    cfg = RunConfig(algo=algo, terrain=terrain, episodes=episodes, seed=seed,
                    hyper={"decay_T": FLAT_T}, **kw)
    train(cfg, out, progress=False)
    return read_log(out / "log.csv")


@pytest.fixture(scope="module")
def caq_flat(tmp_path_factory):
    out = tmp_path_factory.mktemp("caq_flat")
    return out, _train(out, "caq")


@pytest.mark.parametrize("algo", ["daq", "caq"])
def test_learning_on_flat_ground_walks_farther_than_the_untrained_table(tmp_path, caq_flat, algo):
    # On the nominal robot the untrained table (every Q ties: E_short everywhere) already walks
    # the 300 flat phases, 2.17 m, since sim2d's foot boards read both planes; what learning adds
    # there is distance. Stated margin: the exported table walks >= 10% farther (measured on seed
    # 0: DAQ 2.68 m, CAQ 2.57 m). Training episodes: DAQ falls in 12 of its first 50 and 2 of its
    # last 50; CAQ in 21 and 16 (its sampled bias keeps costing falls).
    from bipedq.learners.daq import DAQ
    from bipedq.training import export_table
    out = caq_flat[0] if algo == "caq" else tmp_path / algo
    if algo == "daq":
        _train(out, algo)
    export_table(tmp_path / "untrained.bin", DAQ(), generation=1)
    untrained = evaluate_table(load_table(tmp_path / "untrained.bin"), "flat", seed=0)
    learned = evaluate_table(load_table(out), "flat", seed=0)
    assert untrained.steps == learned.steps == task.EPISODE_STEPS["flat"], (untrained, learned)
    assert learned.distance_m >= 1.10 * untrained.distance_m, (algo, untrained.distance_m, learned.distance_m)


def test_the_exported_table_is_the_best_greedy_policy_and_walks_the_episode(caq_flat):
    out, _ = caq_flat
    evals = read_eval_log(out / "eval.csv")
    assert list(evals["episode"][:3]) == [0, 25, 50] and evals["episode"][-1] == FLAT_EPISODES
    r = evaluate_table(load_table(out), "flat", seed=0)
    assert r.steps == evals["steps"][1:].max() == task.EPISODE_STEPS["flat"]


def test_evaluate_walks_the_exported_table(caq_flat, capsys):
    out, _ = caq_flat
    table = load_table(out)
    r = evaluate_table(table, "flat", seed=0)
    assert r.steps == len(r.actions) >= 1
    assert r.fallen == (r.steps < task.EPISODE_STEPS["flat"])
    again = evaluate_table(table, "flat", seed=0)
    assert again.actions == r.actions and again.distance_m == r.distance_m
    assert main(["evaluate", str(out), "--terrain", "flat"]) == 0
    assert f"{r.distance_m:.3f} m, {r.steps} steps" in capsys.readouterr().out


def test_ktl_on_the_seesaw_writes_a_ktl_table_of_its_experiences(caq_flat, tmp_path):
    out, _ = caq_flat
    log = _train(tmp_path / "ktl", "ktl", terrain="seesaw", episodes=20,
                 experiences=[str(out), str(out)])
    assert len(log["steps"]) == 20
    table = load_table(tmp_path / "ktl")
    assert table.is_ktl and table.experiences == 2
    assert list(read_eval_log(tmp_path / "ktl" / "eval.csv")["episode"]) == [0, 20]   # two to choose from


def test_ktl_over_one_experience_runs_no_greedy_evaluations_its_policy_being_that_experience(caq_flat, tmp_path):
    # With one experience every stage picks it: each evaluation would walk the same policy.
    out, _ = caq_flat
    cfg = RunConfig("ktl", "seesaw", 8, 0, experiences=[str(out)], robots="bioloid", selection_robots=2,
                    eval_every=2, hyper={"decay_T": 5.0})
    train(cfg, tmp_path / "one", progress=False, generation=1)
    assert len(read_eval_log(tmp_path / "one" / "eval.csv")["episode"]) == 0
    assert not (tmp_path / "one" / "finalists.csv").exists()
    assert len(read_log(tmp_path / "one" / "log.csv")["steps"]) == 8
    alone, flat = load_table(tmp_path / "one"), load_table(out)
    from bipedq.evaluate import greedy_env_action
    for stage in range(3):
        for phase, state in [(2, 40), (5, 31), (7, 50)]:
            obs = {"phase": phase, "state": state, "stage": stage}
            e, a = greedy_env_action(alone, obs)
            assert e == 0 and a["action"] == greedy_env_action(flat, obs)[1]["action"]


def test_ctrl_c_on_the_command_line_leaves_a_resumable_run(tmp_path):
    import signal
    import subprocess
    import sys
    import time
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "bipedq.cli", "train", "--algo", "daq", "--terrain", "flat",
           "--episodes", "100000", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / "log.csv"
    while proc.poll() is None and (not log.exists() or len(log.read_text().splitlines()) < 4):
        time.sleep(0.05)            # waiting for progress, not timing anything
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err and not (out / "table.bin").exists()
    rows = len(log.read_text().splitlines()) - 1
    done = subprocess.run(cmd[:-3] + ["--episodes", str(rows + 2), "--out", str(out), "--resume", "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert len(read_log(log)["steps"]) == rows + 2 and (out / "table.bin").exists()


def test_ktl_learns_a_switch_that_crosses_the_seesaw_where_no_experience_does():
    # On sim2d's nominal seesaw (both-planes foot boards) NE_short (2) and SW_short (10), each
    # held alone, fall before the far end (0.53 m, 0.56 m) and SE_long (15) walks the 100 phases
    # without reaching it (0.66 m); 12 of the 27 fixed stage -> action switches cross. KTL with
    # the paper's settings finds one within 100 episodes on seeds 1, 2 and 3 of 0-4; on 0 and 4
    # it settles on SE_long, which never falls but stops short (the loop below, run on seeds
    # 0-4). Seed 1 is one that learns; the test breaks if that learning breaks.
    from sim2d.terrain import SEESAW_FINISH_M
    from bipedq.learners.ktl import KTL, Experience
    env = envs.make_env("seesaw")
    experiences = [Experience.constant(a) for a in (2, 10, 15)]
    for e in experiences:
        alone = episode_loop.evaluate_greedy(env, KTL([e]), 0, 0, 100)
        assert not alone.crossed and alone.distance_m < SEESAW_FINISH_M, (e.source, alone)
    ktl = KTL(experiences)
    for episode in range(100):
        episode_loop.run_episode(env, ktl, episode, seed=1, max_steps=100)
    walk = episode_loop.evaluate_greedy(env, ktl, 100, 1, 100)
    assert not walk.fallen and walk.crossed and walk.distance_m >= SEESAW_FINISH_M, (walk, ktl.ktl_q)
    switch = [int(q.argmax()) for q in ktl.ktl_q]      # stage (rising, level, falling) -> experience
    assert len(set(switch)) > 1, switch                 # a switch, not one experience throughout


def test_the_documented_caq_variants_run_and_change_what_they_say(tmp_path):
    # scripts/caq_variants.py reproduces docs/learners.md's CAQ table; keep it running
    import importlib.util
    from pathlib import Path

    from bipedq.training import read_checkpoint
    path = Path(__file__).resolve().parents[2] / "scripts" / "caq_variants.py"
    spec = importlib.util.spec_from_file_location("caq_variants", path)
    variants = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(variants)
    bias_means = {}
    for name in variants.VARIANTS:
        variants.train_variant(name, 0, 5, tmp_path / name)
        bias_means[name] = read_checkpoint(tmp_path / name / "checkpoint.npz")[1]["bias_mean_cdeg"]
    assert np.all(bias_means["fixed-mean"] == 0) and np.any(bias_means["printed"] != 0)
    for name in ("quieter", "no-fall-mean", "along-action"):     # each changes the run
        assert not np.array_equal(bias_means[name], bias_means["printed"]), name
    u = variants.DIRECTIONS[:, None, :]                   # along-action: Bm stays on each action's line
    bm = np.moveaxis(bias_means["along-action"], 1, 0)    # [action][phase][element]
    assert np.allclose(bm - (bm * u).sum(-1, keepdims=True) * u, 0, atol=1e-6)


# Over a robot family (issue 11). The untrained table (every Q ties: E_short everywhere) walks
# 300 flat phases on 41 of the 50 held-out bioloid robots; SE_short held constant on 47. A short
# training over the family that starts from SE_short (prior_action) with alpha 0.1 keeps that
# (47, seed 0); with Table 1's alpha 0.9 the same training loses it (its best evaluation on
# the selection robots walked 36 before there were finalists, its last policy fewer than the
# untrained table): one robot's lucky step rewrites an entry. table.bin does not ship that
# loss: its finalists, the prior among them, walk again on fresh robots, where the prior wins
# (47). (Measured with sim2d's both-planes foot boards; before them: 25, 29, 29, 8.)
# docs/learners.md, "Learning over a robot family", has the full-schedule figures.
FAMILY_EPISODES = 300
FAMILY_HYPER = {"decay_T": task.decay_T_for(FAMILY_EPISODES), "prior_action": 14.0}


def _family_full(table, count=50) -> int:
    from bipedq import robustness
    from bipedq.evaluate import table_policy
    robots = envs.load_robot_family("bioloid").held_out(count)
    return robustness.walk_robots(table_policy(table), "t", "flat", robots, 300).full


def test_training_over_a_family_walks_more_held_out_robots_than_an_untrained_table(tmp_path):
    from bipedq.learners.daq import DAQ
    from bipedq.training import export_table, make_learner
    export_table(tmp_path / "untrained.bin", DAQ(), generation=1)
    untrained = _family_full(load_table(tmp_path / "untrained.bin"))
    results = {}
    for alpha in (0.1, 0.9):            # 0.9 last: its run is the one whose last policy is judged
        out = tmp_path / f"alpha{alpha}"
        cfg = RunConfig("daq", "flat", FAMILY_EPISODES, 0, robots="bioloid", selection_robots=5,
                        hyper={**FAMILY_HYPER, "alpha": alpha})
        train(cfg, out, progress=False, generation=1)
        drawn = set(read_log(out / "log.csv")["robot"])
        assert len(drawn) == FAMILY_EPISODES and "nominal" not in drawn, "a new robot each episode"
        results[alpha] = _family_full(load_table(out))
    learner = make_learner(cfg)
    learner.load_arrays(read_checkpoint(out / "checkpoint.npz")[1])    # alpha 0.9's last policy
    export_table(tmp_path / "last.bin", learner, generation=1)
    last = _family_full(load_table(tmp_path / "last.bin"))
    assert results[0.1] > untrained, (results, untrained)
    assert last < untrained <= results[0.9], (last, results, untrained)


def test_an_evaluation_stops_early_only_when_walking_every_robot_would_not_make_it_a_finalist():
    # SelectionJudge stops once the robots left cannot lift the key past the last finalist's.
    # Whatever the bar, a judgement that stopped is one whose full figures are below it, and one
    # that did not is the full judgement itself, figure for figure (robots walked hardest first).
    from bipedq.learners.daq import DAQ, DAQConfig
    from bipedq.training import Judgement, SelectionJudge
    cfg = RunConfig("daq", "flat", 1, 0, max_steps=80, robots="bioloid")
    env = envs.make_env("flat", cfg.reward_lambda, robots="bioloid")
    robots = envs.load_robot_family("bioloid").selection(8)
    learner = DAQ(DAQConfig(prior_action=10.0))           # a constant action: falls on 3 of the 8
    full = SelectionJudge(robots).judge(env, learner, 0, cfg)
    key = lambda j: (j.crossed, j.steps, j.distance_m)  # noqa: E731
    assert 0 < full.fallen < 8 and full.robots == 8, full
    stopped = 0
    for bar in [(0, full.steps - 1.0, 0.0), (0, full.steps, full.distance_m), (0, full.steps + 1.0, 0.0),
                (0, full.steps + 10.0, 0.0), (0, 80.0, 0.0), (1, 0.0, 0.0)]:
        judge = SelectionJudge(robots, falls=[0, 0, 0, 0, 0, 1, 2, 0])    # some order, not the robots'
        j = judge.judge(env, learner, 0, cfg, to_beat=bar)
        if j.robots < 8:
            stopped += 1
            assert key(full) < bar, (bar, full, j)
        else:
            assert j == Judgement(full.steps, full.distance_m, full.fallen, full.crossed, 8), bar
        assert sum(judge.falls) == 3 + j.fallen, "each fall is counted toward the next order"
    assert stopped >= 3, "a bar well above the full figures stops it (on flat ground, one to cross too)"


def test_stopping_evaluations_early_keeps_the_finalists_and_the_table(tmp_path, monkeypatch):
    # The same run with every evaluation walking every selection robot writes the same
    # finalists.csv and table.bin: stopping early saves time and changes no choice.
    from bipedq import training
    cfg = RunConfig("daq", "flat", 40, 0, max_steps=60, robots="bioloid", selection_robots=4,
                    finalists=2, eval_every=5, hyper={"decay_T": 5.0, "prior_action": 10.0, "alpha": 0.9})
    train(cfg, tmp_path / "stopping", progress=False, generation=1)
    # resumed halfway, the robots are walked in the same order (the checkpoint keeps it)
    train(dataclasses.replace(cfg, episodes=20), tmp_path / "resumed", progress=False, generation=1)
    train(cfg, tmp_path / "resumed", resume=True, progress=False, generation=1)
    assert (tmp_path / "resumed" / "eval.csv").read_bytes() == (tmp_path / "stopping" / "eval.csv").read_bytes()
    monkeypatch.setattr(training.Finalists, "entry_key", lambda self: None)
    train(cfg, tmp_path / "every_robot", progress=False, generation=1)
    files = lambda d: [(tmp_path / d / f).read_bytes() for f in ("finalists.csv", "table.bin", "log.csv")]  # noqa: E731
    assert files("stopping") == files("every_robot")
    stopped = read_eval_log(tmp_path / "stopping" / "eval.csv")["robots"]
    assert (read_eval_log(tmp_path / "every_robot" / "eval.csv")["robots"] == 4).all()
    assert (stopped < 4).any(), "some evaluations stopped early"


def test_a_family_runs_table_is_the_finalist_that_walks_best_on_fresh_robots(tmp_path):
    # table.bin's policy is the best of many greedy evaluations on the same selection robots, so
    # the luckiest on them (docs/learners.md, "Finalists"). The best few, the untrained policy
    # (here the SE_short prior) among them, walk again on robots fresh to them; the best there is
    # what table.bin holds.
    import csv
    cfg = RunConfig("daq", "flat", 40, 0, max_steps=60, robots="bioloid", selection_robots=3,
                    finalists=3, eval_every=10, hyper={"decay_T": 5.0, "prior_action": 14.0, "alpha": 0.9})
    train(cfg, tmp_path, progress=False, generation=1)
    with open(tmp_path / "finalists.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    evals = read_eval_log(tmp_path / "eval.csv")
    walked_all = evals["robots"] == 3          # the others stopped once they could not be finalists
    on_selection = sorted(zip(-evals["crossed"][walked_all], -evals["steps"][walked_all],
                              -evals["distance_m"][walked_all], evals["episode"][walked_all]))
    assert [int(r["episode"]) for r in rows] == [int(e) for *_, e in on_selection[:3]], "the 3 best"
    fresh = lambda r: (int(r["confirm_crossed"]), float(r["confirm_steps"]), float(r["confirm_distance_m"]))  # noqa: E731
    chosen = [r for r in rows if r["chosen"] == "1"]
    assert len(chosen) == 1 and fresh(chosen[0]) == max(fresh(r) for r in rows)
    meta, _ = read_checkpoint(tmp_path / "checkpoint.npz")
    assert meta["best"]["episode"] == int(chosen[0]["episode"])         # table.bin's policy
    family = envs.load_robot_family("bioloid")
    assert not set(map(repr, family.confirmation(3))) & set(map(repr, family.selection(3) + family.held_out(3)))


def test_a_blend_is_the_family_gait_moved_toward_another_action_only_where_it_walks_better():
    from bipedq import robustness as R
    from bipedq.training import priors as P
    from bipedq.evaluate import constant_policy
    family = envs.load_robot_family("bioloid")
    count, steps = 4, 40
    action, bias = P.best_family_blend("flat", family, steps, count=count)
    assert action == R.best_family_constant("flat", family, steps)
    robots = family.selection(count)

    def score(b):
        w = R.walk_robots(constant_policy(action, b), "", "flat", robots, steps)
        return w.full, float(np.mean(w.distance_m))
    if any(bias):
        assert bias in {P.blend_bias(action, t, s) for t in range(16) if t != action for s in P.BLEND_SHARES}
        assert max(map(abs, bias)) <= 300 and score(bias) > score((0,) * 7)
    else:
        assert bias == (0,) * 7


def test_evaluate_walks_a_prior_bias_runs_starting_gait_beside_the_table(tmp_path, capsys):
    bias = [-70, -30, -30, -88, -88, 106, -106]
    cfg = RunConfig("caq", "flat", 3, 0, max_steps=20, robots="bioloid", selection_robots=2, finalists=1,
                    hyper={"decay_T": 5.0, "prior_action": 14, "prior_margin": 0.3, "prior_bias_cdeg": bias})
    train(cfg, tmp_path, progress=False, generation=1)
    from bipedq.cli import main
    assert main(["evaluate", str(tmp_path), "--robots", "bioloid", "--count", "2", "--max-steps", "20"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "action 14 + bias" in x)
    from bipedq import robustness as R
    from bipedq.evaluate import constant_policy
    robots = envs.load_robot_family("bioloid").held_out(2)
    walks = R.walk_robots(constant_policy(14, bias), "action 14 + bias", "flat", robots, 20)
    assert line.strip().startswith(walks.line().strip()) and "the gait the run started from" in line


def test_evaluate_walks_a_per_phase_prior_runs_starting_gait_beside_the_table(tmp_path, capsys):
    gait = [1, 13, 0, 14, 14, 14, 14]
    cfg = RunConfig("daq", "flat", 3, 0, max_steps=30, robots="bioloid", selection_robots=2, finalists=1,
                    hyper={"decay_T": 5.0, "prior_action": gait, "prior_margin": 0.3})
    train(cfg, tmp_path, progress=False, generation=1)
    from bipedq.cli import main
    assert main(["evaluate", str(tmp_path), "--robots", "bioloid", "--count", "2", "--max-steps", "30"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "actions 1,13,0,14,14,14,14" in x)
    from bipedq import robustness as R
    from bipedq.evaluate import phase_gait_policy, walk
    robots = envs.load_robot_family("bioloid").held_out(2)
    walks = R.walk_robots(phase_gait_policy(gait), "actions 1,13,0,14,14,14,14", "flat", robots, 30)
    assert line.strip().startswith(walks.line().strip()) and "the gait the run started from" in line
    # the gait is what it says: each phase its own action, whatever the robot feels
    r = walk(phase_gait_policy(gait), envs.make_env("flat"), "flat", 0, 15, robot=robots[0])
    assert r.actions[:8] == [1, 13, 0, 14, 14, 14, 14, 13]     # phase 1 starts the walk only


def test_the_phase_gait_search_keeps_only_changes_that_walk_its_robots_better():
    # scripts/phase_gait.py finds docs/learners.md's per-phase prior; keep it running and right
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / "scripts" / "phase_gait.py"
    spec = importlib.util.spec_from_file_location("phase_gait", path)
    pg = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(pg)
    env, steps = envs.make_env("flat"), 40
    robots = envs.load_robot_family("bioloid").selection(4)
    whole = lambda acts: pg.judge(acts, env, robots, range(len(robots)), steps)[:2]   # noqa: E731
    start = (10,) * 7                            # a constant that falls on some of them
    best, key = pg.search(env, robots, start, [10, 12, 14], steps, passes=2, echo=lambda *_: None)
    assert key == whole(best) and key > whole(start)    # 3 of 4 walk 40 phases from it, 4 after
    for phase in range(7):                       # no single phase's change walks them better
        for a in (10, 12, 14):
            assert whole(best[:phase] + (a,) + best[phase + 1:]) <= key
    # a judgement that stops early stops after one fall more than the bar, on those robots
    full, _, walked, falls = pg.judge(start, env, robots, range(len(robots)), steps, bar_falls=0)
    assert (len(falls) == 1 and walked == full + 1) or (not falls and walked == len(robots))


def test_a_tables_judgement_is_the_same_from_baselines_walked_once_for_every_table(caq_flat):
    # bipedq report walks each terrain's constant gaits once (robustness.baselines) and judges
    # every table of that terrain beside them: the same figures as walking them per table.
    from bipedq import robustness as R
    out, _ = caq_flat
    table = load_table(out)
    given = R.baselines("uphill", "bioloid", 3, seed=0, max_steps=12)
    alone = R.held_out(table, "uphill", "bioloid", 3, 0, max_steps=12)
    shared = R.held_out(table, "uphill", "bioloid", 3, 0, max_steps=12, given=given)
    assert dataclasses.asdict(shared) == dataclasses.asdict(alone)
    assert alone.baseline.steps and alone.family_baseline.count == 3
    assert (R.one_at_a_time(table, "uphill", "bioloid", 12, given=given)
            == R.one_at_a_time(table, "uphill", "bioloid", 12))
    with pytest.raises(ValueError, match="count"):
        R.held_out(table, "uphill", "bioloid", 4, 0, max_steps=12, given=given)


@pytest.mark.parametrize("terrain, steps", [("flat", 60), ("seesaw", 100)])
def test_the_family_constant_is_the_best_of_every_action_walked_on_every_robot(terrain, steps):
    # best_family_constant stops walking an action once it cannot pass the best: the choice
    # is family_constant_scores()'s argmax all the same (crossings on the seesaw).
    from bipedq import robustness as R
    family = envs.load_robot_family("bioloid")
    count = 6
    scores = R.family_constant_scores(terrain, family, steps, count)
    best = max(range(16), key=lambda a: (*scores[a], -a))
    assert R.best_family_constant(terrain, family, steps, count) == best
    assert len({s[0] for s in scores}) > 1, "the actions differ on these robots: the test can fail"


@pytest.mark.parametrize("terrain", ["flat", "seesaw", "uphill"])
def test_a_greedy_evaluation_through_walk_fixed_is_the_step_by_step_episode(caq_flat, terrain):
    # evaluate_greedy asks the greedy policy once per (phase, state, stage) and walks without
    # each step's observation and info (BioloidEnv.walk_fixed): the same episode, bit for bit.
    from bipedq.learners.ktl import KTL, load_experience
    from bipedq.training import make_learner
    out, _ = caq_flat
    caq = make_learner(RunConfig("caq", "flat", 1))
    caq.load_arrays(read_checkpoint(out / "checkpoint.npz")[1])
    learners = [caq, KTL([load_experience(out), load_experience(out)])]
    learners[1].ktl_q[:] = [[0.0, 1.0], [1.0, 0.0], [0.0, 1.0]]
    env = envs.make_env(terrain, robots="bioloid")
    robots = envs.load_robot_family("bioloid").held_out(4)
    for learner in learners:
        for k, robot in enumerate(robots + [None]):
            rng = common.EpisodeDraws(np.random.default_rng([0, k, 2]))
            stepwise = episode_loop._episode(env, learner, k, 0, 60, rng, False, True, robot)
            assert episode_loop.evaluate_greedy(env, learner, k, 0, 60, robot=robot) == stepwise


@pytest.mark.parametrize("terrain", ["flat", "seesaw"])
def test_a_training_episode_through_walk_learning_is_the_step_by_step_episode(caq_flat, terrain):
    # run_episode walks a learner's episode through the env's walk_learning (act, the phase,
    # learn): the same episodes, the same draws and the same learned arrays as step by step,
    # for DAQ, CAQ and KTL, learning or only exploring.
    from bipedq.learners.ktl import KTL, load_experience
    from bipedq.training import make_learner
    out, _ = caq_flat
    experiences = [load_experience(out), load_experience(out)]

    def learners():
        daq, caq = make_learner(RunConfig("daq", "flat", 1)), make_learner(RunConfig("caq", "flat", 1))
        caq.load_arrays(read_checkpoint(out / "checkpoint.npz")[1])
        return [daq, caq, KTL(experiences)]

    env = envs.make_env(terrain, robots="bioloid")
    walked = []
    for learn in (True, False):
        for fast, stepwise in zip(learners(), learners()):
            for episode in range(4):
                rng = common.episode_rng(5, episode)
                expected = episode_loop._episode(env, stepwise, episode, 5, 80, rng, learn, False)
                assert episode_loop.run_episode(env, fast, episode, 5, 80, learn) == expected
                walked.append((expected.steps, expected.random_steps))
            for name, array in stepwise.arrays().items():
                assert np.array_equal(fast.arrays()[name], array), name
    assert len(set(walked)) > 3 and max(s for s, _ in walked) > 20 and max(r for _, r in walked) > 0


@pytest.mark.parametrize("terrain", ["flat", "seesaw"])
def test_a_table_or_gait_walked_through_walk_fixed_is_the_step_by_step_walk(caq_flat, terrain):
    # evaluate.walk takes a FixedPolicy (a table, a constant or per-phase gait, a KTL switch)
    # through the env's walk_fixed: every phase's action and experience, the distance, the fall
    # and the crossing are the step-by-step walk's.
    from bipedq.evaluate import FixedPolicy, constant_policy, load_table, phase_gait_policy, table_policy, walk
    from bipedq.learners.ktl import fixed_switch, load_experience
    out, _ = caq_flat
    policies = [table_policy(load_table(out)), constant_policy(3), phase_gait_policy([1, 13, 0, 14, 14, 14, 14]),
                fixed_switch([load_experience(out), load_experience(out)], (1, 0, 1))]
    env = envs.make_env(terrain, robots="bioloid")
    robots = envs.load_robot_family("bioloid").held_out(4)
    walked = []
    for policy in policies:
        assert isinstance(policy, FixedPolicy)
        for robot in robots + [None]:
            fixed = walk(policy, env, terrain, seed=3, robot=robot)
            stepwise = walk(lambda obs: policy(obs), env, terrain, seed=3, robot=robot)  # a plain function
            assert fixed == stepwise
            walked.append(fixed.steps)
    assert max(walked) > 20 and min(walked) < max(walked)


def test_sim3d_walks_a_fixed_policy_through_its_python_loop_as_step_by_step(caq_flat):
    # sim3d's env inherits walk_fixed, whose C path is sim2d's model's only: its own model
    # walks the Python loop, the same walk as step by step.
    from bipedq.evaluate import load_table, table_policy, walk
    out, _ = caq_flat
    policy = table_policy(load_table(out))
    env = envs.make_env("flat", sim="sim3d")
    fixed = walk(policy, env, "flat", seed=2, max_steps=40)
    assert fixed == walk(lambda obs: policy(obs), env, "flat", seed=2, max_steps=40)
    assert fixed.steps > 5
