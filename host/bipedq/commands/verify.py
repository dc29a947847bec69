"""`bipedq verify --port URL table.bin`: read the robot's active table back and compare it."""
from __future__ import annotations



def register(sub) -> None:
    from bipedq.commands import add_command, add_link_arguments, add_table_argument
    p = add_command(
        sub, "verify", help="read back the robot's active table and compare it with a file",
        description="Read the table in force on the robot back over the link and compare it byte for "
        "byte with a table file; exit status 2 and the first differing byte if they differ. Writes nothing.",
        examples=["bipedq verify --port /dev/ttyUSB0 runs/flat/table.bin",
                  "bipedq verify --port socket://127.0.0.1:5530 --table runs/flat/table.bin"])
    add_link_arguments(p)
    add_table_argument(p, help="the table to compare against: a run folder DIR or its DIR/table.bin")
    p.set_defaults(func=run)


def first_difference(a: bytes, b: bytes) -> int | None:
    """Offset of the first differing byte (a length difference counts), None when equal."""
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return i
    return None if len(a) == len(b) else min(len(a), len(b))


def run(args) -> int:
    from bipedq.commands.upload import load_table
    from bipedq.errors import UserError
    from bipedq_core.messages import TableReadSource
    from bipedq.link.client import RobotLink
    from bipedq import options

    options.at_least("--baud", args.baud, 1)
    data, table = load_table(args.table)
    with RobotLink(args.port, baud=args.baud) as link:
        link.hello()
        status = link.table_status()
        if status.active_generation == 0:
            raise UserError("the robot has no table in force: upload one with `bipedq upload`")
        if status.active_length != len(data):
            raise UserError(f"the robot's table (generation {status.active_generation}) is {status.active_length} "
                            f"bytes, {args.table} is {len(data)}: they differ")
        robot = link.read_table(TableReadSource.ACTIVE, length=len(data))
    at = first_difference(robot, data)
    if at is not None:
        raise UserError(f"the robot's table (generation {status.active_generation}) differs from {args.table} "
                        f"from byte {at} on")
    print(f"the robot's active table (generation {status.active_generation}, {len(data)} bytes) "
          f"equals {args.table}")
    return 0
