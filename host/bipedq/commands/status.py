"""`bipedq status --port URL`: who the firmware is, the table in force, the link's health."""
from __future__ import annotations


def register(sub) -> None:
    from bipedq.commands import add_command, add_link_arguments
    p = add_command(
        sub, "status", help="show the firmware, its table and the link counters",
        description="Ask the robot who its firmware is (version, board, schema and robot profile), "
        "which table is in force, and the link's health counters; prints one fact a line. Writes nothing.",
        examples=["bipedq status --port /dev/ttyUSB0",
                  "bipedq status --port socket://127.0.0.1:5530    # a HIL rig or the emulated CM-530"])
    add_link_arguments(p)
    p.set_defaults(func=run)


def describe(info, table, pong) -> list[str]:
    """The status report, one fact per line."""
    from bipedq_core import messages as M
    from bipedq_core import profile as P

    try:
        board = M.Board(info.board).name.lower()
    except ValueError:
        board = f"unknown ({info.board})"
    profile = "matches" if info.profile_hash == P.PROFILE_HASH else f"DIFFERS from this checkout's 0x{P.PROFILE_HASH:08X}"
    state = M.TableState(table.state).name.lower() if table.state in M.TableState._value2member_map_ else table.state
    lines = [
        f"firmware   {info.fw_major}.{info.fw_minor}.{info.fw_patch} on {board}",
        f"schema     0x{info.schema_hash:08X} (matches)",
        f"profile    0x{info.profile_hash:08X} ({profile})",
        f"table      generation {table.active_generation}, {table.active_length} bytes, "
        f"CRC-32 0x{table.active_crc32:08X}" if table.active_generation else "table      none in force",
        f"slot       {info.table_capacity} bytes; window {info.rx_window} chunks of <= {info.max_payload} B payload",
        f"transfer   {state}" + (f": generation {table.pending_generation}, {table.next_offset}/"
                                 f"{table.pending_length} bytes" if table.state else ""),
        f"link       up {pong.uptime_ms / 1000:.1f} s, {pong.rx_frames} good frames, {pong.rx_errors} dropped",
    ]
    return lines


def run(args) -> int:
    from bipedq.link.client import RobotLink
    from bipedq import options

    options.at_least("--baud", args.baud, 1)
    with RobotLink(args.port, baud=args.baud) as link:
        info = link.hello()
        table = link.table_status()
        pong = link.ping()
    print("\n".join(describe(info, table, pong)))
    return 0
