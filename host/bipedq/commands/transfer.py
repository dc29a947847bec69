"""`bipedq transfer`: sim2d against sim3d on the same inputs, written into docs/sim3d.md.

The constant gaits, ZMP traces over a gait cycle, the family robustness figures, the sim2d
tables walked zero-shot on sim3d by the firmware, and DAQ/CAQ trained on sim3d from scratch.
The generated part of the document sits between its BEGIN/END markers; the rest is written by
hand (the model, its parameters and their sources)."""
from __future__ import annotations

BEGIN = "<!-- bipedq transfer: generated below, do not edit by hand -->"
END = "<!-- bipedq transfer: generated above -->"


def register(sub) -> None:
    p = sub.add_parser("transfer", help="sim2d against sim3d: constant gaits, ZMP traces, family "
                       "robustness, sim2d tables walked zero-shot on sim3d by the firmware, and "
                       "training on sim3d from scratch; writes docs/sim3d.md's figures")
    p.add_argument("--runs", metavar="DIR", help="where the sim2d tables are found or trained "
                   "(configs/NAME.toml into DIR/NAME; default runs/)")
    p.add_argument("--firmware", choices=("qemu", "native", "none"), default="qemu",
                   help="which firmware walks the tables on sim3d (none: the Python evaluation only)")
    p.add_argument("--tables", metavar="NAME,...", help="only these configs (default: all ten)")
    p.add_argument("--train-episodes", type=int, default=2500,
                   help="episodes of the from-scratch training on sim3d (paper: 2500; 0 skips it)")
    p.add_argument("--robots", type=int, default=50, help="held-out robots for the robustness figures")
    p.add_argument("--doc", metavar="FILE", help="markdown to update (default docs/sim3d.md)")
    p.set_defaults(func=run)


def run(args) -> int:
    import time
    from pathlib import Path

    from tqdm import tqdm

    from bipedq import paths
    from bipedq import transfer as X
    from bipedq.errors import UserError
    from bipedq.learners import common
    from bipedq.robustness import best_constant

    common.check_sim("sim3d")
    runs = Path(args.runs) if args.runs else paths.ROOT / "runs"
    names = [n for n, _ in X.TABLES]
    if args.tables:
        wanted = [n.strip() for n in args.tables.split(",") if n.strip()]
        unknown = sorted(set(wanted) - set(names))
        if unknown:
            raise UserError(f"--tables: unknown {', '.join(unknown)}: choose from {', '.join(names)}")
        names = [n for n in names if n in wanted]
    doc = Path(args.doc) if args.doc else paths.ROOT / "docs" / "sim3d.md"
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
              for t in common.TERRAINS for s in X.SIMS}
    best = {k: best_constant(v) for k, v in consts.items()}
    traces = {s: X.zmp_trace(s, best["flat", "sim2d"]) for s in X.SIMS}
    print("the sim2d tables on sim3d")
    rows = X.transfer(runs, names, firmware, progress=lambda xs: tqdm(xs, desc="tables", unit="table"))
    rob = {}
    if args.robots > 0:
        print(f"family robustness on {args.robots} held-out robots, each simulator")
        rob = X.robustness(runs, [n for n in X.ROBUSTNESS_TABLES if n in names], count=args.robots,
                           progress=lambda xs, label: tqdm(xs, desc=label, unit="robot"))
    scratch = X.train_on_sim3d(runs, args.train_episodes) if args.train_episodes > 0 else {}

    from bipedq.report import transfer_doc
    body = transfer_doc.render(consts, best, traces, rows, rob, scratch, runs, figures, doc.parent,
                               firmware, time.perf_counter() - t_start, args)
    transfer_doc.write_between(doc, BEGIN, END, body)
    print(f"wrote {doc} and its figures in {figures}")
    for r in rows:
        print(f"  {r.label:<30} sim2d {r.sim2d.steps:>3} phases | sim3d {r.sim3d.steps:>3} phases "
              f"{r.sim3d.distance_m:.2f} m" + (f" | firmware {r.hil.steps:>3}, actions {r.actions_agree}"
                                               if r.hil is not None else ""))
    return 0
