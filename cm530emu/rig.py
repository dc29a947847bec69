"""The emulated CM-530 in its own process, with the virtual robot on its servo bus.

The board and the robot live in one process: the bus is sim2d's VirtualRobot.feed(), called
when each byte's stop bit is out on the emulated USART1, so the walk is lock-stepped in emulated
time (one goal SYNC_WRITE = one control period of the model) and nothing on the bus depends on
the host's load. The host link is a tty path (the HIL rig's pty) or a TCP port (a pyserial
socket:// URL). Killing the process is a power cut: the flash file keeps what the FPEC had done.

    board = EmulatedCm530(host="tcp:0", flash_file=..., terrain="flat", seed=0)
    board.start(); board.url -> "socket://127.0.0.1:PORT"; board.distance_after(k); board.kill()

It also serves as HilRig's firmware and robot at once (host/bipedq/hil.py, `--firmware cm530-emu`).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
import traceback
from pathlib import Path

from . import paths as emu_paths

READY_TIMEOUT_S = 60.0


def _child(conn, image_path: str, flash_file: str, host: str, terrain: str, seed: int, robot_params,
           hse_starts: bool, realtime: bool, profile: bool) -> None:
    try:
        from sim2d.virtual_robot import VirtualRobot

        from .board import Board
        from .hostlink import TcpServer, TtyEndpoint

        if host.startswith("tcp:"):
            endpoint = TcpServer(int(host[4:]))
            url = endpoint.url
        else:
            endpoint = TtyEndpoint(host)
            url = host
        kwargs = {} if robot_params is None else {"robot": robot_params}
        robot = VirtualRobot("loop://", terrain=terrain, seed=seed, **kwargs)
        distance_m: list[float] = []
        robot.on_period.append(lambda r: distance_m.append(float(r.distance_m)))
        board = Board(Path(image_path).read_bytes(), Path(flash_file), robot=robot, pc_link=endpoint,
                      hse_starts=hse_starts, realtime=realtime)
        budget = None
        if profile:
            from .budget import StepBudget
            budget = StepBudget(board, emu_paths.cm530_elf(Path(image_path)))
    except Exception as e:  # tell the parent why
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    conn.send(("ready", url))
    calls = [0]
    stopping = [False]

    def serve() -> bool:
        calls[0] += 1
        if calls[0] % 16 or not conn.poll():
            return False
        cmd, *arg = conn.recv()
        if cmd == "distance_after":
            k = min(arg[0], len(distance_m))
            conn.send(distance_m[k - 1] if k > 0 else 0.0)
        elif cmd == "silence":
            robot.silence(arg[0])
            conn.send(True)
        elif cmd == "stats":
            conn.send(_stats(board, budget))
        elif cmd == "stop":
            conn.send(True)
            stopping[0] = True
        return stopping[0]

    try:
        board.run_forever(serve)
        return
    except Exception as e:  # the emulator refused something: say what, then stop as a board would
        from .machine import EmulationError
        detail = f"{type(e).__name__}: {e}"
        if not isinstance(e, EmulationError) or os.environ.get("CM530EMU_TRACE"):
            detail += "\n" + traceback.format_exc()
        try:
            conn.send(("stopped", detail))
        except OSError:
            pass
        with open(Path(flash_file).with_suffix(".stopped.txt"), "w") as f:
            f.write(detail + "\n")


def _stats(board, budget) -> dict:
    s = board.stats
    out = {"seconds": board.seconds(), "instructions": board.m.instr, "blocks": s.blocks,
           "interrupts": s.interrupts, "sleep_s": s.sleep_ticks / 576e6, "spin_s": s.spin_ticks / 576e6,
           "stall_s": s.stall_ticks / 576e6, "fpec_ops": len(board.fpec.ops), "bus": vars(board.bus).copy(),
           "hclk_hz": board.m.hclk_hz, "host_overruns": board.usart3.overruns,
           "bootloader_intact": board.bootloader_intact()}
    if budget is not None:
        out["budget"] = budget.summary()
    return out


class EmulatedCm530:
    """The emulated board as a process: start() powers it on, kill() cuts the power."""

    kind = "cm530-emu"

    def __init__(self, host: str, flash_file: Path, terrain: str = "flat", seed: int = 0, robot_params=None,
                 image: Path | None = None, hse_starts: bool = True, realtime: bool = False,
                 profile: bool = False, workdir: Path | None = None):
        self.image = Path(image or emu_paths.cm530_bin())
        if not self.image.is_file():
            raise FileNotFoundError(f"{self.image} is not built: run `make -C firmware -f pio.mk build`")
        self.host = host
        self.flash_file = Path(flash_file)
        self.workdir = Path(workdir or self.flash_file.parent)
        self.args = (terrain, seed, robot_params, hse_starts, realtime, profile)
        self.process = None
        self._conn = None
        self.url: str | None = None
        self.boots = 0

    def start(self) -> None:
        terrain, seed, robot_params, hse_starts, realtime, profile = self.args
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_child, daemon=True,
                                   args=(child, str(self.image), str(self.flash_file), self.host, terrain, seed,
                                         robot_params, hse_starts, realtime, profile))
        self.process.start()
        self.boots += 1
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not self._conn.poll(0.05):
            if not self.process.is_alive() or time.monotonic() > deadline:
                self.kill()
                raise RuntimeError(f"the emulated CM-530 did not start (exit code {self.process.exitcode})")
        status, detail = self._conn.recv()
        if status != "ready":
            self.kill()
            raise RuntimeError(f"the emulated CM-530 failed to start: {detail}")
        self.url = detail

    def _ask(self, *cmd, timeout_s: float = 10.0):
        self.check_alive()
        self._conn.send(cmd)
        if not self._conn.poll(timeout_s):
            raise RuntimeError(f"the emulated CM-530 did not answer {cmd[0]!r}")
        reply = self._conn.recv()
        if isinstance(reply, tuple) and reply and reply[0] == "stopped":
            raise RuntimeError(f"the emulated CM-530 stopped: {reply[1]}")
        return reply

    # the robot side (HilRig's VirtualRobotProcess interface)
    def distance_after(self, periods: int) -> float:
        return self._ask("distance_after", periods)

    def silence(self, device_id: int) -> None:
        self._ask("silence", device_id)

    def stats(self) -> dict:
        return self._ask("stats")

    # the firmware side (HilRig's Firmware interface)
    def stopped_reason(self) -> str | None:
        """Why the emulator stopped the run (an unmodelled access, a bootloader write...), if it did."""
        if self._conn is not None and self._conn.poll():
            reply = self._conn.recv()
            if isinstance(reply, tuple) and reply and reply[0] == "stopped":
                return reply[1]
        note = self.flash_file.with_suffix(".stopped.txt")
        return note.read_text() if note.exists() else None

    def check_alive(self) -> None:
        if self.process is None or not self.process.is_alive():
            raise RuntimeError(f"the emulated CM-530 stopped: {self.stopped_reason() or 'process exited'}")

    def kill(self) -> None:
        """SIGKILL: a power cut. The memory-mapped flash file keeps every completed operation."""
        if self.process is not None and self.process.is_alive():
            os.kill(self.process.pid, signal.SIGKILL)
            self.process.join(10)

    def close(self) -> None:
        if self.process is not None and self.process.is_alive():
            try:
                self._ask("stop", timeout_s=3)
            except (RuntimeError, OSError, EOFError):
                pass
            self.process.join(3)
        self.kill()
