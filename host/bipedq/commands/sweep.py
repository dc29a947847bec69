"""`bipedq sweep`: run an experiment grid (configs/sweeps/*.toml) here or on a Ray cluster."""
from __future__ import annotations

import os


def register(sub) -> None:
    from bipedq.commands import add_command
    p = add_command(
        sub, "sweep", help="run an experiment grid (configs/sweeps/*.toml) on this machine or a Ray cluster",
        examples=["bipedq sweep configs/sweeps/example.toml --out runs/example --list   # the runs and their state",
                  "bipedq sweep configs/sweeps/example.toml --out runs/example          # this machine's cores",
                  "bipedq sweep configs/sweeps/replication.toml --out runs/replication --ray auto"],
        description="Expand a sweep file into runs (each exactly what `bipedq train` writes for the "
        "same options, in OUT/<run>), and run them: runs complete in OUT are skipped, begun ones "
        "resume from their checkpoints, a KTL run starts once its experiences are trained. "
        "OUT/commands.sh lists each run's bipedq train command; OUT/sweep.log what happened. "
        "Exit status 1 if any run failed. docs/sweeps.md")
    p.add_argument("file", metavar="FILE", help="the sweep file (configs/sweeps/NAME.toml)")
    p.add_argument("--out", required=True, metavar="DIR", help="where the runs' folders go")
    p.add_argument("--ray", metavar="auto|ADDRESS", help="run each run as a Ray task: 'auto' (the "
                   "cluster started here by `ray start`, else a local Ray instance) or a cluster's "
                   "address; needs the extra: pip install -e \".[cluster]\"")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="local processes (without --ray; default: this machine's cores)")
    p.add_argument("--list", action="store_true", help="print the runs and their state, run nothing")
    p.add_argument("--plain", action="store_true", help="progress as plain lines even on a terminal")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from bipedq.experiments.sweep import executor, grid
    from bipedq.experiments.sweep.view import make_view
    from bipedq import options, runlock
    from bipedq.errors import UserError
    sweep = grid.load_sweep(args.file)
    out = Path(args.out)
    if args.list:
        for job in grid.jobs(sweep, out):
            state = ("complete" if job.complete else f"problem: {job.problem}" if job.problem
                     else f"at episode {job.work_done}" if job.work_done else "to run")
            after = f" (after {', '.join(job.deps)})" if job.deps else ""
            print(f"{job.key}: {job.work} episodes, {state}{after}")
        return 0
    if not args.ray:
        options.at_least("--jobs", args.jobs, 1)
    for r in sweep.runs:        # before anything is written (the run would fail on it, one by one)
        folder = out / r.name
        if folder.exists() and not folder.is_dir():
            raise UserError(f"{folder} is a file where run {r.name} keeps its folder: move it away, "
                            "or sweep into another --out")
    with runlock.hold(out, runlock.argv_command()):     # one sweep (or train, report) writes OUT
        jobs = grid.jobs(sweep, out)
        runner = executor.RayRunner(args.ray) if args.ray else executor.LocalRunner(args.jobs)
        grid.write_commands(sweep, out)
        outcome = executor.run(jobs, out, runner, view=make_view(True if args.plain else None),
                               journal=out / "sweep.log", title=f"sweep {Path(args.file).name}")
    if outcome.interrupted:
        print(f"interrupted: {len(outcome.interrupted)} runs not finished; the same command resumes them")
    elif outcome.failed:
        print(f"{len(outcome.failed)} of {len(jobs)} runs failed (OUT/sweep.log has each traceback)")
    else:
        print(f"all {len(jobs)} runs complete in {out} ({len(outcome.skipped)} found complete)")
    return outcome.exit_code()
