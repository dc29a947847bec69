"""`bipedq evaluate DIR --terrain T [--robots FAMILY --count N] [--sim sim2d,sim3d] [--disturbances SET]`:
walk DIR/table.bin's greedy policy in sim2d and/or sim3d, on the nominal robot or on held-out
robots of a family (pushed or not), beside its state-blind ablation and the open-loop rivals
(bipedq.robustness.balance); --trace-push K --plot FILE.png draws one pushed walk phase by phase."""
from __future__ import annotations


def register(sub) -> None:
    import os

    from bipedq.commands import TERRAINS, add_command, add_table_argument
    p = add_command(
        sub, "evaluate", help="run a trained table's greedy policy (as the firmware "
        "runs it) and report distance, steps and falls; with --robots, on held-out "
        "robots of a family, pushed or not, beside its state-blind ablation and the open-loop gaits",
        description="Walk a trained table's greedy policy, as the firmware runs it, in sim2d and/or "
        "sim3d and print the distance, gait phases and falls of each episode. With --robots, per "
        "simulator, on N held-out robots of a family (robot k pushed by the --disturbances set's "
        "held-out draw k): the share of robots that do the task (the whole episode; the seesaw "
        "crossed) and the distance, for the table; its state-blind ablation (the same table with "
        "the ZMP state of each gait phase frozen at that phase's modal state: the state it read "
        "most often at that phase's start over its own unpushed walks on these robots, on that "
        "simulator; so the ablation is the table's own open-loop gait); and three open-loop "
        "rivals on the same robots and pushes: the best constant paradigm action (chosen on 30 "
        "selection robots), the run's prior (its prior_action and prior_bias_cdeg, if any) and "
        "the best per-phase gait (a coordinate search on the selection robots, one action per "
        "phase). A policy beats another with at least as many robots doing the task and a "
        "farther mean distance; a gain over a rival that the ablation keeps too is not feedback. "
        "Writes nothing, but --plot's figure and --baselines' files.",
        examples=["bipedq evaluate runs/flat_caq --terrain flat --episodes 5",
                  "bipedq evaluate runs/flat --robots bioloid --count 200   # robots it never saw",
                  "bipedq evaluate runs/flat --robots bioloid --count 200 --sim sim2d,sim3d --disturbances pushes",
                  "bipedq evaluate runs/flat --robots bioloid --disturbances pushes --trace-push 3 --plot push.png",
                  "bipedq evaluate runs/flat/table.bin --terrain flat --sim sim3d"])
    add_table_argument(p, dest="run_dir", help="a run directory (its table.bin, and its checkpoint for "
                       "the terrain) or a table.bin file")
    p.add_argument("--terrain", choices=TERRAINS, help="the terrain to walk (default: the run's)")
    p.add_argument("--episodes", type=int, default=1,
                   help="episodes (env seeds 0..N-1; the sim is deterministic per seed)")
    p.add_argument("--max-steps", type=int, help="phases per episode (default: 300 flat, 100 otherwise)")
    p.add_argument("--actions", action="store_true", help="also print the action of every phase")
    p.add_argument("--robots", metavar="FAMILY", help="a robot family (configs/robots/NAME.toml or "
                   "a path): walk N held-out robots of it, beside the ablation and the open-loop rivals")
    p.add_argument("--count", type=int, default=50, metavar="N", help="with --robots: how many robots")
    p.add_argument("--robot-seed", type=int, default=0, help="with --robots: which held-out set "
                   "(the family's held-out stream, never drawn by training; also the disturbances')")
    p.add_argument("--sim", default="sim2d", metavar="SIM[,SIM]", help="the simulator to walk on: "
                   "sim2d, sim3d (the independent MuJoCo robot, docs/sim3d.md) or both, sim2d,sim3d: "
                   "each judged on its own")
    p.add_argument("--disturbances", metavar="SET", help="with --robots: a disturbance set "
                   "(configs/disturbances/NAME.toml, e.g. pushes, or a path): robot k walks the set's "
                   "held-out draw k, the table and every rival alike; prints the pushes survived")
    p.add_argument("--search-robots", type=int, default=30, metavar="N", help="with --robots: the "
                   "selection robots the best per-phase gait is searched on (at most N x 113 walks)")
    p.add_argument("--baselines", metavar="DIR", help="with --robots: keep the open-loop rivals' "
                   "choices and walks in DIR and reuse them (they do not depend on the table): the "
                   "per-phase search runs once per simulator, terrain, family, robots and set")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="with --robots: processes "
                   "the held-out walks are shared over (the same walks; default: this machine's cores)")
    p.add_argument("--trace-push", type=int, metavar="K", help="with --robots and --disturbances: "
                   "walk held-out robot K with draw K phase by phase (the table, its ablation and the "
                   "best constant) and print each phase's ZMP, state and action around the push")
    p.add_argument("--plot", metavar="FILE.png", help="with --trace-push: draw it to FILE.png")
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
    from bipedq import envs
    if args.terrain:
        return envs.check_terrain(args.terrain)
    if config is not None:
        return config["terrain"]
    raise UserError("--terrain is required (no run directory to read it from)")


def run(args) -> int:
    from bipedq.errors import UserError
    from bipedq.evaluate import evaluate_table, load_table
    from bipedq import envs
    from bipedq import options
    options.at_least("--episodes", args.episodes, 1)
    options.at_least("--max-steps", args.max_steps, 1)
    options.at_least("--count", args.count, 1)
    options.at_least("--search-robots", args.search_robots, 1)
    options.at_least("--jobs", args.jobs, 1)
    options.seed("--robot-seed", args.robot_seed)
    from pathlib import Path
    if not Path(args.run_dir).exists():     # else the first complaint would be a missing --terrain
        raise UserError(f"{args.run_dir}: no such run folder or table file")
    sims = envs.run_sims(args.sim)
    for option, given in (("--disturbances", args.disturbances), ("--trace-push", args.trace_push),
                          ("--baselines", args.baselines)):
        if given is not None and not args.robots:
            raise UserError(f"{option} needs --robots FAMILY: it judges the table on held-out robots")
    if args.trace_push is not None:
        if args.disturbances is None:
            raise UserError("--trace-push K walks the held-out push K: give --disturbances SET (e.g. pushes)")
        options.at_least("--trace-push", args.trace_push, 0)
        if args.trace_push >= args.count:
            raise UserError(f"--trace-push {args.trace_push}: the robots are 0..{args.count - 1} (--count {args.count})")
    if args.plot is not None and args.trace_push is None:
        raise UserError("--plot draws --trace-push K's walk: give --trace-push K")
    # the checkpoint is read only when needed: the terrain, or a family run's prior gait
    config = _run_config(args.run_dir) if not args.terrain or args.robots else None
    terrain = _terrain(args, config)
    if args.robots:
        envs.load_robot_family(args.robots)       # a bad family or set file: say so before anything runs
        if args.disturbances is not None:
            envs.load_disturbances(args.disturbances, terrain)
    table = load_table(args.run_dir)
    if args.robots:
        if args.trace_push is not None:
            return _trace_push(args, table, terrain, sims)
        return _run_family(args, table, terrain, _prior_gait(config), sims)
    for sim in sims:
        env = envs.make_env(terrain, sim=sim)
        results = []
        for seed in range(args.episodes):
            r = evaluate_table(table, terrain, seed=seed, max_steps=args.max_steps, env=env)
            results.append(r)
            kind = "KTL" if table.is_ktl else "single"
            where = f"{sim} " if len(sims) > 1 else ""
            print(f"{where}episode {seed}: {r.distance_m:.3f} m, {r.steps} steps, "
                  f"{'fell' if r.fallen else ('crossed' if r.crossed else 'no fall')} ({kind} table)")
            if args.actions:
                print("  actions:", " ".join(map(str, r.actions)))
                if table.is_ktl:
                    print("  experiences:", " ".join(map(str, r.experiences)))
        if len(results) > 1:
            n = len(results)
            print(f"{where}mean over {n}: {sum(r.distance_m for r in results) / n:.3f} m, "
                  f"{sum(r.steps for r in results) / n:.1f} steps, falls {sum(r.fallen for r in results)}/{n}")
    return 0


def _prior_gait(config: dict | None):
    """(prior actions, one per gait phase, prior bias or None) of a run that started from an
    open-loop gait (its hyper prior_action: one action or one per phase, with prior_bias_cdeg
    if any), else None (a run without a prior, or a bare table.bin)."""
    from bipedq.learners.daq import DAQConfig, prior_actions
    hyper = (config or {}).get("hyper", {})
    actions = prior_actions(DAQConfig(prior_action=hyper.get("prior_action", -1)))
    if actions is None:
        return None
    bias = hyper.get("prior_bias_cdeg")
    return actions, (tuple(float(b) for b in bias) if bias is not None and any(bias) else None)


def _progress():
    """tqdm over robots on a terminal (progress(robots, desc)), else None."""
    import sys
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return lambda xs, desc: tqdm(xs, unit="robot", desc=desc, leave=False)


def _run_family(args, table, terrain: str, prior, sims) -> int:
    import time

    from bipedq import robustness
    t0 = time.perf_counter()
    for sim in sims:
        result = robustness.balance(table, terrain, args.robots, args.count, args.robot_seed, args.max_steps,
                                    sim=sim, disturbances=args.disturbances, prior=prior,
                                    search_robots=args.search_robots, keep=args.baselines, progress=_progress(),
                                    jobs=args.jobs)
        for line in result.lines():
            print(line)
        best_constant = result.rivals[0].walks
        if not result.table.beats(best_constant):
            print(f"  on {sim} the table does not beat the best constant gait on these robots: not worth uploading")
        search = result.search
        how = (f"kept in {args.baselines}" if search.kept else
               f"{search.walks} walks in {search.seconds:.1f} s" + ("" if args.baselines else
                                                                   "; --baselines DIR keeps it"))
        print(f"  ({sim}: {result.seconds:.1f} s; the per-phase search: {how})")
        if args.one_at_a_time:
            action, rows = robustness.one_at_a_time(table, terrain, args.robots, args.max_steps, sim)
            print(f"{sim}: one parameter at a time (nominal robot otherwise), phases walked: table | "
                  f"constant action {action}")
            for r in rows:
                value = f"{r.value[0]:.4g} each" if isinstance(r.value, tuple) else f"{r.value:.4g}"
                print(f"  {r.path:<28} {r.end:<4} {value:<14} {r.table_steps:>4} | {r.baseline_steps:>4}")
    if len(sims) > 1:
        print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


def _trace_push(args, table, terrain: str, sims) -> int:
    """--trace-push K: held-out robot K walked with the set's held-out draw K, phase by phase, by
    the table, its state-blind ablation and the best constant, on each simulator; --plot draws it."""
    from pathlib import Path

    from bipedq import envs, robustness
    from bipedq.evaluate import constant_policy, modal_states, plot_traces, state_blind, table_policy, trace_walk, walk
    from bipedq_core import profile as P
    family = envs.load_robot_family(args.robots)
    dset = envs.load_disturbances(args.disturbances, terrain)
    k = args.trace_push
    robots = family.held_out(args.count, args.robot_seed)
    traces = {}
    for sim in sims:
        env = envs.make_env(terrain, sim=sim)
        max_steps = args.max_steps or envs.EPISODE_STEPS[terrain]
        episode = dset.held_out(args.count, args.robot_seed, sim)[k]
        own = [walk(table_policy(table), env, terrain, 0, max_steps, robot=r) for r in robots]
        modal = modal_states(own)
        action, _ = robustness.family_constant(terrain, family, max_steps, sim, args.baselines)
        sim_traces = [trace_walk(table_policy(table), env, terrain, 0, max_steps, robots[k], episode, "table"),
                      trace_walk(state_blind(table, modal), env, terrain, 0, max_steps, robots[k], episode,
                                 "state-blind ablation"),
                      trace_walk(constant_policy(action), env, terrain, 0, max_steps, robots[k], episode,
                                 f"constant action {action}")]
        blind = state_blind(table, modal)
        sim_traces[0].open_loop = tuple(blind.choose(p, 0, 1)[1]["action"] for p in range(1, 8))
        traces[sim] = sim_traces
        push = next((r.push for r in sim_traces[0].phases if r.push), None)
        drawn = ", ".join(f"{p.impulse_Ns:.2f} N s at step {p.step}, {p.direction_deg:.0f} deg" for p in episode.pushes)
        print(f"{sim}: held-out robot {k} of {family.name!r} (seed {args.robot_seed}), draw {k} of {dset.name!r}: "
              f"{drawn or 'no push'}; modal states {','.join(map(str, modal))} (over {len(robots)} unpushed walks)")
        for t in sim_traces:
            r = t.result
            fate = "fell" if r.fallen else ("crossed" if r.crossed else "walked on")
            print(f"  {t.name:<28} {fate} after {r.steps} phases, {r.distance_m:.2f} m")
        at = push["step"] if push else None
        if at is not None:
            print("  step phase | table: state zmp(mm) action | ablation: state action | constant: state")
            rows = {t.name: {p.step: p for p in t.phases} for t in sim_traces}
            for step in range(max(0, at - 5), at + 15):
                cells = [rows[t.name].get(step) for t in sim_traces]
                if cells[0] is None and cells[1] is None:
                    break
                mark = " <- push" if step == at else ""
                if cells[0] and cells[0].action != sim_traces[0].open_loop[cells[0].phase - 1]:
                    mark += " (the state changed the table's action)"
                tbl = (f"{cells[0].state:>2} ({cells[0].zmp_x_mm:+5.1f},{cells[0].zmp_y_mm:+5.1f}) "
                       f"{P.ACTIONS_NAMES[cells[0].action]:<8}") if cells[0] else f"{'fell':<27}"
                abl = f"{cells[1].state:>2} {P.ACTIONS_NAMES[cells[1].action]:<8}" if cells[1] else f"{'fell':<11}"
                con = f"{cells[2].state:>2}" if cells[2] else "fell"
                ph = (cells[0] or cells[1]).phase
                print(f"  {step:>4} {ph:>5} | {tbl} | {abl} | {con}{mark}")
        elif not episode.pushes:
            print("  (this draw has no push)")
        else:
            print(f"  (no push applied: the table's walk ended before step {episode.pushes[0].step})")
    if args.plot:
        run = Path(args.run_dir)
        name = (run.parent if run.name == "table.bin" else run).resolve().name
        title = (f"The table of run {name!r} on held-out robot {k} of {family.name!r}, {terrain},\n"
                 f"pushed by held-out draw {k} of {dset.name!r} ({', '.join(sims)})")
        path = plot_traces(traces, Path(args.plot), title)
        print(f"wrote {path}")
    return 0
