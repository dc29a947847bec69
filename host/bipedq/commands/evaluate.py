"""`bipedq evaluate DIR --terrain T`: walk DIR/table.bin's greedy policy in sim2d."""
from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="run a trained table's greedy policy (as the firmware "
                       "runs it) and report distance, steps and falls")
    p.add_argument("run_dir", metavar="DIR", help="a run directory (or a table.bin file)")
    p.add_argument("--terrain", required=True, help="flat, uphill, downhill or seesaw")
    p.add_argument("--episodes", type=int, default=1,
                   help="episodes (env seeds 0..N-1; the sim is deterministic per seed)")
    p.add_argument("--max-steps", type=int, help="phases per episode (default: 300 flat, 100 otherwise)")
    p.add_argument("--actions", action="store_true", help="also print the action of every phase")
    p.set_defaults(func=run)


def run(args) -> int:
    from bipedq.errors import UserError
    from bipedq.evaluate import evaluate_table, load_table
    from bipedq.learners import common
    common.check_terrain(args.terrain)
    if args.episodes < 1:
        raise UserError("--episodes must be at least 1")
    table = load_table(args.run_dir)
    env = common.make_env(args.terrain)
    results = []
    for seed in range(args.episodes):
        r = evaluate_table(table, args.terrain, seed=seed, max_steps=args.max_steps, env=env)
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
