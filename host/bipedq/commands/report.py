"""`bipedq report`: reproduce the paper's Figs. 14-19 and Table 2 into docs/replication.md, and
judge every table on held-out robots beside the constant gait."""
from __future__ import annotations

import os

# The default --doc: in the current folder, its figures in ./figures/ (the checkout's
# docs/replication.md is written only when named: --doc docs/replication.md).
DEFAULT_DOC = "replication.md"


def register(sub) -> None:
    from bipedq.commands import add_command
    p = add_command(
        sub, "report", help="train the paper's experiments over several seeds and write "
        "replication.md with Figs. 14-19, Table 2 and the tables on held-out robots",
        description="Train the paper's experiments over several seeds (runs already complete are "
        "reused), then judge every table on held-out robots beside the constant gait.\nWrites the "
        "runs (runs/report-full/ or runs/report-quick/), replication.md and its figures/, in the "
        "current folder unless --runs and --doc say where.",
        examples=["bipedq report --quick                  # the short schedule, 2 seeds",
                  "bipedq report --doc docs/replication.md   # the checkout's document",
                  "bipedq report --robots bioloid --doc docs/bioloid/replication.md   # every run over the family"])
    p.add_argument("--quick", action="store_true",
                   help="short schedule (300 episodes flat and slopes, 50 on the seesaw, 2 seeds)")
    p.add_argument("--seeds", type=int, help="seeds per experiment (default: 3 full, 2 quick)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="parallel training processes (default: this machine's cores)")
    p.add_argument("--ray", metavar="auto|ADDRESS", help="run the report's jobs as Ray tasks (bipedq "
                   "sweep's executor: 'auto' or a cluster's address, docs/sweeps.md); needs the extra: "
                   "pip install -e \".[cluster]\"")
    p.add_argument("--robots", metavar="FAMILY", help="train every run over a robot family "
                   "(configs/robots/NAME.toml or a path; a new robot each episode; alpha 0.1 and the "
                   "family's best constant gait as the prior, as configs/*_family.toml) into runs of "
                   "their own (runs/report-quick-FAMILY, ...), and judge them on its held-out robots "
                   "(default: the nominal robot and the paper's settings; judged on family 'bioloid')")
    p.add_argument("--runs", metavar="DIR", help="where runs are found or started "
                   "(default: runs/report-full or runs/report-quick, -FAMILY with --robots)")
    p.add_argument("--doc", metavar="FILE", help="markdown to write (default: replication.md in the "
                   "current folder); the figures go to its folder's figures/")
    p.add_argument("--no-train", action="store_true", help="only draw from runs already there "
                   "(the held-out evaluations are redone where a table changed)")
    p.set_defaults(func=run)


def run(args) -> int:
    import dataclasses
    from pathlib import Path

    from bipedq import runlock
    from bipedq.experiments import report
    from bipedq.errors import UserError
    from bipedq import envs
    from bipedq.experiments.report import runs as report_runs
    schedule = report.QUICK if args.quick else report.FULL
    if args.seeds is not None:
        if args.seeds < 1:
            raise UserError("--seeds must be at least 1")
        schedule = dataclasses.replace(schedule, seeds=args.seeds)
    if args.jobs < 1:
        raise UserError("--jobs must be at least 1")
    if args.robots:
        envs.load_robot_family(args.robots)     # a clear error before anything trains
        schedule = dataclasses.replace(schedule, robots=args.robots)
    # Every default is in the current folder, never the checkout's: the committed
    # docs/replication.md is rewritten only when asked for (--doc docs/replication.md).
    runs = Path(args.runs) if args.runs else Path("runs") / schedule.runs_name()
    doc = Path(args.doc) if args.doc else Path(DEFAULT_DOC)
    if doc.is_dir():
        raise UserError(f"--doc {doc} is a folder: give the markdown file to write, e.g. {doc / DEFAULT_DOC}")
    if runs.exists() and not runs.is_dir():
        raise UserError(f"--runs {runs} is a file, not a folder: give a new or existing folder")
    if args.no_train:
        missing, total = report_runs.untrained(schedule, runs)
        what = f"runs of the {schedule.name} schedule" + (f" over family {args.robots!r}" if args.robots else "")
        if len(missing) == total:
            raise UserError(f"--no-train: {runs} holds no {what} (no {missing[0]}/table.bin there): "
                            f"run without --no-train first, which trains them into {runs}")
        if missing:
            raise UserError(f"--no-train: {runs} lacks {len(missing)} of the {total} {what} "
                            f"({', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''}): run without "
                            "--no-train first, which trains only the missing ones")
    wall = None
    from bipedq.experiments.sweep import executor
    runner = executor.RayRunner(args.ray) if args.ray else executor.LocalRunner(args.jobs)
    # The report's command as typed in the folder it ran in: the one line that writes this doc again.
    command = "bipedq report" + (" --quick" if args.quick else "") + (
        f" --seeds {args.seeds}" if args.seeds else "") + (f" --robots {args.robots}" if args.robots else "") + (
        f" --doc {args.doc}" if args.doc else "")
    with runlock.hold(runs, runlock.argv_command()):     # one report (or train, sweep) per runs folder
        try:
            if not args.no_train:
                print(f"training {schedule.name} schedule, {schedule.seeds} seeds, {runner.describe()}"
                      + (f", every run over robot family {args.robots!r}" if args.robots else "") + f" -> {runs}")
                wall = report.run_all(schedule, runs, args.jobs, runner=runner)
            else:
                report.run_all(schedule, runs, args.jobs, train_runs=False, runner=runner)
            numbers = report.write_report(schedule, runs, doc, doc.parent / "figures", wall, command)
        except FileNotFoundError as e:
            raise UserError(f"missing run output {e.filename}: run without --no-train first") from None
    print(f"wrote {doc}: CAQ vs DAQ last-5 distance {100 * numbers['caq_vs_daq']:+.0f}%")
    if numbers["robustness"]:
        print("table beats the constant gait on held-out robots: "
              + ", ".join(f"{n} {ok if isinstance(ok, str) else ('yes' if ok else 'no')}"
                          for n, ok in numbers["robustness"].items()))
    return 0
