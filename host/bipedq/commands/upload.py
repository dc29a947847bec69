"""`bipedq upload --port URL DIR/table.bin`: send a policy table to the robot, verified and committed."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    from bipedq.commands import add_command, add_link_arguments, add_table_argument
    p = add_command(
        sub, "upload", help="upload a policy table (hello, windowed chunks, read-back, commit)",
        description="Send a policy table to the robot over its link in windowed chunks, read it back, "
        "and commit it: the robot walks it from the next gait cycle. Writes nothing on this machine.",
        examples=["bipedq upload --port /dev/ttyUSB0 runs/flat/table.bin",
                  "bipedq upload --port socket://127.0.0.1:5530 --table runs/flat/table.bin   # a HIL rig"])
    add_link_arguments(p)
    add_table_argument(p, help="the table written by `bipedq train`: a run folder DIR or its DIR/table.bin")
    p.add_argument("--window", type=int, metavar="N", help="chunks in flight (default: what the firmware offers)")
    p.add_argument("--timeout", type=float, default=1.0, metavar="S", help="seconds to wait for each answer")
    p.add_argument("--retries", type=int, default=5, help="retries of a request that got no answer")
    p.set_defaults(func=run)


def load_table(path: Path):
    """(bytes, decoded header) of a table file or a run folder's table.bin, refusing a missing,
    corrupt or foreign one clearly."""
    from bipedq.evaluate import table_path
    from bipedq.tablefile import read_table_file

    path = table_path(path)
    table = read_table_file(path)  # validates magic, hashes, dimensions, CRC
    return path.read_bytes(), table


def check_fits(info, table, data: bytes, path: Path) -> None:
    """The firmware must be built from the same robot profile and have room for the table."""
    from bipedq.errors import UserError

    if info.profile_hash != table.profile_hash:
        raise UserError(f"{path} was built for robot profile 0x{table.profile_hash:08X} but the firmware has "
                        f"0x{info.profile_hash:08X}: rebuild and flash the firmware, or retrain, from the same "
                        "protocol/robot_profile.toml")
    if len(data) > info.table_capacity:
        raise UserError(f"{path} is {len(data)} bytes; the firmware's table slot holds {info.table_capacity}")


def run(args) -> int:
    import time
    import zlib

    from rich.progress import BarColumn, DownloadColumn, Progress, TimeRemainingColumn, TransferSpeedColumn

    from bipedq.errors import UserError
    from bipedq.hil import wait_active
    from bipedq.link.client import RobotLink
    from bipedq import options

    options.at_least("--baud", args.baud, 1)          # before the link opens
    options.at_least("--window", args.window, 1, "chunk")
    options.above("--timeout", args.timeout, 0, "seconds")
    options.at_least("--retries", args.retries, 0)
    data, table = load_table(args.table)
    with RobotLink(args.port, baud=args.baud, timeout_s=args.timeout, retries=args.retries) as link:
        info = link.hello()
        check_fits(info, table, data, args.table)
        if info.active_generation >= table.generation:
            raise UserError(f"{args.table} has generation {table.generation}, not newer than the robot's active "
                            f"generation {info.active_generation}: export it with a higher generation")
        t0 = time.monotonic()
        with Progress("[progress.description]{task.description}", BarColumn(), DownloadColumn(),
                      TransferSpeedColumn(), TimeRemainingColumn()) as bar:
            task = bar.add_task(f"upload gen {table.generation}", total=len(data))
            ack = link.upload_table(data, window=args.window,
                                    progress=lambda sent, total: bar.update(task, completed=sent, total=total))
        seconds = time.monotonic() - t0
        status = wait_active(link, ack.active_generation)
    crc = zlib.crc32(data)
    if status.active_generation != table.generation or status.active_crc32 != crc:
        raise UserError(f"the robot reports generation {status.active_generation} (CRC-32 0x{status.active_crc32:08X}) "
                        f"in force after the commit, not {table.generation} (0x{crc:08X})")
    print(f"uploaded {len(data)} bytes in {seconds:.1f} s ({len(data) / max(seconds, 1e-6) / 1000:.1f} kB/s), "
          f"verified by read-back and committed: generation {ack.active_generation} is active "
          f"(CRC-32 0x{crc:08X})")
    return 0
