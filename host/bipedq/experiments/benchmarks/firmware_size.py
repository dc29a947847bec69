"""Firmware flash and static RAM per board, and the qemu_stm32vl stack high-water mark (stack painting in QEMU).

Sizes come from the built images (`make -C firmware -f pio.mk build`): flash = vectors + code +
constants + initial .data; static RAM = .data + .bss. The stack is measured, not estimated: the
qemu_stm32vl startup fills the free stack with a known word (STM32F1_STACK_PAINT), the image is
booted in QEMU and exercised over its host link (hello, ping, a whole table upload with read-back,
stand and walk modes with telemetry on), then QEMU's monitor dumps RAM (`pmemsave`) and the
lowest overwritten word gives the deepest stack reached.

    bipedq bench firmware_size                                  sizes and stack
    python -m bipedq.experiments.benchmarks.firmware_size --sizes-only      sizes only (make test)
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from bipedq import paths

BOARDS = ("native", "qemu_stm32vl", "cm530")
STACK_PAINT = 0xC5AC5AC5  # firmware/boards/stm32f1/stm32f1.h STM32F1_STACK_PAINT
QEMU_RAM_BASE = 0x20000000
QEMU_RAM_BYTES = 8 * 1024
# Sections counted as flash and as static RAM (the local platforms' size regexps agree).
FLASH_SECTIONS = {".isr_vector", ".text", ".rodata", ".ARM.exidx", ".data", ".init", ".fini", ".eh_frame"}
RAM_SECTIONS = {".data", ".bss"}
PTY_LINE = re.compile(r"char device redirected to (/dev/pts/\d+) \(label (\w+)\)")


# ---- sizes ---------------------------------------------------------------------------------

@dataclass
class BoardSize:
    board: str
    image: Path
    flash_bytes: int
    ram_static_bytes: int
    flash_region_bytes: int | None  # the board's application flash, None for native
    ram_region_bytes: int | None


def image_path(board: str) -> Path:
    if board == "native":
        return paths.NATIVE_FIRMWARE
    return paths.PIO_BUILD / board / "firmware.elf"


def _sections(image: Path, size_tool: str) -> dict[str, int]:
    """Section name -> bytes, from `size -A -d` (System V format)."""
    out = subprocess.run([size_tool, "-A", "-d", str(image)], check=True, capture_output=True, text=True).stdout
    sections = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            sections[parts[0]] = int(parts[1])
    return sections


def _board_regions(board: str) -> tuple[int | None, int | None]:
    manifest = paths.FIRMWARE / "platforms" / "boards" / f"{board}.json"
    if not manifest.is_file():
        return None, None
    upload = json.loads(manifest.read_text())["upload"]
    return upload["maximum_size"], upload["maximum_ram_size"]


def board_size(board: str) -> BoardSize | None:
    """Sizes of one built board, None when its image is not built."""
    image = image_path(board)
    if not image.is_file():
        return None
    sections = _sections(image, "size" if board == "native" else "arm-none-eabi-size")
    flash_region, ram_region = _board_regions(board)
    return BoardSize(board, image,
                     flash_bytes=sum(v for k, v in sections.items() if k in FLASH_SECTIONS),
                     ram_static_bytes=_ram_static_bytes(sections),
                     flash_region_bytes=flash_region, ram_region_bytes=ram_region)


def _ram_static_bytes(sections: dict[str, int]) -> int:
    """.data + .bss (and the like): RAM taken before the stack."""
    return sum(v for k, v in sections.items() if k in RAM_SECTIONS)


def largest_ram_symbols(elf: Path, count: int = 5) -> list[tuple[str, int]]:
    """The biggest .data/.bss objects of an ARM image (name, bytes)."""
    out = subprocess.run(["arm-none-eabi-nm", "-S", "--size-sort", "-r", str(elf)], check=True,
                         capture_output=True, text=True).stdout
    found = []
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2].lower() in ("b", "d"):
            found.append((parts[3], int(parts[1], 16)))
    return found[:count]


def _percent(used: int, region: int | None) -> str:
    return f"{100.0 * used / region:5.1f}%" if region else "     -"


def print_size_report() -> int:
    """One line per board; returns 1 when a board is not built."""
    print(f"{'board':<14}{'flash B':>10}{'of':>10}{'':>8}{'static RAM B':>14}{'of':>8}{'':>8}")
    missing = 0
    for board in BOARDS:
        s = board_size(board)
        if s is None:
            print(f"{board:<14}  not built ({image_path(board)})")
            missing = 1
            continue
        flash_pct = _percent(s.flash_bytes, s.flash_region_bytes)
        ram_pct = _percent(s.ram_static_bytes, s.ram_region_bytes)
        print(f"{board:<14}{s.flash_bytes:>10}{s.flash_region_bytes or '-':>10}{flash_pct:>8}"
              f"{s.ram_static_bytes:>14}{s.ram_region_bytes or '-':>8}{ram_pct:>8}")
    qemu_elf = image_path("qemu_stm32vl")
    if qemu_elf.is_file() and shutil.which("arm-none-eabi-nm"):
        biggest = ", ".join(f"{name} {size}" for name, size in largest_ram_symbols(qemu_elf))
        print(f"qemu_stm32vl largest RAM objects (bytes): {biggest}")
    return missing


# ---- the image in QEMU ---------------------------------------------------------------------

def elf_symbol(elf: Path, name: str) -> int:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16)
    raise LookupError(f"{elf} has no symbol {name}")


class QemuBoard:
    """The qemu_stm32vl image in QEMU: USART1 and USART2 on ptys QEMU creates (nobody serves
    the bus unless a caller opens `bus_pty`), the table area in `flash_file`, optionally the
    HMP monitor on a unix socket. kill() is a power cut; the flash file survives it."""

    def __init__(self, elf: Path, flash_file: Path, bus_timeout_us: int | None = None,
                 monitor_socket: Path | None = None, boot_timeout_s: float = 20.0):
        if "," in str(flash_file):
            raise ValueError(f"{flash_file}: QEMU's option syntax cannot carry a comma")
        semihosting = f"enable=on,target=native,arg=firmware.elf,arg=--flash,arg={flash_file}"
        if bus_timeout_us:
            semihosting += f",arg=--bus-timeout-us,arg={bus_timeout_us}"
        cmd = ["qemu-system-arm", "-M", "stm32vldiscovery", "-display", "none",
               "-monitor", f"unix:{monitor_socket},server=on,wait=off" if monitor_socket else "none",
               "-semihosting-config", semihosting, "-serial", "pty", "-serial", "pty", "-kernel", str(elf)]
        self.monitor_socket = monitor_socket
        self.log_lines: list[str] = []
        self.process = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                        stderr=subprocess.STDOUT, text=True)
        ptys = self._read_ptys(boot_timeout_s)
        self.host_pty, self.bus_pty = ptys["serial0"], ptys["serial1"]
        # Keep reading QEMU's console (semihosting messages) so a full pipe never blocks it.
        threading.Thread(target=self._drain_console, daemon=True).start()

    def _drain_console(self) -> None:
        for line in self.process.stdout:
            self.log_lines.append(line)

    def _read_ptys(self, timeout_s: float) -> dict[str, str]:
        """QEMU prints one 'char device redirected to /dev/pts/N (label serialK)' per pty."""
        found: dict[str, str] = {}
        deadline = time.monotonic() + timeout_s
        while len(found) < 2:
            line = self.process.stdout.readline()
            if not line:
                self.kill()
                raise RuntimeError(f"QEMU exited before opening its serial ports: {''.join(self.log_lines)}")
            self.log_lines.append(line)
            m = PTY_LINE.search(line)
            if m:
                found[m.group(2)] = m.group(1)
            if time.monotonic() > deadline:
                self.kill()
                raise RuntimeError("QEMU did not report its serial ptys")
        return found

    def monitor(self, command: str, timeout_s: float = 10.0) -> str:
        """One HMP command; returns its output (up to the next prompt)."""
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(timeout_s)
            s.connect(str(self.monitor_socket))
            self._read_until_prompt(s)
            s.sendall(command.encode() + b"\n")
            return self._read_until_prompt(s)

    @staticmethod
    def _read_until_prompt(s: socket.socket) -> str:
        data = b""
        while not data.rstrip().endswith(b"(qemu)"):
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
        return data.decode(errors="replace")

    def dump_ram(self, out: Path) -> bytes:
        self.monitor(f'pmemsave 0x{QEMU_RAM_BASE:08x} {QEMU_RAM_BYTES} "{out}"')
        return out.read_bytes()

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(10)

    def __enter__(self) -> "QemuBoard":
        return self

    def __exit__(self, *exc) -> None:
        self.kill()


def stack_high_water_bytes(ram: bytes, elf: Path) -> tuple[int, int]:
    """(deepest stack use, stack region size) from a RAM dump: the first word above the stack
    limit that no longer holds the paint is as deep as the stack ever went."""
    limit = elf_symbol(elf, "__stack_limit") - QEMU_RAM_BASE
    top = elf_symbol(elf, "_estack") - QEMU_RAM_BASE
    paint = STACK_PAINT.to_bytes(4, "little")
    offset = limit
    while offset < top and ram[offset:offset + 4] == paint:
        offset += 4
    return top - offset, top - limit


def example_table(generation: int = 1, seed: int = 0) -> bytes:
    """A valid DAQ table file (random Q values and action biases) for exercising the image."""
    import numpy as np

    from bipedq import tablefile
    from bipedq_core import profile as P

    rng = np.random.default_rng(seed)
    phases, states = len(P.GAIT_PHASE_CYCLES), P.STATE_STATE_COUNT
    actions, elements = len(P.ACTIONS_NAMES), len(P.ELEMENTS_NAMES)
    for _ in range(5):
        table = tablefile.PolicyTable(
            q=rng.normal(0.0, 1.0, (1, phases, states, actions)),
            bias_mean_cdeg=rng.integers(-300, 300, (1, phases, actions, elements)).astype(float),
            bias_var=np.full((1, phases, actions, elements), 4.0),
            ktl_q=None, generation=generation)
        try:
            return tablefile.encode_table(table)
        except tablefile.QuantisationError:
            continue  # a near-tie that quantising would break: draw again
    raise RuntimeError("could not draw a quantisable random table")


def exercise(board: QemuBoard, table: bytes) -> dict[str, float]:
    """Drive the image through what uses the most stack: the link, a table upload and read-back,
    stand and walk with telemetry (the bus is silent, so the robot faults to SAFE)."""
    from bipedq_core import messages as M
    from bipedq.link.client import LinkError, RobotLink, table_generation

    figures = {}
    with RobotLink(board.host_pty, timeout_s=1.0, retries=10) as link:
        link.hello()
        link.ping(1)
        t0 = time.perf_counter()
        link.upload_table(table)
        figures["upload_s"] = time.perf_counter() - t0
        deadline = time.monotonic() + 5.0  # in force from the next control-cycle boundary
        while link.table_status().active_generation != table_generation(table):
            if time.monotonic() > deadline:
                raise RuntimeError("the committed table never came in force")
            time.sleep(0.02)
        if link.read_table(M.TableReadSource.ACTIVE, len(table)) != table:
            raise RuntimeError("the table read back from the image differs from the one uploaded")
        link.set_telemetry(1)
        for mode in (M.Mode.STAND, M.Mode.WALK):
            try:
                link.set_mode(mode)
            except LinkError:
                pass  # refused (silent foot boards): the request path ran all the same
            time.sleep(0.3)
        link.set_telemetry(0)
        time.sleep(0.2)  # let the last telemetry frames drain
        first_pong, first_wall = _timed_ping(link)
        time.sleep(2.0)
        last_pong, last_wall = _timed_ping(link)
    # The SysTick clock against the host's: uptime between two pings over host time between them.
    figures["uptime_s"] = (last_pong.uptime_ms - first_pong.uptime_ms) / 1000.0
    figures["wall_s"] = last_wall - first_wall
    return figures


def _timed_ping(link):
    """A PONG and the host time halfway through its round trip (when the firmware stamped it)."""
    sent = time.monotonic()
    pong = link.ping()
    return pong, (sent + time.monotonic()) / 2.0


@dataclass
class StackMeasurement:
    used_bytes: int          # deepest stack reached
    region_bytes: int        # RAM between the end of .bss and the top of RAM
    static_bytes: int        # .data + .bss
    table_bytes: int
    figures: dict


def measure_stack_in_qemu(elf: Path) -> StackMeasurement:
    """Boot, exercise (see exercise()), dump RAM, read the paint back."""
    with tempfile.TemporaryDirectory(prefix="bipedq-stack-") as tmp:
        tmp_path = Path(tmp)
        with QemuBoard(elf, tmp_path / "flash.bin", bus_timeout_us=2000,
                       monitor_socket=tmp_path / "monitor.sock") as board:
            table = example_table()
            figures = exercise(board, table)
            ram = board.dump_ram(tmp_path / "ram.bin")
    used, region = stack_high_water_bytes(ram, elf)
    static = _ram_static_bytes(_sections(elf, "arm-none-eabi-size"))
    return StackMeasurement(used, region, static, len(table), figures)


def measure_stack(elf: Path) -> int:
    if not shutil.which("qemu-system-arm"):
        print("stack: qemu-system-arm is not installed (make setup)")
        return 1
    m = measure_stack_in_qemu(elf)
    total = m.static_bytes + m.used_bytes
    print(f"qemu_stm32vl stack high-water: {m.used_bytes} B of {m.region_bytes} B free for the stack "
          f"(static {m.static_bytes} B + stack {m.used_bytes} B = {total} B of {QEMU_RAM_BYTES} B RAM, "
          f"{QEMU_RAM_BYTES - total} B never touched)")
    print(f"qemu_stm32vl table upload of {m.table_bytes} B with read-back and commit: {m.figures['upload_s']:.2f} s "
          f"(QEMU does not pace bytes at the baud rate)")
    print(f"qemu_stm32vl SysTick clock: {m.figures['uptime_s']:.3f} s of uptime over {m.figures['wall_s']:.3f} s "
          f"of host time")
    return 0


def run(args) -> int:
    status = print_size_report()
    elf = image_path("qemu_stm32vl")
    if not getattr(args, "sizes_only", False):
        if elf.is_file():
            status |= measure_stack(elf)
        else:
            print(f"stack: {elf} is not built (make -C firmware -f pio.mk build)")
            status = 1
    return status


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").strip().splitlines()[0])
    parser.add_argument("--sizes-only", action="store_true", help="skip the QEMU stack measurement")
    parser.add_argument("--quick", action="store_true", help="accepted for `bipedq bench` parity")
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
