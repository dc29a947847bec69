"""Serve the emulated CM-530 on a TCP port, so the host tools talk to it as to the real board:

    python -m cm530emu --flash /tmp/cm530-flash.bin --port 5530 [--terrain flat] [--realtime]
    bipedq status --port socket://127.0.0.1:5530
    bipedq upload DIR --port socket://127.0.0.1:5530

The servo bus is sim2d's virtual robot (lock-stepped). Ctrl-C stops it (a power cut: the flash
file keeps every completed FPEC operation). Exit status 1 with the reason when the emulator
stops the run (an unmodelled access, a write to the bootloader, ...).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .paths import cm530_bin


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cm530emu", description=__doc__.splitlines()[0])
    ap.add_argument("--image", type=Path, default=cm530_bin(), help="firmware.bin (default: the cm530 build)")
    ap.add_argument("--flash", type=Path, required=True, help="the chip's 512 KB flash file (created if missing)")
    ap.add_argument("--port", type=int, default=0, help="TCP port of the PC link (USART3); 0 picks one")
    ap.add_argument("--radio-port", type=int, help="TCP port of the Bluetooth link (UART5), if wanted")
    ap.add_argument("--terrain", default="flat", choices=["flat", "uphill", "downhill", "seesaw"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-hse", action="store_true", help="a crystal that never starts (HSI fallback)")
    ap.add_argument("--realtime", action="store_true", help="idle time follows wall time (a real board's pace)")
    args = ap.parse_args(argv)
    if not args.image.is_file():
        print(f"{args.image} is not built: run `make -C firmware -f pio.mk build`", file=sys.stderr)
        return 2
    from sim2d.virtual_robot import VirtualRobot

    from .board import Board
    from .hostlink import TcpServer
    from .machine import EmulationError

    pc = TcpServer(args.port)
    radio = TcpServer(args.radio_port) if args.radio_port is not None else None
    robot = VirtualRobot("loop://", terrain=args.terrain, seed=args.seed)
    board = Board(args.image.read_bytes(), args.flash, robot=robot, pc_link=pc, radio_link=radio,
                  hse_starts=not args.no_hse, realtime=args.realtime)
    print(f"CM-530 (emulated) PC link on {pc.url}" + (f", Bluetooth on {radio.url}" if radio else ""), flush=True)
    try:
        board.run_forever()
    except KeyboardInterrupt:
        return 0
    except EmulationError as e:
        print(f"the emulator stopped the run at {board.seconds():.3f} s: {e}", file=sys.stderr)
        return 1
    finally:
        print(f"{board.seconds():.3f} s emulated, {board.m.instr if board.m else 0} instructions, "
              f"{len(board.fpec.ops)} FPEC operations, bootloader intact: {board.bootloader_intact()}",
              file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
