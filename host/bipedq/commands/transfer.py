"""`bipedq transfer`: sim2d against sim3d on the same inputs, written into docs/sim3d.md.

The constant gaits, ZMP traces over a gait cycle, the family robustness figures, the sim2d
tables walked zero-shot on sim3d by the firmware, and DAQ/CAQ trained on sim3d from scratch.
The generated part of the document sits between its BEGIN/END markers; the rest is written by
hand (the model, its parameters and their sources)."""
from __future__ import annotations

BEGIN = "<!-- bipedq transfer: generated below, do not edit by hand -->"
END = "<!-- bipedq transfer: generated above -->"
# The default --doc, in the current folder (its figures in ./figures/).
DEFAULT_DOC = "sim3d.md"


def register(sub) -> None:
    from bipedq.commands import add_command
    p = add_command(
        sub, "transfer", help="sim2d against sim3d: constant gaits, ZMP traces, family "
        "robustness, sim2d tables walked zero-shot on sim3d by the firmware, and "
        "training on sim3d from scratch; writes sim3d.md's generated part and figures",
        description="Compare sim2d with sim3d on the same inputs: the constant gaits, ZMP traces, "
        "family robustness, the sim2d tables walked zero-shot on sim3d by the firmware, and DAQ/CAQ "
        "trained on sim3d from scratch (tables not yet in --runs are trained first).\nWrites the "
        "generated part of the markdown --doc (between its markers) and its figures/.",
        examples=["bipedq transfer --doc docs/sim3d.md          # everything, into the checkout's document",
                  "bipedq transfer --firmware none --train-episodes 0 --count 20 --doc /tmp/sim3d.md",
                  "bipedq transfer --runs runs/t2 --tables flat_caq,flat_caq_family"])
    p.add_argument("--runs", metavar="DIR", help="where the sim2d tables are found or trained "
                   "(configs/NAME.toml into DIR/NAME; default: runs/ in the current folder)")
    p.add_argument("--firmware", choices=("qemu", "native", "none"), default="qemu",
                   help="which firmware walks the tables on sim3d (none: the Python evaluation only)")
    p.add_argument("--tables", metavar="NAME,...", help="only these configs (default: all ten)")
    p.add_argument("--train-episodes", type=int, default=2500, metavar="N",
                   help="episodes of the from-scratch training on sim3d, the paper's (0 skips it)")
    p.add_argument("--robots", metavar="FAMILY", default="bioloid", help="the robot family of the "
                   "robustness figures (configs/robots/NAME.toml or a path)")
    p.add_argument("--count", type=int, default=50, metavar="N",
                   help="held-out robots of it for the robustness figures (0 skips them)")
    p.add_argument("--doc", metavar="FILE", help="markdown to update (default: sim3d.md in the current folder)")
    p.set_defaults(func=run)


def run(args) -> int:
    import time
    from pathlib import Path

    from tqdm import tqdm

    from bipedq.experiments import sim_transfer as X
    from bipedq.errors import UserError
    from bipedq import envs
    from bipedq.robustness import best_constant

    envs.check_sim("sim3d")
    runs = Path(args.runs) if args.runs else Path("runs")      # the current folder's, as every default
    names = [n for n, _ in X.TABLES]
    if args.tables:
        wanted = [n.strip() for n in args.tables.split(",") if n.strip()]
        unknown = sorted(set(wanted) - set(names))
        if unknown:
            raise UserError(f"--tables: unknown {', '.join(unknown)}: choose from {', '.join(names)}")
        names = [n for n in names if n in wanted]
    if args.count > 0:
        envs.load_robot_family(args.robots)       # a bad family file: say so before anything runs
    # The checkout's docs/sim3d.md is updated only when named (--doc docs/sim3d.md); a document
    # not there yet is made of the generated part alone.
    doc = Path(args.doc) if args.doc else Path(DEFAULT_DOC)
    if doc.is_dir():
        raise UserError(f"--doc {doc} is a folder: give the markdown file to update, e.g. {doc / DEFAULT_DOC}")
    if runs.exists() and not runs.is_dir():
        raise UserError(f"--runs {runs} is a file, not a folder: give a new or existing folder")
    if not doc.exists():
        print(f"{doc} is not there yet: writing it with the generated part alone (between its markers)")
    figures = doc.parent / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    firmware = None if args.firmware == "none" else args.firmware
    needed = set(names)
    for n in list(needed):   # a KTL table needs its CAQ experiences
        for e in X.run_config(n, runs).experiences:
            needed.add(Path(e).name)
    X.train_tables(runs, [n for n, _ in X.TABLES if n in needed])

    print("the 16 constant gaits on each simulator")
    consts = {(t, s): X.constants(t, s, progress=lambda xs, t=t, s=s: tqdm(xs, desc=f"{s} {t}", unit="action"))
              for t in envs.TERRAINS for s in X.SIMS}
    best = {k: best_constant(v) for k, v in consts.items()}
    traces = {s: X.zmp_trace(s, best["flat", "sim2d"]) for s in X.SIMS}
    print("the sim2d tables on sim3d")
    rows = X.transfer(runs, names, firmware, progress=lambda xs: tqdm(xs, desc="tables", unit="table"))
    rob = {}
    if args.count > 0:
        print(f"family robustness on {args.count} held-out robots, each simulator")
        rob = X.robustness(runs, [n for n in X.ROBUSTNESS_TABLES if n in names], family=args.robots,
                           count=args.count, progress=lambda xs, label: tqdm(xs, desc=label, unit="robot"))
    scratch = X.train_on_sim3d(runs, args.train_episodes) if args.train_episodes > 0 else {}

    from bipedq.experiments.report import transfer_doc
    body = transfer_doc.render(consts, best, traces, rows, rob, scratch, runs, figures, doc.parent,
                               firmware, time.perf_counter() - t_start, args)
    transfer_doc.write_between(doc, BEGIN, END, body)
    print(f"wrote {doc} and its figures in {figures}")
    for r in rows:
        print(f"  {r.label:<30} sim2d {r.sim2d.steps:>3} phases | sim3d {r.sim3d.steps:>3} phases "
              f"{r.sim3d.distance_m:.2f} m" + (f" | firmware {r.hil.steps:>3}, actions {r.actions_agree}"
                                               if r.hil is not None else ""))
    return 0
