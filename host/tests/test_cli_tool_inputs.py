"""The other commands as a user meets them (issue 34), through the CLI as a subprocess: each bad
input below is one line naming the problem, exit status 2, no traceback, and the working folder
(every output folder in it) byte for byte as it was. Each is refused before anything starts (no
training, no firmware booted, no port opened), so each case takes a fraction of a second; with
its check removed, a case fails (another message, another status, or a 60 s timeout)."""
from __future__ import annotations

import os
import socket
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from folder_digest import tree_digest

BIPEDQ = [sys.executable, "-m", "bipedq.cli"]
CAUSES = ("permission denied", "operation not permitted", "read-only")

SWEEP = """
[run]
episodes = 2
max_steps = 5

[[grid]]
algo = ["caq"]
terrain = ["flat"]
seeds = [0]
"""
RUN = "flat_caq-seed0"          # the one run SWEEP makes


def closed_port() -> str:
    """A socket:// URL nothing listens on: opening it is refused at once."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"socket://127.0.0.1:{port}"


def unwritable(tmp: Path, name: str) -> Path:
    """A path this process cannot create. Not root: in a folder made read-only. Root writes
    whatever a folder's mode says (and cannot drop to another user here: the interpreter may
    sit under /root, closed to others), so as root: under /sys, where the kernel refuses a new
    file or folder to root too (EACCES / EPERM; EROFS where /sys is mounted read-only)."""
    if os.geteuid() != 0:
        ro = tmp / "read-only"
        ro.mkdir()
        ro.chmod(0o555)
        return ro / name
    path = Path("/sys") / f"bipedq-test-{name}"
    if not Path("/sys").is_dir() or path.exists():
        pytest.skip("no /sys to stand for a folder root cannot write")
    return path


def table(tmp: Path) -> Path:
    from bipedq.tablefile import random_table_bytes
    path = tmp / "table.bin"
    path.write_bytes(random_table_bytes(generation=5, seed=1))
    return path


def sweep_file(tmp: Path) -> Path:
    path = tmp / "grid.toml"
    path.write_text(SWEEP)
    return path


def a_file(tmp: Path, name: str = "taken") -> Path:
    tmp.mkdir(parents=True, exist_ok=True)
    path = tmp / name
    path.write_text("the user's own file, not a folder")
    return path


def checkpoint_only(folder: Path, episodes: int = 300, done: int = 40) -> Path:
    """A run folder as an interrupted `bipedq train` leaves it: checkpoint.npz, no table.bin
    (written here, without training: the learner as made, at episode `done`)."""
    from bipedq.training import RunConfig, make_learner, save_checkpoint
    from bipedq_core.task import decay_T_for
    # what `bipedq demo --episodes EPISODES` trains: CAQ on flat, decay_T for that many
    cfg = RunConfig(algo="caq", terrain="flat", episodes=episodes, seed=0,
                    hyper={"decay_T": decay_T_for(episodes)})
    folder.mkdir(parents=True)
    save_checkpoint(folder / "checkpoint.npz", cfg, make_learner(cfg), done)
    return folder


def cm530_image(path: Path) -> Path:
    """A plausible CM-530 application (stack in RAM, reset vector in the image)."""
    path.write_bytes(struct.pack("<II", 0x2001_0000, 0x0800_3000 + 0x101) + bytes(1000))
    return path


# Each case: tmp -> dict(argv=..., says=[fragments of the one line], and optionally
# prefix= (the line's start, default "bipedq CMD: error: "), quiet_stdout=[what stdout must not
# say: the command asked nothing of the user], gone=[paths that must not exist after]).
def _unwritable_case(make, name: str = "out"):
    """A case whose output (folder or file) is `unwritable`: its path and the cause are named."""
    def case(tmp):
        path = unwritable(tmp, name)
        return dict(argv=make(tmp, path), says=[str(path)], cause=True, gone=[path])
    return case


CASES = {
    # --out that is a file, for sweep and demo (each holds the output folder's lock)
    "sweep --out a file": lambda tmp: dict(
        argv=["sweep", sweep_file(tmp), "--out", a_file(tmp)], says=["taken", "is a file"]),
    "demo --out a file": lambda tmp: dict(
        argv=["demo", "--out", a_file(tmp)], says=["taken", "is a file"]),
    "sweep --out under a file": lambda tmp: dict(
        argv=["sweep", sweep_file(tmp), "--out", a_file(tmp) / "runs"], says=["taken", "file"]),
    # a folder the user cannot write: the path and the cause, before anything starts
    "sweep --out unwritable": _unwritable_case(lambda tmp, p: ["sweep", sweep_file(tmp), "--out", p]),
    "demo --out unwritable": _unwritable_case(lambda tmp, p: ["demo", "--out", p]),
    "monitor --record unwritable": _unwritable_case(   # said before connecting (else: the port's error)
        lambda tmp, p: ["monitor", "--port", closed_port(), "--record", p], name="telemetry.csv"),
    "monitor --record a folder": lambda tmp: dict(
        argv=["monitor", "--port", closed_port(), "--record", tmp], says=[str(tmp), "folder"]),
    # seeds >= 0, counts >= 1, times > 0
    "hil --seed -1": lambda tmp: dict(argv=["hil", table(tmp), "--seed", "-1"], says=["--seed", ">= 0", "-1"]),
    "hil --steps 0": lambda tmp: dict(argv=["hil", table(tmp), "--steps", "0"], says=["--steps", ">= 1"]),
    "hil --period-ms 0": lambda tmp: dict(argv=["hil", table(tmp), "--period-ms", "0"],
                                          says=["--period-ms", ">= 1"]),
    "hil --robot-index -1": lambda tmp: dict(argv=["hil", table(tmp), "--robot-index", "-1"],
                                             says=["--robot-index", ">= 0"]),
    "evaluate --robot-seed -1": lambda tmp: dict(
        argv=["evaluate", table(tmp), "--terrain", "flat", "--robot-seed", "-1"], says=["--robot-seed", ">= 0"]),
    "evaluate --episodes 0": lambda tmp: dict(
        argv=["evaluate", table(tmp), "--terrain", "flat", "--episodes", "0"], says=["--episodes", ">= 1"]),
    "evaluate --count 0": lambda tmp: dict(
        argv=["evaluate", table(tmp), "--terrain", "flat", "--count", "0"], says=["--count", ">= 1"]),
    "evaluate --max-steps 0": lambda tmp: dict(
        argv=["evaluate", table(tmp), "--terrain", "flat", "--max-steps", "0"], says=["--max-steps", ">= 1"]),
    "demo --seed -1": lambda tmp: dict(argv=["demo", "--out", tmp / "d", "--seed", "-1"], says=["--seed", ">= 0"]),
    "demo --episodes 0": lambda tmp: dict(argv=["demo", "--out", tmp / "d", "--episodes", "0"],
                                          says=["--episodes", ">= 1"]),
    "demo --steps 0": lambda tmp: dict(argv=["demo", "--out", tmp / "d", "--steps", "0"], says=["--steps", ">= 1"]),
    "upload --timeout -1": lambda tmp: dict(
        argv=["upload", "--port", closed_port(), table(tmp), "--timeout", "-1"], says=["--timeout", "> 0", "-1"]),
    "upload --timeout nan": lambda tmp: dict(
        argv=["upload", "--port", closed_port(), table(tmp), "--timeout", "nan"], says=["--timeout", "> 0"]),
    "upload --retries -1": lambda tmp: dict(
        argv=["upload", "--port", closed_port(), table(tmp), "--retries", "-1"], says=["--retries", ">= 0"]),
    "upload --window 0": lambda tmp: dict(
        argv=["upload", "--port", closed_port(), table(tmp), "--window", "0"], says=["--window", ">= 1"]),
    "status --baud 0": lambda tmp: dict(argv=["status", "--port", closed_port(), "--baud", "0"],
                                        says=["--baud", ">= 1"]),
    "monitor --silence 0": lambda tmp: dict(argv=["monitor", "--port", closed_port(), "--silence", "0"],
                                            says=["--silence", "> 0"]),
    "monitor --frames 0": lambda tmp: dict(argv=["monitor", "--port", closed_port(), "--frames", "0"],
                                           says=["--frames", ">= 1"]),
    "flash --wait 0": lambda tmp: dict(argv=["flash", "--port", closed_port(), cm530_image(tmp / "fw.bin"),
                                             "--wait", "0"], says=["--wait", "> 0"], quiet_stdout=["reset"]),
    "sweep --jobs 0": lambda tmp: dict(argv=["sweep", sweep_file(tmp), "--out", tmp / "o", "--jobs", "0"],
                                       says=["--jobs", ">= 1"]),
    # a sweep whose run folder is a file: refused before the sweep starts (no thread's traceback)
    "sweep with a run folder that is a file": lambda tmp: dict(
        argv=["sweep", sweep_file(tmp), "--out", a_file(tmp / "o", RUN).parent],
        says=[RUN, "is a file", "another --out"]),
    # evaluate: a folder that is not there; a run that has not finished
    "evaluate a missing folder": lambda tmp: dict(argv=["evaluate", tmp / "nosuch"],
                                                  says=["nosuch", "no such run folder"]),
    "evaluate an interrupted run": lambda tmp: dict(
        argv=["evaluate", checkpoint_only(tmp / "run"), "--terrain", "flat"],
        says=["no table.bin", f"bipedq train --resume --out {tmp / 'run'}"]),
    "evaluate an interrupted run, terrain from it": lambda tmp: dict(
        argv=["evaluate", checkpoint_only(tmp / "run")],
        says=[f"bipedq train --resume --out {tmp / 'run'}"]),
    # flash: the file and the port are checked before the user is asked to press reset
    "flash a missing file": lambda tmp: dict(argv=["flash", "--port", closed_port(), tmp / "nosuch.bin"],
                                             says=["nosuch.bin", "no such file"], quiet_stdout=["reset"]),
    "flash a folder": lambda tmp: dict(argv=["flash", "--port", closed_port(), tmp],
                                       says=[str(tmp), "folder"], quiet_stdout=["reset"]),
    "flash a file that is no CM-530 image": lambda tmp: dict(
        argv=["flash", "--port", closed_port(), a_file(tmp, "junk.bin")], says=["junk.bin", "CM-530"],
        quiet_stdout=["reset"]),
    "flash to a port that is not there": lambda tmp: dict(
        argv=["flash", "--port", "/dev/bipedq-no-such-port", cm530_image(tmp / "fw.bin")],
        says=["cannot open", "/dev/bipedq-no-such-port"], quiet_stdout=["reset"]),
    # demo rerun into the same --out with other --episodes: bipedq train's --resume refusal is
    # the one line (demo adds none), and the run it would not resume is kept
    "demo rerun with other --episodes": lambda tmp: dict(
        argv=["demo", "--out", checkpoint_only(tmp / "out" / "train").parent, "--episodes", "100"],
        says=["--resume", "different", "decay_T"], prefix="bipedq train: error: "),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_bad_input_is_one_line_exit_2_and_nothing_changed(tmp_path, name):
    case = CASES[name](tmp_path)
    argv = [str(a) for a in case["argv"]]
    before = tree_digest(tmp_path)
    r = subprocess.run([*BIPEDQ, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, (r.returncode, r.stdout[-2000:], r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and r.stderr.count("\n") == 1, r.stderr
    line = lines[0]
    assert line.startswith(case.get("prefix", f"bipedq {argv[0]}: error: ")), line
    for fragment in case["says"]:
        assert fragment in line, (fragment, line)
    if case.get("cause"):
        assert any(c in line for c in CAUSES), line
    for said in case.get("quiet_stdout", []):
        assert said not in r.stdout, r.stdout
    assert tree_digest(tmp_path) == before
    for path in case.get("gone", []):
        assert not path.exists()
