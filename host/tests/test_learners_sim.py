"""Short trainings against the real simulator (sim2d): each learner improves, and `bipedq
evaluate` walks the exported table as the firmware would. Same seed, same run is stated once per
package: the trainer's in test_learners_core.py, the env's in sim2d/tests/test_sim2d_env.py."""
from __future__ import annotations

import numpy as np
import pytest

from bipedq.cli import main
from bipedq.evaluate import evaluate_table, load_table
from bipedq.learners import common
from bipedq.learners.trainer import RunConfig, read_eval_log, read_log, train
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
def test_learning_on_flat_ground_lengthens_episodes(tmp_path, caq_flat, algo):
    log = caq_flat[1] if algo == "caq" else _train(tmp_path / algo, algo)
    first, last = log["steps"][:50].mean(), log["steps"][-50:].mean()
    # stated margin: the last 50 episodes run at least twice as many gait phases as the first
    # 50 (measured on seed 0: DAQ 112 -> 293, CAQ 57 -> 170; seed 1: 97 -> 211, 46 -> 161)
    assert last >= 2.0 * first, (algo, first, last)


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
    # On sim2d's seesaw NE_short (2), S_short (12) and SE_short (14), each held alone, fall
    # before the far end; 6 of the 27 fixed stage -> action switches cross, all with NE_short
    # while the board rises. KTL must find one within the paper's 100 episodes (it does on
    # seeds 0-7).
    from sim2d.terrain import SEESAW_FINISH_M
    from bipedq.learners.ktl import KTL, Experience
    env = common.make_env("seesaw")
    experiences = [Experience.constant(a) for a in (2, 12, 14)]
    for e in experiences:
        alone = common.evaluate_greedy(env, KTL([e]), 0, 0, 100)
        assert alone.fallen and alone.distance_m < SEESAW_FINISH_M, (e.source, alone)
    ktl = KTL(experiences)
    for episode in range(100):
        common.run_episode(env, ktl, episode, seed=0, max_steps=100)
    walk = common.evaluate_greedy(env, ktl, 100, 0, 100)
    assert not walk.fallen and walk.distance_m >= SEESAW_FINISH_M, (walk, ktl.ktl_q)
    assert ktl.ktl_q[0].argmax() == 0, ktl.ktl_q       # NE_short while the board rises


def test_the_documented_caq_variants_run_and_change_what_they_say(tmp_path):
    # scripts/caq_variants.py reproduces docs/learners.md's CAQ table; keep it running
    import importlib.util
    from pathlib import Path

    from bipedq.learners.trainer import read_checkpoint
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
# 300 flat phases on 25 of the 50 held-out bioloid robots; SE_short, the constant gait that does
# best on the family's selection robots, on 29. A short training over the family that starts
# from SE_short (prior_action) with alpha 0.1 keeps that (29 measured on seeds 0 and 1); with
# Table 1's alpha 0.9 the same training loses it (8): one robot's lucky step rewrites an entry.
# docs/learners.md, "Learning over a robot family", has the full-schedule figures.
FAMILY_EPISODES = 300
FAMILY_HYPER = {"decay_T": task.decay_T_for(FAMILY_EPISODES), "prior_action": 14.0}


def _family_full(table, count=50) -> int:
    from bipedq import robustness
    from bipedq.evaluate import table_policy
    robots = common.load_robot_family("bioloid").held_out(count)
    return robustness.walk_robots(table_policy(table), "t", "flat", robots, 300).full


def test_training_over_a_family_walks_more_held_out_robots_than_an_untrained_table(tmp_path):
    from bipedq.learners.daq import DAQ
    from bipedq.learners.trainer import export_table
    export_table(tmp_path / "untrained.bin", DAQ(), generation=1)
    untrained = _family_full(load_table(tmp_path / "untrained.bin"))
    results = {}
    for alpha in (0.1, 0.9):
        out = tmp_path / f"alpha{alpha}"
        train(RunConfig("daq", "flat", FAMILY_EPISODES, 0, robots="bioloid",
                        hyper={**FAMILY_HYPER, "alpha": alpha}), out, progress=False, generation=1)
        drawn = set(read_log(out / "log.csv")["robot"])
        assert len(drawn) == FAMILY_EPISODES and "nominal" not in drawn, "a new robot each episode"
        results[alpha] = _family_full(load_table(out))
    assert results[0.1] > untrained, (results, untrained)
    assert results[0.9] < untrained, (results, untrained)
