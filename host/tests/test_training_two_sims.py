"""Training over both simulators (--sim sim2d,sim3d) and under a disturbance set
(--disturbances): which simulator each episode walks, as a function of the episode; the log's
sim column, and a resume that writes exactly the log of an uninterrupted run; evaluations that
walk every selection robot on each simulator, under the set's selection draws (finalists under
its confirmation draws); a run on one simulator logging as it always did; bad values as one
line through the CLI."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bipedq import envs
from bipedq.errors import UserError
from bipedq.training import RunConfig, episode_loop, load_config_file, read_checkpoint, read_log, train
from bipedq.training.logs import LOG_FIELDS, log_rows

pytest.importorskip("mujoco")

BIPEDQ = [sys.executable, "-m", "bipedq.cli"]
CONFIGS = Path(__file__).resolve().parents[2] / "configs"
# log.csv's columns before there was a sim column: a run on one simulator still writes them
OLD_LOG_HEADER = ["episode", "steps", "distance_m", "fallen", "return", "random_steps", "epsilon",
                  "crossed", "robot", "fallback_steps"]


def two_sims(**kw) -> RunConfig:
    """A short run over both simulators and the bioloid family: a third of its episodes on sim3d."""
    settings = dict(algo="caq", terrain="flat", episodes=6, seed=3, max_steps=20, robots="bioloid",
                    sim="sim2d,sim3d", sim3d_share=1 / 3, selection_robots=2, finalists=2,
                    eval_every=3, checkpoint_every=2, hyper={"alpha": 0.1, "prior_action": 5.0})
    settings.update(kw)
    return RunConfig(**settings)


@pytest.mark.parametrize("share", [0.0, 0.25, 1 / 3, 0.5, 0.7, 1.0])
def test_each_episodes_simulator_is_a_function_of_the_episode_in_the_share_given(share):
    cfg = two_sims(sim3d_share=share).validate()
    sims = [cfg.episode_sim(k) for k in range(600)]
    assert sims == [cfg.episode_sim(k) for k in range(600)] == [two_sims(sim3d_share=share, seed=9)
                                                                 .episode_sim(k) for k in range(600)]
    for n in (1, 7, 30, 600):     # in every stretch from the start, within one episode of the share
        assert abs(sims[:n].count("sim3d") - share * n) < 1, (n, share)
    assert set(sims) <= {"sim2d", "sim3d"}
    half = two_sims(sim3d_share=None).validate()
    assert [half.episode_sim(k) for k in range(6)] == ["sim2d", "sim3d"] * 3
    assert RunConfig("caq", "flat", 1, sim="sim3d").episode_sim(5) == "sim3d"
    assert RunConfig("caq", "flat", 1, sim="sim3d,sim2d").sims == ("sim2d", "sim3d")


def test_a_two_sims_run_logs_both_judges_on_both_and_resumes_to_the_same_files(tmp_path, monkeypatch):
    cfg = two_sims()
    walked = []                       # (simulator, robot) of every greedy walk
    evaluate = episode_loop.evaluate_greedy

    def spy(env, learner, episode, seed, max_steps, robot=None, disturbances=None):
        walked.append((episode, env.simulator, robot))
        return evaluate(env, learner, episode, seed, max_steps, robot=robot, disturbances=disturbances)
    monkeypatch.setattr(episode_loop, "evaluate_greedy", spy)
    train(cfg, tmp_path / "whole", progress=False, generation=1)
    monkeypatch.setattr(episode_loop, "evaluate_greedy", evaluate)

    whole = tmp_path / "whole"
    log = read_log(whole / "log.csv")
    assert (whole / "log.csv").read_text().splitlines()[0].split(",") == LOG_FIELDS
    assert list(log["sim"]) == [cfg.episode_sim(k) for k in range(6)] == ["sim2d", "sim2d", "sim3d"] * 2
    assert len(set(log["robot"])) == 6, "a new robot of the family each episode, on either simulator"
    evals = log_rows(whole / "eval.csv")
    assert [int(r["episode"]) for r in evals] == [0, 3, 6]
    first = evals[0]         # the untrained policy: every selection robot walked on each simulator
    assert (first["robots"], first["sim2d_robots"], first["sim3d_robots"]) == ("4", "2", "2")
    selection = envs.load_robot_family("bioloid").selection(2, cfg.seed)
    at_zero = [(s, selection.index(r)) for e, s, r in walked if e == 0 and r in selection]
    assert sorted(at_zero) == [(s, i) for s in ("sim2d", "sim3d") for i in range(2)]
    confirmation = envs.load_robot_family("bioloid").confirmation(2, cfg.seed)
    assert {(s, r) for _, s, r in walked if r in confirmation} == {(s, r) for s in ("sim2d", "sim3d")
                                                                   for r in confirmation}
    finalists = log_rows(whole / "finalists.csv")
    assert "0" in [r["episode"] for r in finalists], "the untrained prior competes as a finalist"
    assert all(int(r["confirm_sim2d_fallen"]) + int(r["confirm_sim3d_fallen"]) == int(r["confirm_fallen"])
               for r in finalists)

    # Ctrl-C in the 5th episode: the episode finishes, the checkpoint is written, the resume
    # walks the 6th where the uninterrupted run did
    run_episode, calls = episode_loop.run_episode, []

    def interrupted(*a, **k):
        calls.append(1)
        if len(calls) == 5:
            os.kill(os.getpid(), signal.SIGINT)
        return run_episode(*a, **k)
    monkeypatch.setattr(episode_loop, "run_episode", interrupted)
    s = train(cfg, tmp_path / "cut", progress=False, generation=1)
    monkeypatch.setattr(episode_loop, "run_episode", run_episode)
    assert s.interrupted and s.episodes_done == 5
    train(cfg, tmp_path / "cut", resume=True, progress=False, generation=1)
    for name in ("log.csv", "eval.csv", "finalists.csv", "table.bin"):
        assert (tmp_path / "cut" / name).read_bytes() == (whole / name).read_bytes(), name


def test_a_run_on_one_simulator_logs_without_the_sim_column_and_an_older_log_resumes(tmp_path):
    # A run on one simulator writes the log every run wrote before there were two (its
    # simulator is the run's), so an older log resumes; a run over both must have the column.
    from learners_toyenv import toy_factory
    cfg = RunConfig("daq", "flat", 4, 1, max_steps=20, checkpoint_every=2)
    train(cfg, tmp_path / "one", progress=False, env_factory=toy_factory, generation=1)
    text = (tmp_path / "one" / "log.csv").read_text()
    assert text.splitlines()[0].split(",") == OLD_LOG_HEADER
    assert list(read_log(tmp_path / "one" / "log.csv")["sim"]) == [""] * 4
    train(RunConfig("daq", "flat", 6, 1, max_steps=20, checkpoint_every=2), tmp_path / "one", resume=True,
          progress=False, env_factory=toy_factory, generation=1)
    assert (tmp_path / "one" / "log.csv").read_text().startswith(text)

    cfg = two_sims(episodes=2, eval_every=2)
    train(cfg, tmp_path / "two", progress=False, generation=1)
    rows = log_rows(tmp_path / "two" / "log.csv")
    from bipedq.training.logs import rewrite_log
    rewrite_log(tmp_path / "two" / "log.csv", [{k: r[k] for k in OLD_LOG_HEADER} for r in rows], OLD_LOG_HEADER)
    with pytest.raises(UserError, match="not a training log of this run"):
        train(two_sims(episodes=3, eval_every=2), tmp_path / "two", resume=True, progress=False)


def test_disturbances_are_drawn_in_training_and_judged_on_the_selection_and_confirmation_draws(tmp_path, monkeypatch):
    from sim2d.disturbances import load_disturbances
    pushes = tmp_path / "early_pushes.toml"
    pushes.write_text('name = "early"\n[push]\n'
                      'count = { value = 1, why = "one" }\n'
                      'step = { value = [1, 4], why = "within a short test episode" }\n'
                      'direction = { value = "both", why = "any" }\n'
                      'impulse_Ns = { value = [0.1, 0.3], why = "small" }\n')
    made, applied = [], []
    make_env = envs.make_env

    def spy_env(*a, **k):
        env = make_env(*a, **k)
        made.append(env)
        walk_learning = env.walk_learning

        def recorded(*wa, **wk):
            out = walk_learning(*wa, **wk)
            applied.append((env.simulator, env.episode_disturbances, env._info()["disturbances"]))
            return out
        env.walk_learning = recorded
        return env
    evaluated = []
    evaluate = episode_loop.evaluate_greedy

    def spy_eval(env, learner, episode, seed, max_steps, robot=None, disturbances=None):
        evaluated.append((episode, env.simulator, robot, disturbances))
        return evaluate(env, learner, episode, seed, max_steps, robot=robot, disturbances=disturbances)
    monkeypatch.setattr(envs, "make_env", spy_env)
    monkeypatch.setattr(episode_loop, "evaluate_greedy", spy_eval)
    cfg = two_sims(disturbances=str(pushes))
    train(cfg, tmp_path / "pushed", progress=False, generation=1)

    dset = load_disturbances(pushes)
    assert {e.simulator for e in made} == {"sim2d", "sim3d"} and all(e.disturbances.name == "early" for e in made)
    assert [s for s, _, _ in applied] == [cfg.episode_sim(k) for k in range(6)]
    for sim, drawn, info in applied:      # each training episode a draw of the set, applied
        assert drawn.set_name == "early" and drawn.simulator == sim and len(drawn.pushes) == 1
        assert [d["kind"] for d in info] == ["push"] and 0.1 <= info[0]["impulse_Ns"] <= 0.3
    family = envs.load_robot_family("bioloid")
    for stream in ("selection", "confirmation"):
        robots = getattr(family, stream)(2, cfg.seed)
        want = {(sim, i, getattr(dset, stream)(2, cfg.seed, sim)[i]) for sim in ("sim2d", "sim3d") for i in range(2)}
        got = {(sim, robots.index(r), d) for _, sim, r, d in evaluated if r in robots}
        assert got == want, stream      # robot k with the stream's episode k, at every evaluation
    # the same run is a pure function of its settings: again, the same log
    monkeypatch.setattr(envs, "make_env", make_env)
    monkeypatch.setattr(episode_loop, "evaluate_greedy", evaluate)
    train(cfg, tmp_path / "again", progress=False, generation=1)
    assert (tmp_path / "again" / "log.csv").read_bytes() == (tmp_path / "pushed" / "log.csv").read_bytes()
    plain = tmp_path / "plain"
    train(two_sims(), plain, progress=False, generation=1)
    assert not np.array_equal(read_log(plain / "log.csv")["return"], read_log(tmp_path / "pushed" / "log.csv")["return"])
    assert read_checkpoint(tmp_path / "pushed" / "checkpoint.npz")[0]["config"]["disturbances"] == str(pushes)


def test_the_two_sims_configs_are_valid_runs_over_both_simulators_and_pushes():
    for name in ("flat_caq", "flat_daq", "uphill_caq", "downhill_caq", "seesaw_ktl"):
        data = load_config_file(f"{name}_two_sims")
        cfg = RunConfig(**data).validate()
        assert cfg.sims == ("sim2d", "sim3d") and cfg.robots == "bioloid" and cfg.disturbances == "pushes", name
        if cfg.algo != "ktl":
            assert cfg.hyper["alpha"] == 0.1 and cfg.hyper["prior_margin"] == 0.3, name
        else:
            assert cfg.experiences == [f"runs/{t}_caq_two_sims" for t in ("flat", "uphill", "downhill")]


def cli(*args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*BIPEDQ, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("extra, fragments", [
    (["--sim", "sim2d,sim4d"], ["--sim", "unknown simulator 'sim4d'"]),
    (["--sim", "sim2d,sim2d"], ["--sim", "names one twice"]),
    (["--sim", "sim2d,sim3d", "--sim3d-share", "1.5"], ["--sim3d-share", "sim3d_share = 1.5", "[0, 1]"]),
    (["--sim", "sim2d,sim3d", "--sim3d-share", "-0.1"], ["--sim3d-share", "[0, 1]"]),
    (["--sim3d-share", "0.5"], ["--sim3d-share", "both simulators"]),
    (["--disturbances", "no_such_set"], ["--disturbances", "no disturbance set named 'no_such_set'", "pushes"]),
    (["--disturbances", "./missing.toml"], ["--disturbances", "missing.toml: no such file"]),
    (["--disturbances", "BADFILE"], ["--disturbances", "bad_set.toml", "'why' is required"]),
])
def test_bad_two_sims_and_disturbance_values_are_one_line_errors(tmp_path, extra, fragments):
    bad = tmp_path / "bad_set.toml"
    bad.write_text('name = "x"\n[push]\nstep = { value = 3 }\n')
    extra = [str(bad) if e == "BADFILE" else e for e in extra]
    r = cli("train", "--algo", "daq", "--terrain", "flat", "--episodes", "2", *extra, "--out", tmp_path / "r",
            cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipedq train: error: "), r.stderr
    for f in fragments:
        assert f in lines[0], lines[0]
    assert not (tmp_path / "r").exists()


def test_a_config_files_bad_share_names_the_file(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('algo = "caq"\nterrain = "flat"\nepisodes = 2\nsim = "sim2d,sim3d"\nsim3d_share = 2.0\n')
    r = cli("train", "--config", path, "--out", tmp_path / "r", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "mine.toml" in r.stderr and "sim3d_share" in r.stderr and "[0, 1]" in r.stderr, r.stderr
    with pytest.raises(UserError, match="seesaw"):
        RunConfig("ktl", "seesaw", 2, experiences=["x"], disturbances="ground").validate()


def test_a_config_file_may_list_the_simulators(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('algo = "caq"\nterrain = "flat"\nepisodes = 2\nsim = ["sim3d", "sim2d"]\n')
    cfg = RunConfig(**load_config_file(path)).validate()
    assert cfg.sim == "sim3d,sim2d" and cfg.sims == ("sim2d", "sim3d")
