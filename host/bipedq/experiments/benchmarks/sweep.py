"""Sweep executor: a small grid on 2 local processes against a local Ray instance (ray.init(num_cpus=2)), and Ray's overhead per run in seconds and as a share of a 2500-episode run (target <= 5%)."""
from __future__ import annotations

import io
import tempfile
import time
from pathlib import Path

TARGET_SHARE = 0.05
RUNS = 4
SLOTS = 2
FULL_EPISODES = 2500
NOOP_JOBS = 8
NOOP_FILE_BYTES = 300_000        # about a run folder: checkpoint.npz, log.csv, eval.csv, table.bin

GRID = """
[run]
episodes = {episodes}
eval_every = 25
generation = 1

[[grid]]
algo = ["caq"]
terrain = ["flat"]
seeds = [0, 1, 2, 3]
set = {{ decay_T = 300.0 }}
"""


SNAPSHOTS = FULL_EPISODES // 50     # a 2500-episode run checkpoints every 50 episodes
SNAPSHOT_BYTES = 200_000            # checkpoint.npz (learner + best arrays) and the logs


def _noop(arg, progress) -> int:
    """A job that trains nothing: it sends the progress and snapshots a 2500-episode run sends
    (one per checkpoint, when the runner wants files) and rewrites its folder's file. What it
    costs is the executor's cost per run alone."""
    path = Path(arg) / "data.bin"
    snapshot = {f"{arg}/checkpoint.npz": bytes(SNAPSHOT_BYTES)}
    for k in range(1, SNAPSHOTS + 1):
        progress(50 * k, snapshot if progress.files_wanted else None)
    path.write_bytes(path.read_bytes()[::-1])
    return 0


def _noop_jobs(root: Path):
    from bipedq.experiments.sweep.executor import Job
    jobs = []
    for i in range(NOOP_JOBS):
        (root / f"job{i}").mkdir(parents=True, exist_ok=True)
        (root / f"job{i}" / "data.bin").write_bytes(bytes(range(256)) * (NOOP_FILE_BYTES // 256))
        jobs.append(Job(f"job{i}", _noop, f"job{i}", writes=f"job{i}"))
    return jobs


def _grid(tmp: Path, out: Path, runner, episodes: int) -> float:
    from bipedq.experiments.sweep import executor, grid
    from bipedq.experiments.sweep.view import PlainView
    path = tmp / "grid.toml"
    path.write_text(GRID.format(episodes=episodes))
    t0 = time.perf_counter()
    outcome = executor.run(grid.jobs(grid.load_sweep(path), out), out, runner, view=PlainView(io.StringIO()))
    wall = time.perf_counter() - t0
    if not outcome.ok:
        raise RuntimeError(f"the bench grid failed: {outcome.failed}")
    return wall


def _noop_per_run_s(tmp: Path, name: str, runner) -> float:
    """Wall seconds per no-op job and slot: NOOP_JOBS jobs over SLOTS slots."""
    from bipedq.experiments.sweep import executor
    from bipedq.experiments.sweep.view import PlainView
    t0 = time.perf_counter()
    outcome = executor.run(_noop_jobs(tmp / name), tmp / name, runner, view=PlainView(io.StringIO()))
    if not outcome.ok:
        raise RuntimeError(f"the no-op jobs failed: {outcome.failed}")
    return (time.perf_counter() - t0) / NOOP_JOBS * SLOTS


def run(args) -> int:
    try:
        import ray
    except ImportError:
        from bipedq.experiments.sweep.executor import INSTALL_RAY
        print(f"  Ray is not installed ({INSTALL_RAY}): skipped")
        return 0
    from bipedq.training import read_checkpoint
    from bipedq.experiments.sweep import executor
    episodes, repeats = (40, 1) if args.quick else (150, 2)
    local, on_ray, noop_local, noop_ray, init_s = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        for k in range(repeats):          # interleaved, best of each: this machine is shared
            local.append(_grid(tmp, tmp / f"local{k}", executor.LocalRunner(SLOTS), episodes))
            noop_local.append(_noop_per_run_s(tmp, f"noop-local{k}", executor.LocalRunner(SLOTS)))
            t0 = time.perf_counter()
            ray.init(num_cpus=SLOTS, include_dashboard=False, log_to_driver=False)
            init_s.append(time.perf_counter() - t0)
            try:
                on_ray.append(_grid(tmp, tmp / f"ray{k}", executor.RayRunner("auto"), episodes))
                noop_ray.append(_noop_per_run_s(tmp, f"noop-ray{k}", executor.RayRunner("auto")))
            finally:
                ray.shutdown()
        names = sorted(p.name for p in (tmp / "local0").iterdir() if p.is_dir())
        same = all((tmp / "local0" / n / f).read_bytes() == (tmp / f"ray{k}" / n / f).read_bytes()
                   for k in range(repeats) for n in names for f in ("log.csv", "eval.csv", "table.bin"))
        def trained(folder: str) -> float:     # mean seconds a run of the grid trained
            return sum(float(read_checkpoint(tmp / folder / n / "checkpoint.npz")[0]["train_s"])
                       for n in names) / len(names)
        train_s = [trained(f"local{k}") for k in range(repeats)]
        train_ray_s = [trained(f"ray{k}") for k in range(repeats)]
    per_run_s = min(train_s)
    full_s = per_run_s * FULL_EPISODES / episodes      # extrapolated: early episodes are the shortest
    grid_overhead = (min(on_ray) - min(local)) * SLOTS / RUNS
    overhead = min(noop_ray)
    print(f"  grid: {RUNS} CAQ flat runs of {episodes} episodes on {SLOTS} slots, best of {repeats} "
          f"(one run trains in {per_run_s:.1f} s)")
    print(f"  local processes: {min(local):6.1f} s wall (starting the {SLOTS} worker processes included)")
    print(f"  local Ray:       {min(on_ray):6.1f} s wall (ray.init before it: {min(init_s):.1f} s, once per sweep)")
    print(f"  difference per run: {grid_overhead:+.2f} s ((Ray - local) x {SLOTS} slots / {RUNS} runs; "
          "on a shared machine mostly noise)")
    print(f"  a run's own training time: local {', '.join(f'{x:.1f}' for x in train_s)} s, "
          f"Ray {', '.join(f'{x:.1f}' for x in train_ray_s)} s (each repeat)")
    print(f"  runs identical both ways (log.csv, eval.csv, table.bin): {'yes' if same else 'NO'}")
    print(f"  executor cost per run, from {NOOP_JOBS} no-op jobs that ship a {NOOP_FILE_BYTES // 1000} KB "
          f"folder in and out and stream a 2500-episode run's {SNAPSHOTS} snapshots of "
          f"{SNAPSHOT_BYTES // 1000} KB: Ray {overhead:.3f} s, local {min(noop_local):.3f} s")
    share = overhead / full_s
    print(f"  a {FULL_EPISODES}-episode run: {full_s:.0f} s, extrapolated from this grid's "
          f"{episodes / per_run_s:.1f} episodes/s per run (later episodes are longer: the share is an upper bound)")
    print(f"  Ray's overhead per run: {overhead:.3f} s = {100 * share:.2f}% of a {FULL_EPISODES}-episode run "
          f"(target <= {100 * TARGET_SHARE:.0f}%: {'met' if share <= TARGET_SHARE else 'NOT met'})")
    return 0 if same else 1
