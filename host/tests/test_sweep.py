"""`bipedq sweep`: a grid run by local processes and by a local Ray instance writes the same runs
(and each is what `bipedq train` writes for its options); a sweep killed mid-way resumes without
repeating a finished run; a bad sweep file is one error naming its key; a failing run does not
stop the others. One Ray instance for the module (ray.init costs seconds)."""
from __future__ import annotations

import io
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bipedq.cli import main
from bipedq.errors import UserError
from bipedq.sweep import executor, grid
from bipedq.sweep.view import PlainView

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
episodes = 1500     # ~6 s a run on a quiet core: long enough to be caught mid-way, twice
"""


def _journal(out: Path) -> list[str]:
    path = out / "sweep.log"
    return [ln.split(" ", 1)[1] for ln in path.read_text().splitlines()] if path.exists() else []


def _checkpoint_episodes(run: Path) -> int:
    """Episodes done in a run's checkpoint (0 without one); checkpoints are replaced atomically."""
    from bipedq.learners.trainer import read_checkpoint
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


def test_a_killed_sweep_resumes_without_repeating_a_finished_run(tmp_path):
    path = _sweep_file(tmp_path, GRID_KILL)
    out = tmp_path / "out"
    names = [r.name for r in grid.load_sweep(path).runs]
    cmd = [sys.executable, "-m", "bipedq.cli", "sweep", str(path), "--out", str(out), "--jobs", "2", "--plain"]

    def start():
        # SIGINT as a terminal delivers it: a test run in the background (nohup, CI) inherits it
        # ignored, and an ignored Ctrl-C is rightly ignored by the sweep too.
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))

    def done_runs() -> list[str]:
        return [ln.split(" ", 1)[1] for ln in _journal(out) if ln.startswith("done ")]

    def training(n: int):
        return [r for r in names if r not in done_runs() and _log_rows(out / r / "log.csv") >= n]

    # 1: SIGKILL the driver once the first run is done and another is mid-way
    p = start()
    _wait_for(lambda: done_runs() and training(3), 60, "a finished run and one training")
    p.send_signal(signal.SIGKILL)
    p.wait()
    finished = {r: (out / r / "log.csv").stat().st_mtime_ns for r in done_runs()}
    assert finished
    sizes = {r: _log_rows(out / r / "log.csv") for r in names}
    time.sleep(1.0)          # its workers died with it: nothing writes into the runs any more
    assert {r: _log_rows(out / r / "log.csv") for r in names} == sizes

    # 2: start again; interrupt it (SIGINT, as Ctrl-C) while a run trains: it checkpoints and
    # stops. "Trains" = a run not done has checkpointed past where the kill left it: its first
    # new checkpoint comes 50 episodes in, with over a thousand still to go (log.csv is written
    # through a buffer, so its rows are no clock).
    checkpoints = {r: _checkpoint_episodes(out / r) for r in names}
    p = start()
    _wait_for(lambda: any(_checkpoint_episodes(out / r) > checkpoints[r] for r in names if r not in done_runs()),
              60, "a run training in the second sweep")
    p.send_signal(signal.SIGINT)
    text = p.communicate(timeout=60)[0]
    assert p.returncode == 130, text
    assert "interrupted" in text

    # 3: start again: it finishes everything
    p = start()
    text = p.communicate(timeout=120)[0]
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
    outcome = executor.run(grid.jobs(grid.load_sweep(path), out), out, executor.RayRunner("auto"),
                           view=_CtrlCOnceCheckpointed(ckpt), journal=out / "sweep.log")
    assert outcome.interrupted == [run.name] and not (out / run.name / "table.bin").exists()
    from bipedq.learners.trainer import read_checkpoint
    at = read_checkpoint(ckpt)[0]["episodes_done"]       # the driver holds the run at a checkpoint
    assert at in (50, 100, 150) and _log_rows(out / run.name / "log.csv") >= at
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
