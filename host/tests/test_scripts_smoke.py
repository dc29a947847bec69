"""The research scripts in scripts/ run, each on a tiny budget, and print the lines they promise
(as CleanRL runs each algorithm for a few steps): a script that stops running is found here, not
by the next person who needs its measurement. What the figures are is for the script's own
docs/experiments page; these only check that it runs to the end and reports.

Each runs as a user runs it, `python scripts/X.py ...`, from a tmp_path folder (a script must not
depend on the working directory or write into the checkout). The runs they read (a report's
NAME/seedS folders) are trained here, a few episodes of a few phases each."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bipedq import paths
from bipedq.training import RunConfig, train

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"


def run(script: str, *args, cwd: Path) -> list[str]:
    """The script's stdout lines; the test fails with its stderr when it exits non-zero."""
    proc = subprocess.run([sys.executable, str(SCRIPTS / script), *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, f"{script} {' '.join(map(str, args))} exited {proc.returncode}:\n{proc.stderr}"
    return proc.stdout.splitlines()


def starting(lines: list[str], prefix: str) -> list[str]:
    return [line for line in lines if line.startswith(prefix)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """A report's runs folder, tiny: {flat,uphill,downhill}_caq and flat_daq, seed 0."""
    root = tmp_path_factory.mktemp("runs")
    for algo, terrain in (("caq", "flat"), ("daq", "flat"), ("caq", "uphill"), ("caq", "downhill")):
        cfg = RunConfig(algo=algo, terrain=terrain, episodes=2, seed=0, max_steps=10,
                        hyper={"decay_T": 1.0})
        train(cfg, root / f"{terrain}_{algo}" / "seed0", progress=False)
    return root


def test_bias_landscape(runs, tmp_path):
    lines = run("bias_landscape.py", "--constant", 14, "--shares", 0.5, "--phases", 8, cwd=tmp_path)
    assert lines[0] == "SE_short on held-out robot 0" and lines[1].startswith("  no trim:   8 phases")
    assert len(starting(lines, "  toward ")) == 15          # every other action, one share each


def test_bias_landscape_of_a_caq_run_on_sim3d(runs, tmp_path):
    pytest.importorskip("mujoco")
    lines = run("bias_landscape.py", "--run", runs / "flat_caq" / "seed0", "--sim3d", "--shares", 0.5,
                "--phases", 4, cwd=tmp_path)
    assert lines[0].endswith("on sim3d") and lines[1].startswith("  no trim:")
    assert len(starting(lines, "  toward ")) == 15


def test_caq_variants_train_and_bias_sweep(runs, tmp_path):
    lines = run("caq_variants.py", "train", "along-action", "--episodes", 3, "--out", tmp_path / "v",
                cwd=tmp_path)
    assert lines[-1].startswith("along-action seed 0, 3 episodes: mean steps, first tenth ")
    assert (tmp_path / "v" / "table.bin").is_file()
    lines = run("caq_variants.py", "bias-sweep", runs / "flat_caq" / "seed0", "--max-steps", 5,
                cwd=tmp_path)
    assert lines[0].startswith("constant bias on one element")
    assert "Gaussian noise on all seven elements (6 episodes each)" in lines
    assert len([line for line in lines if " cdeg: " in line]) == 7 * 4 + 8


def test_learn_on_robot_sim(runs, tmp_path):
    lines = run("learn_on_robot_sim.py", "--robots", 1, "--episodes", 2, "--init-runs",
                runs / "flat_{algo}" / "seed0", "--out", tmp_path / "out", cwd=tmp_path)
    rows = [json.loads(line) for line in lines if line.startswith("{")]
    assert [r["algo"] for r in rows] == ["daq", "caq"]
    assert all({"full", "steady_from", "before_m", "after_m", "last5_m"} <= set(r) for r in rows)
    assert starting(lines, "daq: greedy distance before ") and starting(lines, "caq: greedy distance before ")
    assert len(json.loads((tmp_path / "out" / "results.json").read_text())) == 2


@pytest.mark.skipif(not paths.NATIVE_FIRMWARE.is_file(),
                    reason=f"{paths.NATIVE_FIRMWARE} is not built (make -C firmware -f pio.mk build)")
def test_learn_on_robot_through_the_native_firmware(runs, tmp_path):
    out = tmp_path / "out"
    lines = run("learn_on_robot.py", "--firmware", "native", "--robots", 0, "--episodes", 2, "--algos", "daq",
                "--init-runs", runs / "flat_{algo}" / "seed0", "--out", out, cwd=tmp_path)
    (row,) = [json.loads(line) for line in lines]
    assert row["firmware"] == "native" and row["robot"] == "bioloid held-out 0" and row["algo"] == "daq"
    assert row["turnaround_ms"]["n"] > 0 and {"greedy_before", "greedy_after", "fallback_steps"} <= set(row)
    lines = run("learn_on_robot.py", "--evaluate", "--draws", 2, "--robots", 0, "--algos", "daq",
                "--out", out, cwd=tmp_path)
    (row,) = [json.loads(line) for line in lines]
    assert row["draws"] == 2 and row["before"]["of"] == row["after"]["of"] == 2


def test_learnability_train(tmp_path):
    (line,) = run("learnability_train.py", "--train", "daq", "--episodes", 3, "--lean-deg", 2.5, cwd=tmp_path)
    figures = json.loads(line)
    assert figures["algo"] == "daq" and {"first50", "last50", "ratio"} <= set(figures)


def test_phase_gait(tmp_path):
    lines = run("phase_gait.py", "--selection", 2, "--held-out", 2, "--start", 14, "--actions", 12, 14,
                cwd=tmp_path)
    assert starting(lines, "chosen on 2 selection robots")
    assert starting(lines, "held-out, constant SE_short") and starting(lines, "held-out, per phase")


def test_seesaw_switches(runs, tmp_path):
    lines = run("seesaw_switches.py", "--runs", runs, "--count", 1, "--max-steps", 5, cwd=tmp_path)
    assert lines[0].startswith("rising / level / falling: crossings of 1 selection, 1 held-out robots")
    assert len(lines) == 1 + 5 ** 3                          # every stage -> policy switch


def test_training_decay(tmp_path):
    # 150 episodes: enough for some rows' greedy action to leave the prior (steps 3 and 4)
    lines = run("training_decay.py", "--episodes", 150, "--snap-every", 75, "--robots", 3, "--rows", 1,
                cwd=tmp_path)
    for step in ("1. DAQ, configs/flat_daq_family.toml", "2. greedy tables on 3 held-out robots",
                 "3. the 1 most visited rows", "5. the same run with a prior margin of 0.3"):
        assert starting(lines, step), step
    assert len([line for line in lines if "training episodes' mean phases" in line]) == 2 + 2   # 2 snapshots a run
    assert len(starting(lines, "  learned, episode ")) == len(starting(lines, "  margin 0.3, episode ")) == 2


def test_unload_event_events_and_trace(tmp_path):
    # N_long (5) 'falls' on the first two held-out robots within 20 phases; robot 0 for real: the
    # rule fires as its torso tilts past 35 deg, which ends the walk
    lines = run("unload_event.py", "--events", "--action", 5, "--robots", 2, "--max-steps", 20, cwd=tmp_path)
    assert len(starting(lines, "robot ")) == 2 and lines[-1].startswith("N_long: 2/2 'fall'")
    lines = run("unload_event.py", "--trace", 0, "--action", 5, "--robots", 1, "--before", 1, "--after", 1,
                "--max-steps", 20, cwd=tmp_path)
    assert "rule fires on cycles" in lines[0]
    cycles = starting(lines, "cycle ")
    assert len(cycles) == 2 and cycles[-1].endswith("<- rule fires")     # the cycle before, the fire
    assert len(starting(lines, "   sag: ")) == len(starting(lines, "   lat: ")) == 2


def test_unload_event_settings(tmp_path):
    lines = run("unload_event.py", "--settings", "--only", "base", "substeps_2", "--robots", 1,
                "--max-steps", 5, cwd=tmp_path)
    assert starting(lines, "SE_short on 1 held-out robots")
    assert starting(lines, "base ") and starting(lines, "substeps_2 ")


def test_unload_event_on_sim3d(tmp_path):
    pytest.importorskip("mujoco")
    lines = run("unload_event.py", "--sim3d", "--sim3d-actions", 14, "--max-steps", 5, cwd=tmp_path)
    assert starting(lines, "sim3d nominal, SE_short") and starting(lines, "sim3d SE_short on 1 robot(s)")


def test_which_robots_fall(runs, tmp_path):
    table = runs / "flat_caq" / "seed0"
    lines = run("which_robots_fall.py", "--count", 3, "--constants", 12, 14, "--tables", table,
                "--blend", 14, 12, cwd=tmp_path)
    for policy in (f"{table}: ", "constant S_short: ", "constant SE_short: "):
        assert starting(lines, policy), policy
    assert len(starting(lines, "SE_short 0.")) == 3         # the blend's shares
    assert starting(lines, "robots no constant of S_short, SE_short walks: ")


def test_the_walk_with_the_rule_ignored_is_the_envs_walk():
    # unload_event.py walks the env's model cycle by cycle with sim2d.gait.GaitTable.goals:
    # until the rule fires that is env.step's walk, start cycles included
    import numpy as np

    from sim2d.env import BioloidEnv
    from sim2d.gait import GaitParams, GaitTable, StartCycle, keyframes
    from sim2d.model import control_cycle
    short, _ = keyframes(GaitParams(step_m=0.02))
    gait = GaitTable.profile().replace(start=(StartCycle(keyframes=short, phase_cycles=(24,) + (12,) * 6),))
    stepped, walked = BioloidEnv("flat", gait=gait), BioloidEnv("flat", gait=gait)
    bias = (20, -10, 0, 5, 0, 0, -30)
    for env in (stepped, walked):
        env.reset(seed=0)
    for step in range(16):
        stepped.step({"action": 14, "bias_cdeg": np.array(bias, float)})
        phase = walked.clock.phase
        _, cycles, _ = gait.cycle(step)
        walked.clock.phase_cycles = cycles
        goals = gait.goals(step, phase, 14, bias)
        for _ in range(cycles[phase - 1]):
            registers = control_cycle(walked.model, goals)
            walked.clock.tick()
        assert registers == stepped.model.foot_registers(), step
        assert walked.clock.phase == stepped.clock.phase
    assert walked.model.distance_m == stepped.model.distance_m > 0
