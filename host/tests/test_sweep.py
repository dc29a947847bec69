"""`bipedq sweep`: a grid run by local processes and by a local Ray instance writes the same runs
(and each is what `bipedq train` writes for its options); a sweep killed mid-way resumes without
repeating a finished run; a bad sweep file is one error naming its key; a failing run does not
stop the others. One Ray instance for the module (ray.init costs seconds)."""
from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bipedq.cli import main
from bipedq.errors import UserError
from bipedq.experiments.sweep import executor, grid
from bipedq.experiments.sweep.view import PlainView

pytest.importorskip("sim2d")
ROOT = Path(__file__).resolve().parents[2]

# 2 x 2 (algorithm x seed) short runs on flat, and a KTL run per seed over that seed's CAQ table
# (a dependent run: its experience's table.bin travels to the Ray worker and back).
GRID_2X2 = """
[run]
episodes = 6
max_steps = 15
eval_every = 3
generation = 7

[[grid]]
algo = ["caq", "daq"]
terrain = ["flat"]
seeds = [0, 1]
set = { decay_T = 2.0 }

[[grid]]
algo = ["ktl"]
terrain = ["seesaw"]
seeds = [0, 1]
episodes = 3
experiences = ["flat_caq"]
"""
RUN_FILES = ("log.csv", "eval.csv", "table.bin")


@pytest.fixture(scope="module")
def ray_instance():
    import ray
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def _sweep_file(tmp_path: Path, text: str, name: str = "grid.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _run(path: Path, out: Path, runner) -> tuple[executor.Outcome, str]:
    shown = io.StringIO()
    outcome = executor.run(grid.jobs(grid.load_sweep(path), out), out, runner,
                           view=PlainView(shown), journal=out / "sweep.log")
    return outcome, shown.getvalue()


def test_a_grid_run_locally_and_on_ray_writes_identical_runs(tmp_path, ray_instance, monkeypatch):
    path = _sweep_file(tmp_path, GRID_2X2)
    names = [r.name for r in grid.load_sweep(path).runs]
    assert names == ["flat_caq-seed0", "flat_caq-seed1", "flat_daq-seed0", "flat_daq-seed1",
                     "seesaw_ktl-seed0", "seesaw_ktl-seed1"]
    local, shown = _run(path, tmp_path / "local", executor.LocalRunner(2))
    assert local.ok and sorted(local.results) == sorted(names), shown
    on_ray, shown = _run(path, tmp_path / "ray", executor.RayRunner("auto"))
    assert on_ray.ok and sorted(on_ray.results) == sorted(names), shown
    for name in names:
        for f in RUN_FILES:
            a, b = (tmp_path / "local" / name / f).read_bytes(), (tmp_path / "ray" / name / f).read_bytes()
            assert a == b, f"{name}/{f} differs between local processes and Ray"
    # the same runs by hand, with the commands the sweep wrote for them, are the same runs again
    grid.write_commands(grid.load_sweep(path), tmp_path / "ray")
    commands = (tmp_path / "ray" / "commands.sh").read_text().splitlines()
    hand = tmp_path / "hand"
    hand.mkdir()
    monkeypatch.chdir(hand)
    for name in ("flat_caq-seed1", "seesaw_ktl-seed1"):     # a KTL run over the other's table
        command = next(ln for ln in commands if ln.endswith(f"--out {name}"))
        assert main(command.split()[1:] + ["--quiet"]) == 0
        for f in RUN_FILES:
            assert (hand / name / f).read_bytes() == (tmp_path / "local" / name / f).read_bytes(), f"{name}/{f}"


# ---- killed and resumed -------------------------------------------------------------------------

# One short run that finishes first, three longer ones still training when the driver is killed.
GRID_KILL = """
[run]
max_steps = 12
eval_every = 50

[[grid]]
name = "short"
algo = ["daq"]
terrain = ["flat"]
seeds = [0]
episodes = 5

[[grid]]
algo = ["daq"]
terrain = ["flat"]
seeds = [1, 2, 3]
episodes = 1500     # ~6 s a run on a quiet core; the test stops its workers mid-way, twice
"""


def _journal(out: Path) -> list[str]:
    path = out / "sweep.log"
    return [ln.split(" ", 1)[1] for ln in path.read_text().splitlines()] if path.exists() else []


def _checkpoint_episodes(run: Path) -> int:
    """Episodes done in a run's checkpoint (0 without one); checkpoints are replaced atomically."""
    from bipedq.training import read_checkpoint
    ckpt = run / "checkpoint.npz"
    return int(read_checkpoint(ckpt)[0]["episodes_done"]) if ckpt.exists() else 0


def _wait_for(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _log_rows(path: Path) -> int:
    return max(0, path.read_text().count("\n") - 1) if path.exists() else 0


# The killed-sweep test catches the driver's workers at known points by stopping them (SIGSTOP):
# what they wrote is read while it cannot change, never raced against how fast they train.

def _proc_stat(pid: int, task: int | None = None) -> list[str]:
    """/proc/PID/stat's fields after "(comm)": [state, ppid, ...]; [] once the process is gone."""
    path = Path("/proc", str(pid), *(("task", str(task)) if task else ()), "stat")
    try:
        return path.read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return []


def _pool_workers(driver: int) -> list[int]:
    """The sweep driver's process-pool workers (multiprocessing's spawned children)."""
    pids = []
    for d in Path("/proc").iterdir():
        with contextlib.suppress(OSError, ValueError, IndexError):
            if d.name.isdigit() and int(_proc_stat(int(d.name))[1]) == driver \
                    and b"--multiprocessing-fork" in (d / "cmdline").read_bytes():
                pids.append(int(d.name))
    return pids


def _gone(pid: int) -> bool:
    return (_proc_stat(pid) or ["X"])[0] in "XZ"


def _freeze(pids: list[int]) -> None:
    """SIGSTOP, and wait until every thread of each stands still."""
    for pid in pids:
        os.kill(pid, signal.SIGSTOP)

    def still(pid: int) -> bool:
        with contextlib.suppress(OSError):
            return all((_proc_stat(pid, int(t.name)) or ["X"])[0] in "TXZ"
                       for t in Path("/proc", str(pid), "task").iterdir())
        return True
    _wait_for(lambda: all(still(pid) for pid in pids), 60, "the workers to stop")


def _thaw(pids: list[int]) -> None:
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGCONT)


def _trains(pid: int) -> str | None:
    """The run a worker is training: the one whose log.csv it holds open for appending (bipedq
    train's episode loop, inside which its Ctrl-C handler is installed)."""
    fds = Path("/proc", str(pid), "fd")
    with contextlib.suppress(OSError):
        for fd in fds.iterdir():
            with contextlib.suppress(OSError, ValueError):
                target = os.readlink(fd)
                flags = (fds.parent / "fdinfo" / fd.name).read_text().split("flags:", 1)[1].split()[0]
                if target.endswith("/log.csv") and int(flags, 8) & os.O_APPEND:
                    return Path(target).parent.name
    return None


def _sigint_pending(pid: int) -> bool:
    with contextlib.suppress(OSError):
        masks = [ln.split()[1] for ln in Path("/proc", str(pid), "status").read_text().splitlines()
                 if ln.startswith(("SigPnd:", "ShdPnd:"))]
        return any(int(m, 16) & (1 << (signal.SIGINT - 1)) for m in masks)
    return False


def _catch(p: subprocess.Popen, ready, what: str) -> tuple[list[int], dict[int, str | None]]:
    """Stop the driver's workers at a moment `ready({worker: run it trains})` holds: it is asked
    again once they stand still, and if it no longer holds they go on and the search too. Returns
    the stopped workers and what each trains."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert p.poll() is None, f"the sweep ended before {what}: {p.communicate()[0]}"
        workers = _pool_workers(p.pid)
        if workers and ready({w: _trains(w) for w in workers}):
            _freeze(workers)
            trains = {w: _trains(w) for w in workers}
            if ready(trains):
                return workers, trains
            _thaw(workers)
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.skipif(not Path("/proc/self/fdinfo").is_dir(), reason="reads its workers' state in /proc (Linux)")
def test_a_killed_sweep_resumes_without_repeating_a_finished_run(tmp_path):
    path = _sweep_file(tmp_path, GRID_KILL)
    out = tmp_path / "out"
    sweep = grid.load_sweep(path)
    names = [r.name for r in sweep.runs]
    cmd = [sys.executable, "-m", "bipedq.cli", "sweep", str(path), "--out", str(out), "--jobs", "2", "--plain"]
    drivers: list[subprocess.Popen] = []
    stopped: list[int] = []          # workers the test stopped: none is left behind if it fails

    def start():
        # SIGINT as a terminal delivers it: a test run in the background (nohup, CI) inherits it
        # ignored, and an ignored Ctrl-C is rightly ignored by the sweep too.
        drivers.append(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)))
        return drivers[-1]

    def done_runs() -> list[str]:
        return [ln.split(" ", 1)[1] for ln in _journal(out) if ln.startswith("done ")]

    def mid_way(r: str, rows: int) -> bool:
        """Not done, at least `rows` episodes in, and two or more still to go (a Ctrl-C now stops
        it after the episode it is in, before its last)."""
        n = _log_rows(out / r / "log.csv")
        return r not in done_runs() and rows <= n <= sweep.run(r).episodes - 2

    try:
        # 1: SIGKILL the driver with the first run done and another mid-way: its workers stopped
        # there, so the kill finds exactly that, however fast they train
        p = start()
        workers, _ = _catch(p, lambda trains: done_runs() and any(r and mid_way(r, 3) for r in trains.values()),
                            "a finished run and one training")
        stopped += workers
        sizes = {r: _log_rows(out / r / "log.csv") for r in names}
        p.send_signal(signal.SIGKILL)
        p.wait()
        _wait_for(lambda: all(_gone(w) for w in workers), 60, "its workers to die with it")
        assert {r: _log_rows(out / r / "log.csv") for r in names} == sizes    # nothing writes any more
        finished = {r: (out / r / "log.csv").stat().st_mtime_ns for r in done_runs()}
        assert finished

        # 2: start again; interrupt it (SIGINT, as Ctrl-C) while a run trains: it checkpoints and
        # stops. Its workers are stopped where a run not done has checkpointed past where the kill
        # left it (its first new checkpoint comes 50 episodes in) with episodes still to go, and
        # the driver knows which run each trains (it journaled their start: it holds their pids);
        # they go on once the driver's Ctrl-C is pending in each.
        checkpoints = {r: _checkpoint_episodes(out / r) for r in names}
        seen = len(_journal(out))

        def interruptible(trains) -> bool:
            started = {ln.split()[1] for ln in _journal(out)[seen:] if ln.startswith("start ")}
            running = [r for r in trains.values() if r]
            return bool(running) and set(running) <= started and any(
                _checkpoint_episodes(out / r) > checkpoints[r] and mid_way(r, 0) for r in running)

        p = start()
        workers, trains = _catch(p, interruptible, "a run training in the second sweep")
        stopped += workers
        p.send_signal(signal.SIGINT)
        _wait_for(lambda: all(_sigint_pending(w) for w, r in trains.items() if r), 60,
                  "the driver to pass Ctrl-C on to its workers")
        _thaw(workers)
        text = p.communicate(timeout=60)[0]
        assert p.returncode == 130, text
        assert "interrupted" in text

        # 3: start again: it finishes everything
        p = start()
        text = p.communicate(timeout=300)[0]
        assert p.returncode == 0, text
        journal = _journal(out)
        for r in names:
            starts = [ln for ln in journal if ln.startswith(f"start {r} ")]
            assert (out / r / "table.bin").exists()
            rows = (out / r / "log.csv").read_text().splitlines()[1:]
            assert [int(row.split(",")[0]) for row in rows] == list(range(1, len(rows) + 1))
            assert len(rows) == grid.load_sweep(path).run(r).episodes
            if r in finished:            # done before the kill: never started again, never rewritten
                assert len(starts) == 1, journal
                assert (out / r / "log.csv").stat().st_mtime_ns == finished[r]
        # the interrupted run went on from its checkpoint, not from the start
        assert any(ln.startswith("start ") and not ln.endswith(" at episode 0") for ln in journal), journal
        assert f"all {len(names)} runs complete" in text
    finally:
        for d in drivers:
            if d.poll() is None:
                d.kill()
                d.communicate()
        for w in stopped:            # dies with its driver; this only if that ever failed
            with contextlib.suppress(OSError):
                if (_proc_stat(w) or ["X"])[0] == "T" and b"--multiprocessing-fork" in Path(
                        "/proc", str(w), "cmdline").read_bytes():
                    os.kill(w, signal.SIGKILL)


# ---- bad sweep files ----------------------------------------------------------------------------

GOOD_GRID = """
[[grid]]
algo = ["caq"]
terrain = ["flat"]
seeds = [0]
"""


@pytest.mark.parametrize("text, key, words", [
    ("[run]\nepisodes = 5\n" + GOOD_GRID.replace('"caq"', '"dqn"'), "algo", "unknown algorithm 'dqn'"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID.replace("[0]", "[]"), "seeds", "empty"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID.replace('terrain = ["flat"]', "terrain = []"), "terrain", "empty"),
    ("[run]\nepisodes = 5\n[[grid]]\nalgo = [\"ktl\"]\nterrain = [\"seesaw\"]\nseeds = [0]\n",
     "experiences", "needs the experience runs"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID + "sedes = [1]\n", "sedes", "unknown key"),
    ("[run]\nepisodes = 5\nepsiodes = 3\n" + GOOD_GRID, "epsiodes", "unknown key"),
    ("[run]\nepisodes = \"many\"\n" + GOOD_GRID, "episodes", "expected an integer"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID.replace("[0]", '"three"'), "seeds", "expected an array of integers"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID + "set = { alpah = 0.5 }\n", "alpah", "unknown caq parameter"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID + 'sim = ["sim4d"]\n', "sim", "unknown simulator"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID.replace('"flat"', '"seesaw"'), "terrain", "does not train on"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID + 'robots = ["nosuchfamily"]\n', "robots", "nosuchfamily"),
    (GOOD_GRID, "episodes", "missing"),
    ("[run]\nepisodes = 5\n" + GOOD_GRID + "[[grid]]\nalgo = [\"ktl\"]\nterrain = [\"seesaw\"]\nseeds = [0]\n"
     "experiences = [\"uphill_caq\"]\n", "experiences", "no run 'uphill_caq'"),
])
def test_a_bad_sweep_file_is_one_error_naming_the_key(tmp_path, capsys, text, key, words):
    path = _sweep_file(tmp_path, text)
    with pytest.raises(UserError) as e:
        grid.load_sweep(path)
    assert key in str(e.value) and words in str(e.value), str(e.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0], err
    assert not (tmp_path / "out").exists()


def test_sim3d_is_accepted_exactly_when_bipedq_train_takes_it(tmp_path):
    path = _sweep_file(tmp_path, "[run]\nepisodes = 5\n" + GOOD_GRID + 'sim = ["sim2d", "sim3d"]\n')
    if "sim3d" in grid.simulators_of_train():
        runs = grid.load_sweep(path).runs
        assert [r.name for r in runs] == ["flat_caq-seed0", "flat_caq-sim3d-seed0"]
        assert "--sim sim3d" in runs[1].command()
    else:
        with pytest.raises(UserError, match="sim3d is not available yet"):
            grid.load_sweep(path)


# ---- one run's failure --------------------------------------------------------------------------

@pytest.mark.parametrize("where", ["local", "ray"])
def test_a_failing_run_does_not_stop_the_others(tmp_path, where, request):
    path = _sweep_file(tmp_path, GRID_2X2)
    out = tmp_path / "out"
    (out / "flat_caq-seed0").mkdir(parents=True)     # a table.bin there but no run: train refuses
    (out / "flat_caq-seed0" / "table.bin").write_bytes(b"not a run")
    if where == "ray":
        request.getfixturevalue("ray_instance")
    runner = executor.LocalRunner(2) if where == "local" else executor.RayRunner("auto")
    outcome, shown = _run(path, out, runner)
    assert set(outcome.failed) == {"flat_caq-seed0", "seesaw_ktl-seed0"}, shown
    assert "already holds a run" in outcome.failed["flat_caq-seed0"]
    assert outcome.failed["seesaw_ktl-seed0"] == "needs flat_caq-seed0, which failed"
    assert sorted(outcome.results) == ["flat_caq-seed1", "flat_daq-seed0", "flat_daq-seed1", "seesaw_ktl-seed1"]
    for r in outcome.results:
        assert (out / r / "table.bin").exists()
    assert outcome.exit_code() == 1
    assert "FAILED flat_caq-seed0: " in shown and "already holds a run" in shown
    assert "failed flat_caq-seed0" in (out / "sweep.log").read_text()


def test_one_local_worker_runs_job_after_job_in_a_relative_folder(tmp_path, monkeypatch):
    # Each job runs in the sweep's folder; the next one, in the same worker, must find it again.
    monkeypatch.chdir(tmp_path)
    outcome, shown = _run(_sweep_file(tmp_path, GRID_2X2), Path("out"), executor.LocalRunner(1))
    assert not outcome.failed and len(outcome.results) == 6, shown


def test_the_example_sweeps_expand(tmp_path):
    for path in sorted((ROOT / "configs" / "sweeps").glob("*.toml")):
        runs = grid.load_sweep(path).runs
        assert runs, path
        assert len({r.name for r in runs}) == len(runs)
    full = grid.load_sweep(ROOT / "configs" / "sweeps" / "replication.toml")
    assert len(full.runs) == 24
    assert full.run("seesaw_ktl-seed2").deps == ("flat_caq-seed2", "uphill_caq-seed2", "downhill_caq-seed2")
    # the grid docs/sweeps.md shows is a valid sweep (every axis, a KTL grid over three others)
    doc = (ROOT / "docs" / "sweeps.md").read_text()
    shown = doc.split("```toml\n", 1)[1].split("```", 1)[0]
    runs = grid.load_sweep(_sweep_file(tmp_path, shown)).runs
    assert len(runs) == 3 * 2 * 2 * 5
    assert grid.Sweep(Path(), "", runs).run("seesaw_ktl-bioloid-sim3d-seed2").deps == (
        "flat_caq-bioloid-sim3d-seed2", "uphill_caq-bioloid-sim3d-seed2", "downhill_caq-bioloid-sim3d-seed2")


# ---- resuming from what came back from Ray; a folder trained otherwise ---------------------------

GRID_LONG = """
[run]
episodes = 200
max_steps = 8
eval_every = 10
generation = 3

[[grid]]
algo = ["daq"]
terrain = ["flat"]
seeds = [0]
"""


def _train_held_at_its_first_checkpoint(run, progress):
    """jobs.train_job, except that once its first checkpoint (episode 50) is written it trains no
    further: it waits there, its watcher sending that checkpoint back, until the driver stops it
    (ray.cancel ends the worker, and the wait). So the driver's Ctrl-C comes after a checkpoint
    came back and before the run could end, however fast the machine. (The wait is bounded only
    so that a driver that never stops it fails the test instead of hanging it.)"""
    from unittest import mock
    from bipedq.experiments.sweep.jobs import train_job
    from bipedq.training import train
    loop = sys.modules[train.__module__]          # where the episode loop looks save_checkpoint up
    save = loop.save_checkpoint

    def save_then_hold(*args, **kwargs):
        save(*args, **kwargs)
        threading.Event().wait(300)
        raise RuntimeError("held at its first checkpoint, and the driver never stopped the run")

    with mock.patch.object(loop, "save_checkpoint", save_then_hold):
        return train_job(run, progress)


class _CtrlCOnceCheckpointed(PlainView):
    """Ctrl-C on the driver as soon as the first checkpoint (episode 50) came back from Ray."""

    def __init__(self, checkpoint: Path):
        super().__init__(io.StringIO())
        self.checkpoint = checkpoint

    def update(self, st) -> None:
        if self.checkpoint.exists():
            raise KeyboardInterrupt


def test_a_ray_run_stopped_mid_way_resumes_from_the_checkpoint_it_sent_back(tmp_path, ray_instance, monkeypatch):
    path = _sweep_file(tmp_path, GRID_LONG)
    out = tmp_path / "out"
    run = grid.load_sweep(path).runs[0]
    ckpt = out / run.name / "checkpoint.npz"
    jobs = grid.jobs(grid.load_sweep(path), out)
    jobs[0].fn = _train_held_at_its_first_checkpoint
    this_file = sys.modules[__name__]
    ray_instance.cloudpickle.register_pickle_by_value(this_file)   # a Ray worker cannot import it
    try:
        outcome = executor.run(jobs, out, executor.RayRunner("auto"), view=_CtrlCOnceCheckpointed(ckpt),
                               journal=out / "sweep.log")
    finally:
        ray_instance.cloudpickle.unregister_pickle_by_value(this_file)
    assert outcome.interrupted == [run.name] and not (out / run.name / "table.bin").exists()
    from bipedq.training import read_checkpoint
    at = read_checkpoint(ckpt)[0]["episodes_done"]       # the driver holds the run at a checkpoint
    assert at == 50 and _log_rows(out / run.name / "log.csv") >= at
    resumed, shown = _run(path, out, executor.LocalRunner(1))
    assert resumed.ok, shown
    assert f"start {run.name} (resuming at episode {at})" in shown
    # an uninterrupted bipedq train of the same options writes the same files
    monkeypatch.chdir(tmp_path)
    assert main(run.command().split()[1:] + ["--quiet"]) == 0
    for f in RUN_FILES:
        assert (tmp_path / run.name / f).read_bytes() == (out / run.name / f).read_bytes(), f


def test_a_run_folder_trained_with_other_settings_is_that_runs_failure(tmp_path):
    path = _sweep_file(tmp_path, GRID_LONG.replace("episodes = 200", "episodes = 2"))
    out = tmp_path / "out"
    outcome, _ = _run(path, out, executor.LocalRunner(1))
    assert outcome.ok
    before = (out / "flat_daq-seed0" / "log.csv").read_bytes()
    path.write_text(path.read_text().replace("max_steps = 8", "max_steps = 9"))
    job = grid.jobs(grid.load_sweep(path), out)[0]
    assert not job.complete and "different max_steps" in job.problem
    outcome, shown = _run(path, out, executor.LocalRunner(1))
    assert "different max_steps" in outcome.failed["flat_daq-seed0"]
    assert (out / "flat_daq-seed0" / "log.csv").read_bytes() == before       # never overwritten


def test_ray_missing_or_unreachable_is_a_clear_error(monkeypatch):
    with pytest.raises(UserError, match="no Ray cluster answers there"):
        executor.check_reachable("127.0.0.1:1")
    with pytest.raises(UserError, match="expected auto, HOST:PORT"):
        executor.check_reachable("nowhere")
    monkeypatch.setitem(sys.modules, "ray", None)        # as if the extra were not installed
    with pytest.raises(UserError, match=r'pip install -e "\.\[cluster\]"'):
        executor.RayRunner("auto")
