"""`bipedq train` as a user meets it, through the CLI as a subprocess: every bad input is one
line naming the problem, exit status 2, no traceback, and the output folder as it was; two runs
into one folder cannot both write it; a resume refuses a log that is not the checkpoint's."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bipedq import runlock
from folder_digest import tree_digest
from bipedq.training import read_checkpoint, read_log

BIPEDQ = [sys.executable, "-m", "bipedq.cli"]
FLAT = ["--algo", "daq", "--terrain", "flat", "--episodes", "2"]


def bipedq(*args, cwd: Path, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*BIPEDQ, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=120, **kw)


def assert_one_line_error(r: subprocess.CompletedProcess, *fragments: str) -> None:
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("bipedq train: error: ")
    for f in fragments:
        assert f in lines[0], lines[0]


def toml(tmp_path: Path, body: str, name: str = "bad.toml") -> Path:
    path = tmp_path / name
    path.write_text('algo = "daq"\nterrain = "flat"\n' + body)
    return path


# (a config file's extra lines, or None; extra flags; fragments the message must hold)
BAD_INPUTS = {
    "alpha not a number": ('episodes = 2\n[hyper]\nalpha = "x"\n', [], ["bad.toml [hyper]", "alpha", "(0, 1]"]),
    "seed not a number": ('episodes = 2\nseed = "a"\n', [], ["bad.toml", "seed", "whole number"]),
    "robots a number": ("episodes = 2\nrobots = 5\n", [], ["bad.toml", "robots", "text"]),
    "hyper not a table": ("episodes = 2\nhyper = 3\n", [], ["bad.toml", "hyper", "table"]),
    "episodes as words": ('episodes = "fifty"\n', [], ["bad.toml", "episodes", "whole number"]),
    "episodes not whole": ("episodes = 2.5\n", [], ["bad.toml", "episodes", "whole number >= 1"]),
    "gamma past 1": ("episodes = 2\n[hyper]\ngamma = 5.0\n", [], ["gamma", "[0, 1)"]),
    "negative decay_T": ("episodes = 2\n[hyper]\ndecay_T = -1\n", [], ["decay_T", "> 0"]),
    "unknown parameter": ("episodes = 2\n[hyper]\nalfa = 0.1\n", [], ["unknown daq parameter", "alfa"]),
    "negative seed": (None, FLAT + ["--seed", "-1"], ["--seed", ">= 0"]),
    "negative max steps": (None, FLAT + ["--max-steps", "-1"], ["--max-steps", ">= 1"]),
    "zero max steps": (None, FLAT + ["--max-steps", "0"], ["--max-steps", ">= 1"]),
    "negative alpha by --set": (None, FLAT + ["--set", "alpha=-3"], ["--set alpha=-3", "(0, 1]"]),
    "gamma whose Q leaves i16": (None, FLAT + ["--set", "gamma=0.99999"], ["gamma", "i16"]),
    "--set without a value": (None, FLAT + ["--set", "alpha"], ["--set", "NAME=VALUE"]),
    "ktl on flat ground": (None, ["--algo", "ktl", "--terrain", "flat", "--episodes", "2",
                                  "--experience", "x"], ["--algo ktl trains on seesaw", "'flat'"]),
    "caq on the seesaw": (None, ["--algo", "caq", "--terrain", "seesaw", "--episodes", "2"],
                          ["--algo caq trains on flat", "--algo ktl"]),
    "unknown family": (None, FLAT + ["--robots", "no_such_family"], ["no_such_family", "bioloid"]),
    "unknown config name": (None, ["--config", "no_such_experiment"], ["no_such_experiment", "flat_caq"]),
}


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_a_bad_input_is_one_line_exit_2_and_the_output_folder_unchanged(tmp_path, case):
    body, flags, fragments = BAD_INPUTS[case]
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("the user's own file")
    before = tree_digest(out)
    args = (["--config", toml(tmp_path, body)] if body is not None else []) + flags
    r = bipedq("train", *args, "--out", out, cwd=tmp_path)
    assert_one_line_error(r, *fragments)
    assert tree_digest(out) == before


def test_a_config_that_is_a_folder_or_binary_is_named(tmp_path):
    r = bipedq("train", "--config", tmp_path, "--out", tmp_path / "a", cwd=tmp_path)
    assert_one_line_error(r, str(tmp_path), "folder")
    binary = tmp_path / "x.toml"
    binary.write_bytes(bytes(range(128, 256)) * 4)
    r = bipedq("train", "--config", binary, "--out", tmp_path / "b", cwd=tmp_path)
    assert_one_line_error(r, "x.toml", "not a valid TOML")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_an_out_that_is_a_file_is_refused_and_kept(tmp_path):
    target = tmp_path / "taken"
    target.write_text("not a folder")
    r = bipedq("train", *FLAT, "--out", target, cwd=tmp_path)
    assert_one_line_error(r, "taken", "is a file")
    assert target.read_text() == "not a folder"
    r = bipedq("train", *FLAT, "--out", target / "run", cwd=tmp_path)
    assert_one_line_error(r, "taken", "file")


def test_debug_keeps_the_traceback(tmp_path):
    r = bipedq("--debug", "train", *FLAT, "--seed", "-1", "--out", tmp_path / "r", cwd=tmp_path)
    assert r.returncode != 0 and "Traceback" in r.stderr and "UserError" in r.stderr


def wait_for(condition, what: str, timeout_s: float = 120.0) -> None:
    """Wait for an event the test depends on (not for time to pass): fail if it never comes."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"gave up waiting for {what}")
        time.sleep(0.05)


def test_two_runs_into_one_folder_one_is_refused_and_the_others_files_are_intact(tmp_path):
    out = tmp_path / "run"
    # A long run (it cannot finish while the test runs), stopped by Ctrl-C once the second is refused.
    first = subprocess.Popen([*BIPEDQ, "train", "--algo", "daq", "--terrain", "flat", "--episodes",
                              "1000000", "--quiet", "--out", str(out)], cwd=tmp_path,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (out / runlock.LOCK_NAME).exists() and (out / "log.csv").exists()
                 or first.poll() is not None, "the first run to hold its folder")
        second = bipedq("train", "--algo", "caq", "--terrain", "flat", "--episodes", "3",
                        "--out", out, cwd=tmp_path)
        assert_one_line_error(second, "in use by", f"pid {first.pid}")
        first.send_signal(signal.SIGINT)     # finish the episode, checkpoint, stop
        _, err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 130, err
    meta, _ = read_checkpoint(out / "checkpoint.npz")
    assert meta["config"]["algo"] == "daq"             # the first run's, not the second's
    log = read_log(out / "log.csv")
    assert list(log["episode"]) == list(range(1, meta["episodes_done"] + 1))
    assert (out / "log.csv").read_text().count("episode,steps") == 1
    assert not (out / "table.bin").exists() and not (out / runlock.LOCK_NAME).exists()
    # and the second is free to go once the first is done: the lock went with its holder
    r = bipedq("train", "--algo", "daq", "--terrain", "flat", "--episodes",
               str(meta["episodes_done"] + 1), "--resume", "--quiet", "--out", out, cwd=tmp_path)
    assert r.returncode == 0, r.stderr


def test_resume_refuses_a_log_that_is_not_the_checkpoints(tmp_path):
    out = tmp_path / "run"
    r = bipedq("train", *FLAT, "--quiet", "--out", out, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    good = (out / "log.csv").read_text()
    resume = ["train", "--algo", "daq", "--terrain", "flat", "--episodes", "3", "--resume", "--out", out]
    for damage, fragment in ((lambda p: p.write_text(good.splitlines()[0] + "\n"), "holds 0 rows"),
                             (lambda p: p.write_text("garbled\n1,2,3\n"), "not a training log"),
                             (lambda p: p.unlink(), "missing")):
        damage(out / "log.csv")
        kept = tree_digest(out)
        assert_one_line_error(bipedq(*resume, cwd=tmp_path), "--resume", "log.csv", fragment)
        assert tree_digest(out) == kept
    (out / "log.csv").write_text(good)
    assert bipedq(*resume, cwd=tmp_path).returncode == 0


def test_a_resume_with_other_settings_names_the_learner_parameter(tmp_path):
    out = tmp_path / "run"
    assert bipedq("train", *FLAT, "--quiet", "--out", out, cwd=tmp_path).returncode == 0
    r = bipedq("train", *FLAT, "--set", "decay_T=3", "--resume", "--out", out, cwd=tmp_path)
    assert_one_line_error(r, "decay_T (run: default, now: 3.0)")


def test_without_a_terminal_train_prints_progress_lines_and_a_clear_summary(tmp_path):
    r = bipedq("train", "--algo", "daq", "--terrain", "flat", "--episodes", "40", "--out",
               tmp_path / "r", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("daq flat: episode ")]
    assert len(lines) == 20 and lines[-1].startswith("daq flat: episode 40/40; last 5: ")
    summary = r.stdout.splitlines()[0]
    assert "last 5: " in summary and " fell; falls in all " in summary
    assert oct(os.stat(tmp_path / "r" / "table.bin").st_mode & 0o777) == oct(
        os.stat(tmp_path / "r" / "log.csv").st_mode & 0o777)
