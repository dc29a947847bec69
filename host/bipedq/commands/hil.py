"""`bipedq hil --firmware {native,qemu} --table DIR/table.bin --terrain T`: walk the real firmware
in closed loop against the virtual robot, beside the pure-Python evaluation of the same table."""
from __future__ import annotations


TERRAINS = ("flat", "uphill", "downhill", "seesaw")


def register(sub) -> None:
    from bipedq.commands import add_command, add_table_argument
    p = add_command(
        sub, "hil", help="closed-loop walk of the real firmware (native or QEMU) on the virtual robot",
        description="Boot the real firmware (the host build, QEMU, or the CM-530 image emulated), "
        "upload a table over its serial link and walk it in closed loop against the virtual robot, "
        "beside the pure-Python evaluation of the same table; prints both. Writes nothing.",
        examples=["bipedq hil --firmware qemu runs/flat",
                  "bipedq hil --firmware qemu --robot sim3d --table runs/flat   # sim3d's MuJoCo robot on the bus",
                  "bipedq hil --firmware native runs/seesaw_ktl/table.bin --terrain seesaw --steps 100"])
    p.add_argument("--firmware", choices=("native", "qemu", "cm530-emu"), default="native", help="which build to boot")
    add_table_argument(p, help="a table file (DIR/table.bin) or a run directory DIR holding one")
    p.add_argument("--terrain", choices=TERRAINS, default="flat", help="the terrain both sides walk")
    p.add_argument("--steps", type=int, default=100, help="gait phases to walk")
    p.add_argument("--seed", type=int, default=0, help="simulator seed (the Python evaluation uses the same)")
    p.add_argument("--robots", metavar="FAMILY", help="walk a held-out robot of a family "
                   "(configs/robots/NAME.toml or a path) instead of the nominal one, both sides")
    p.add_argument("--robot-index", type=int, default=0, metavar="K",
                   help="with --robots: which held-out robot (0-based, held-out seed 0)")
    p.add_argument("--robot", choices=("sim2d", "sim3d"), default="sim2d", help="whose robot the "
                   "virtual robot serves on the bus: sim2d's model or sim3d's MuJoCo robot")
    p.add_argument("--period-ms", type=int, metavar="MS",
                   help="native only: control period (lock-step makes the walk independent of it)")
    p.set_defaults(func=run)


def stats_us(values: list[int]) -> str:
    if not values:
        return "-"
    ordered = sorted(values)
    return f"mean {sum(values) / len(values):.0f}, p99 {ordered[int(0.99 * (len(ordered) - 1))]}, max {ordered[-1]}"


def report_lines(cmp, facts: dict, terrain: str) -> list[str]:
    from bipedq.monitor import fault_names

    hil, py = cmp.hil, cmp.python
    crossing = []
    if terrain == "seesaw":
        crossing = ["the Python walk crossed the board; the firmware walked as many phases" if py.crossed
                    else "the Python walk did not cross the board"]
    return crossing + [
        f"{'':24}{'firmware (HIL)':>18}{'Python evaluate':>18}",
        f"{'gait phases walked':24}{hil.steps:>18}{py.steps:>18}",
        f"{'distance (m)':24}{hil.distance_m:>18.3f}{py.distance_m:>18.3f}",
        f"{'fell':24}{str(hil.fallen):>18}{str(py.fallen):>18}",
        f"actions agree on {cmp.matching_actions}/{cmp.compared_phases} phases ({100 * cmp.action_agreement:.2f}%); "
        f"distance differs by {100 * cmp.distance_error:.2f}%",
        f"firmware cycle time (us): {stats_us(hil.cycle_us)}; compute (us): {stats_us(hil.compute_us)}",
        f"board {facts['board']}, terrain {terrain}: {hil.cycles} control cycles, {hil.missed_frames} telemetry "
        f"frames missed, faults: {fault_names(hil.faults) or 'none'}",
        f"upload: {facts['table_bytes']} bytes in {facts['upload_s']:.2f} s, generation {facts['generation']} active",
    ]


def run(args) -> int:
    from bipedq import options
    from bipedq.errors import UserError
    from bipedq.hil import run_hil

    options.at_least("--steps", args.steps, 1)       # before the firmware boots
    options.seed("--seed", args.seed)
    options.at_least("--robot-index", args.robot_index, 0)
    options.at_least("--period-ms", args.period_ms, 1, "ms")
    table = args.table / "table.bin" if args.table.is_dir() else args.table
    if not table.is_file():
        raise UserError(f"{table}: no such table file (train first: bipedq train ... --out DIR)")
    from bipedq.envs import check_sim
    check_sim(args.robot)
    robot = None
    if args.robots:
        from bipedq.envs import load_robot_family
        robot = load_robot_family(args.robots).held_out(args.robot_index + 1)[args.robot_index]
    cmp, facts = run_hil(args.firmware, table, args.terrain, args.steps, seed=args.seed, period_ms=args.period_ms,
                         robot_params=robot, sim=args.robot)
    if robot is not None:
        from sim2d.env import robot_label
        print(f"robot: held-out robot {args.robot_index} of family {args.robots!r} "
              f"({robot_label(robot, load_robot_family(args.robots))}), both sides")
    if args.robot != "sim2d":
        print(f"virtual robot: {args.robot}")
    print("\n".join(report_lines(cmp, facts, args.terrain)))
    return 0
