"""`bipedq flash --port URL FIRMWARE.bin`: flash a CM-530 through the ROBOTIS bootloader."""
from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    from bipedq.commands import add_command, add_link_arguments
    p = add_command(
        sub, "flash", help="flash firmware onto a CM-530 through the ROBOTIS bootloader",
        description="Load a firmware image into a CM-530's flash through the ROBOTIS bootloader "
        "(press the board's reset button when asked), then start it. Writes nothing on this machine.",
        examples=["bipedq flash --port /dev/ttyUSB0 firmware/.pio/build/cm530/firmware.bin",
                  "bipedq flash --port /dev/ttyUSB0 firmware/.pio/build/cm530/firmware.bin --wait 30 --no-run"])
    add_link_arguments(p, baud=False)
    p.add_argument("firmware", type=Path, help="raw binary linked at 0x08003000 (firmware/.pio/build/cm530/firmware.bin)")
    p.add_argument("--wait", type=float, default=15.0, metavar="S",
                   help="seconds to keep sending '#' while you press the board's reset button")
    p.add_argument("--no-run", action="store_true", help="do not send GO after loading")
    p.set_defaults(func=run)


def run(args) -> int:
    from rich.progress import BarColumn, DownloadColumn, Progress, TransferSpeedColumn

    from bipedq import options
    from bipedq.flash import flash_file

    options.above("--wait", args.wait, 0, "seconds")
    bar = Progress("[progress.description]{task.description}", BarColumn(), DownloadColumn(),
                   TransferSpeedColumn())
    task = bar.add_task("sending", total=None)

    def ready() -> None:    # the file is checked and the port open: now the user presses reset
        print(f"flashing {args.firmware} through {args.port}: press the CM-530's reset button now "
              f"(waiting up to {args.wait:g} s)", flush=True)
        bar.start()

    try:
        result = flash_file(args.port, args.firmware, ready=ready, enter_timeout_s=args.wait,
                            run=not args.no_run,
                            progress=lambda sent, total: bar.update(task, completed=sent, total=total))
    finally:
        if bar.live.is_started:     # (stop() prints a line even when it never started)
            bar.stop()
    print(f"flashed {result.image_bytes} bytes (checksum 0x{result.checksum:02x}) in {result.seconds:.1f} s; "
          f"bootloader: {result.banner}" + ("" if args.no_run else "; running"))
    return 0
