"""`bipedq evaluate DIR --terrain T [--robots FAMILY --count N]`: walk DIR/table.bin's greedy
policy in sim2d (or sim3d with --sim sim3d), on the nominal robot or on held-out robots of a family beside the open-loop gait."""
from __future__ import annotations


def register(sub) -> None:
    from bipedq.commands import TERRAINS, add_command, add_table_argument
    p = add_command(
        sub, "evaluate", help="run a trained table's greedy policy (as the firmware "
        "runs it) and report distance, steps and falls; with --robots, on held-out "
        "robots of a family beside the best constant gait",
        description="Walk a trained table's greedy policy, as the firmware runs it, in sim2d (or "
        "sim3d) and print the distance, gait phases and falls of each episode; with --robots, on "
        "held-out robots of a family beside the best constant gait. Writes nothing.",
        examples=["bipedq evaluate runs/flat_caq --terrain flat --episodes 5",
                  "bipedq evaluate runs/flat --robots bioloid --count 200   # robots it never saw",
                  "bipedq evaluate runs/flat/table.bin --terrain flat --sim sim3d"])
    add_table_argument(p, dest="run_dir", help="a run directory (its table.bin, and its checkpoint for "
                       "the terrain) or a table.bin file")
    p.add_argument("--terrain", choices=TERRAINS, help="the terrain to walk (default: the run's)")
    p.add_argument("--episodes", type=int, default=1,
                   help="episodes (env seeds 0..N-1; the sim is deterministic per seed)")
    p.add_argument("--max-steps", type=int, help="phases per episode (default: 300 flat, 100 otherwise)")
    p.add_argument("--actions", action="store_true", help="also print the action of every phase")
    p.add_argument("--robots", metavar="FAMILY", help="a robot family (configs/robots/NAME.toml or "
                   "a path): walk N held-out robots of it, beside the best constant paradigm action")
    p.add_argument("--count", type=int, default=50, metavar="N", help="with --robots: how many robots")
    p.add_argument("--robot-seed", type=int, default=0, help="with --robots: which held-out set "
                   "(the family's held-out stream, never drawn by training)")
    p.add_argument("--sim", choices=["sim2d", "sim3d"], default="sim2d", help="the simulator to "
                   "walk on: sim2d or sim3d, the independent MuJoCo robot (docs/sim3d.md)")
    p.add_argument("--one-at-a-time", action="store_true", help="with --robots: also each range of "
                   "the family at its ends on the nominal robot")
    p.set_defaults(func=run)


def _run_config(run_dir: str) -> dict | None:
    """The RunConfig fields of DIR's checkpoint, or None for a bare table.bin."""
    from pathlib import Path
    ckpt = Path(run_dir) / "checkpoint.npz"
    if not ckpt.exists():
        return None
    from bipedq.training import read_checkpoint
    return read_checkpoint(ckpt)[0]["config"]


def _terrain(args, config: dict | None) -> str:
    from bipedq.errors import UserError
    from bipedq.learners import common
    if args.terrain:
        return common.check_terrain(args.terrain)
    if config is not None:
        return config["terrain"]
    raise UserError("--terrain is required (no run directory to read it from)")


def run(args) -> int:
    from bipedq.errors import UserError
    from bipedq.evaluate import evaluate_table, load_table
    from bipedq.learners import common
    from bipedq import options
    options.at_least("--episodes", args.episodes, 1)
    options.at_least("--max-steps", args.max_steps, 1)
    options.at_least("--count", args.count, 1)
    options.seed("--robot-seed", args.robot_seed)
    from pathlib import Path
    if not Path(args.run_dir).exists():     # else the first complaint would be a missing --terrain
        raise UserError(f"{args.run_dir}: no such run folder or table file")
    # the checkpoint is read only when needed: the terrain, or a family run's start gait
    config = _run_config(args.run_dir) if not args.terrain or args.robots else None
    terrain = _terrain(args, config)
    common.check_sim(args.sim)
    if args.robots:
        common.load_robot_family(args.robots)       # a bad family file: say so before anything runs
    table = load_table(args.run_dir)
    if args.robots:
        return _run_family(args, table, terrain, _start_gait(config))
    env = common.make_env(terrain, sim=args.sim)
    results = []
    for seed in range(args.episodes):
        r = evaluate_table(table, terrain, seed=seed, max_steps=args.max_steps, env=env)
        results.append(r)
        kind = "KTL" if table.is_ktl else "single"
        print(f"episode {seed}: {r.distance_m:.3f} m, {r.steps} steps, "
              f"{'fell' if r.fallen else ('crossed' if r.crossed else 'no fall')} ({kind} table)")
        if args.actions:
            print("  actions:", " ".join(map(str, r.actions)))
            if table.is_ktl:
                print("  experiences:", " ".join(map(str, r.experiences)))
    if len(results) > 1:
        n = len(results)
        print(f"mean over {n}: {sum(r.distance_m for r in results) / n:.3f} m, "
              f"{sum(r.steps for r in results) / n:.1f} steps, falls {sum(r.fallen for r in results)}/{n}")
    return 0


def _start_gait(config: dict | None):
    """(prior actions, one per gait phase, and prior bias) of a run that started from an
    open-loop gait no paradigm action held constant is: a prior bias (CAQ), or more than one
    prior action. Else None."""
    from bipedq.learners.common import ELEMENTS
    from bipedq.learners.daq import DAQConfig, prior_actions
    hyper = (config or {}).get("hyper", {})
    actions = prior_actions(DAQConfig(prior_action=hyper.get("prior_action", -1)))
    bias = hyper.get("prior_bias_cdeg")
    if actions is None or (bias is None and len(set(actions)) == 1):
        return None
    return actions, tuple(bias or (0,) * ELEMENTS)


def _run_family(args, table, terrain: str, start_gait) -> int:
    import sys
    import time

    from bipedq import robustness
    from tqdm import tqdm
    t0 = time.perf_counter()
    bar = (lambda xs: tqdm(xs, unit="robot", desc="held-out robots")) if sys.stderr.isatty() else None
    result = robustness.held_out(table, terrain, args.robots, args.count, args.robot_seed,
                                 args.max_steps, progress=bar, sim=args.sim, start_gait=start_gait)
    for line in result.lines():
        print(line)
    print(f"  ({time.perf_counter() - t0:.1f} s)")
    if not result.beats():
        print("  the table does not beat the nominal robot's best constant gait on these robots: "
              "not worth uploading")
    elif not result.beats(result.family_baseline):
        print("  the table beats the nominal robot's best constant gait, not the family's")
    elif result.start_baseline is not None and not result.beats(result.start_baseline):
        print("  the table beats the constant gaits, not the open-loop gait it started from")
    if args.one_at_a_time:
        action, rows = robustness.one_at_a_time(table, terrain, args.robots, args.max_steps, args.sim)
        print(f"one parameter at a time (nominal robot otherwise), phases walked: table | constant action {action}")
        for r in rows:
            value = f"{r.value[0]:.4g} each" if isinstance(r.value, tuple) else f"{r.value:.4g}"
            print(f"  {r.path:<28} {r.end:<4} {value:<14} {r.table_steps:>4} | {r.baseline_steps:>4}")
    return 0
