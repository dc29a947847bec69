"""`bipedq verify --port URL table.bin`: read the robot's active table back and compare it."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("verify", help="read back the robot's active table and compare it with a file")
    p.add_argument("--port", required=True, help="serial port or pyserial URL")
    p.add_argument("table", type=Path, help="table file to compare against")
    p.add_argument("--baud", type=int, default=57600)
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
