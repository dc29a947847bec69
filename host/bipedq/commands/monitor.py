"""`bipedq monitor --port URL`: live telemetry (forces, ZMP on the foot grid, state, action, timing)."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    from bipedq.commands import add_command, add_link_arguments
    p = add_command(
        sub, "monitor", help="show live telemetry from the robot; --plot, --record FILE.csv",
        description="Show the robot's telemetry live: foot forces, the ZMP on the foot grid, state, "
        "action and cycle timing, until it stops or you press Ctrl-C. With --record, writes every "
        "frame to a CSV file.",
        examples=["bipedq monitor --port /dev/ttyUSB0",
                  "bipedq monitor --port /dev/ttyUSB0 --plot --record walk.csv   # plus a live ZMP trace",
                  "bipedq monitor --port socket://127.0.0.1:5530 --listen --frames 200 --quiet --record walk.csv"])
    add_link_arguments(p)
    p.add_argument("--divider", type=int, default=1, metavar="N",
                   help="one telemetry frame every N control cycles (0: leave the robot's setting)")
    p.add_argument("--plot", action="store_true", help="also open a live matplotlib view of the ZMP trace")
    p.add_argument("--record", type=Path, metavar="FILE", help="write every frame to FILE as CSV")
    p.add_argument("--frames", type=int, metavar="N", help="stop after N frames")
    p.add_argument("--seconds", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--listen", action="store_true",
                   help="send nothing; only decode the telemetry already flowing on the port")
    p.add_argument("--quiet", action="store_true", help="no terminal view (with --record)")
    p.add_argument("--silence", type=float, default=5.0, metavar="S",
                   help="stop when no telemetry arrives for S seconds")
    p.set_defaults(func=run)


def run(args) -> int:
    from bipedq.errors import UserError
    from bipedq import options
    from bipedq.monitor import Recorder, monitor

    if not 0 <= args.divider <= 255:
        raise UserError(f"--divider must be 0..255, not {args.divider}")
    options.at_least("--baud", args.baud, 1)          # all before the port opens
    options.at_least("--frames", args.frames, 1)
    options.above("--seconds", args.seconds, 0)
    options.above("--silence", args.silence, 0, "seconds")
    if args.record:
        Recorder.check(args.record)     # a file it cannot write: say so now, not once connected
    show = dict(divider=args.divider or 1, record=args.record, plot=args.plot, live=not args.quiet,
                max_frames=args.frames, duration_s=args.seconds)
    if args.listen:
        stats = _listen(args, show)
    else:
        from bipedq.link.client import RobotLink

        with RobotLink(args.port, baud=args.baud) as link:
            link.hello()
            if args.divider:
                link.set_telemetry(args.divider)
            stats = monitor(link.telemetry(timeout_s=args.silence), **show)
    print(f"{stats.frames} frames ({stats.missed} missed); worst cycle "
          f"{stats.max_cycle_us} us, worst compute {stats.max_compute_us} us"
          + (f"; recorded to {args.record}" if args.record else ""))
    if stats.frames == 0:
        raise UserError(f"no telemetry from {args.port} within {args.silence:g} s: is the robot walking "
                        "(telemetry is sent per control cycle)?")
    return 0


def _listen(args, show):
    import serial

    from bipedq.errors import UserError
    from bipedq.monitor import listen, monitor

    try:
        port = serial.serial_for_url(args.port, baudrate=args.baud, timeout=0.05)
    except (serial.SerialException, ValueError) as e:
        raise UserError(f"cannot open {args.port}: {e}") from None
    with port:
        return monitor(listen(port, args.silence), **show)
