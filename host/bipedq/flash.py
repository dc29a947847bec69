"""Flash a CM-530 through the ROBOTIS bootloader over a serial port.

The ROBOTIS bootloader (first 12 KB of the STM32F103RE's flash) is a text dialogue on the PC
link at 57,600 baud, as the e-manual describes it for embedded C with RoboPlus Terminal
(docs/hardware.md has the sources):

1. hold `#` on the link while the board resets: the bootloader echoes and prints its banner;
2. `L` (load), Enter: it answers that it is ready to receive;
3. the raw binary (linked at 0x08003000), after which it reports success and a checksum;
4. `GO`, Enter: it jumps to the application.

Every way this goes wrong on real hardware gets its own error (users report boards that never
answer, dropped characters, and loads that end silently): NoAnswer, NotBootloader, WrongBoard,
LoadRefused, ShortWrite, NoCompletion, ChecksumMismatch, and BadImage before anything is sent.
"""
from __future__ import annotations

import re
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from bipedq.errors import UserError

BOOTLOADER_BAUD = 57600
APP_BASE = 0x0800_3000          # application start after the 12 KB bootloader
FLASH_END = 0x0808_0000         # STM32F103RE: 512 KB of flash
RAM_BASE, RAM_END = 0x2000_0000, 0x2001_0000   # 64 KB SRAM
MAX_IMAGE_BYTES = FLASH_END - APP_BASE

ENTER_KEY = b"#"
ENTER_INTERVAL_S = 0.02         # '#' every 20 ms: a reset window is a few hundred ms
LOAD_COMMAND = b"L\r\n"         # RoboPlus Terminal sends 0x0d 0x0a for Enter
GO_COMMAND = b"GO\r\n"
WRITE_CHUNK = 256               # bytes per write(); keeps the progress bar moving

# What the bootloader prints, matched loosely (case-insensitive, any framing around it).
BANNER = re.compile(rb"boot\s*loader", re.I)
BOARD_NAME = re.compile(rb"\b(CM-?\d{2,4}|OpenCM[\d.]*)", re.I)
EXPECTED_BOARD = b"CM-530"
READY = re.compile(rb"ready|receiv|download", re.I)
SUCCESS = re.compile(rb"success", re.I)
CHECKSUM = re.compile(rb"checksum\s*[:=]?\s*(?:0x)?([0-9a-f]+)", re.I)
FAILURE = re.compile(rb"fail|error", re.I)


class FlashError(UserError):
    """Flashing failed; the message says at which step and what to try."""


class BadImage(FlashError):
    """The file is not a CM-530 application binary."""


class NoAnswer(FlashError):
    """Nothing at all came back while entering the bootloader."""


class NotBootloader(FlashError):
    """Bytes came back, but not the bootloader's banner."""


class WrongBoard(FlashError):
    """The bootloader answered, naming a different board."""


class LoadRefused(FlashError):
    """The bootloader did not answer the load command."""


class ShortWrite(FlashError):
    """The port took fewer bytes than the image."""


class NoCompletion(FlashError):
    """The image was sent but the bootloader never reported success."""


class ChecksumMismatch(FlashError):
    """The bootloader's checksum differs from the image's."""


@dataclass(frozen=True)
class FlashResult:
    image_bytes: int
    checksum: int           # sum of the image bytes mod 256, as the bootloader reports it
    banner: str
    seconds: float


def image_checksum(image: bytes) -> int:
    """The byte sum mod 256 the bootloader prints after a load."""
    return sum(image) & 0xFF


def check_image(image: bytes, name: str = "image") -> None:
    """Refuse what is not a raw binary linked at APP_BASE, before touching the board."""
    if not image:
        raise BadImage(f"{name} is empty")
    if image[:4] == b"\x7fELF":
        raise BadImage(f"{name} is an ELF file; flash the raw .bin (arm-none-eabi-objcopy -O binary)")
    if image[:1] == b":" and all(c in b"0123456789ABCDEFabcdef:\r\n" for c in image[:64]):
        raise BadImage(f"{name} is Intel HEX; flash the raw .bin")
    if len(image) > MAX_IMAGE_BYTES:
        raise BadImage(f"{name} is {len(image)} bytes; the CM-530 application area holds {MAX_IMAGE_BYTES}")
    if len(image) < 8:
        raise BadImage(f"{name} is {len(image)} bytes: too short for a vector table")
    stack_top, reset = struct.unpack_from("<II", image, 0)
    if not RAM_BASE < stack_top <= RAM_END:
        raise BadImage(f"{name}: initial stack pointer 0x{stack_top:08x} is not in the CM-530's RAM "
                       f"(0x{RAM_BASE:08x}..0x{RAM_END:08x}); is this a CM-530 build?")
    if not APP_BASE <= (reset & ~1) < APP_BASE + len(image):
        raise BadImage(f"{name}: reset vector 0x{reset:08x} is not inside the image at 0x{APP_BASE:08x}; "
                       "the application must be linked after the ROBOTIS bootloader")


class _Reader:
    """Accumulates what the board sends, with deadlines."""

    def __init__(self, port):
        self.port = port
        self.seen = bytearray()

    def poll(self) -> bytes:
        data = self.port.read(self.port.in_waiting or 1)
        self.seen += data
        return data

    def wait_for(self, pattern: re.Pattern, timeout_s: float, start: int = 0) -> re.Match | None:
        deadline = time.monotonic() + timeout_s
        while True:
            m = pattern.search(self.seen, start)
            if m:
                return m
            if time.monotonic() > deadline:
                return None
            self.poll()


def _printable(data: bytes, limit: int = 60) -> str:
    text = data.replace(b"#", b"").strip()[:limit]
    return text.decode("ascii", "backslashreplace") or repr(bytes(data[:limit]))


def enter_bootloader(reader: _Reader, timeout_s: float) -> str:
    """Send '#' until the banner shows (the user resets the board meanwhile); return it."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        reader.port.write(ENTER_KEY)
        t_next = time.monotonic() + ENTER_INTERVAL_S
        while time.monotonic() < t_next:
            reader.poll()
        m = BANNER.search(reader.seen)
        if m:
            # Let the rest of the banner line (board name, version) arrive.
            reader.wait_for(re.compile(rb"\n"), 0.2, m.end())
            line_end = reader.seen.find(b"\n", m.end())
            banner = bytes(reader.seen[: line_end if line_end >= 0 else len(reader.seen)])
            _check_board(banner)
            return _printable(banner)
    if not reader.seen:
        raise NoAnswer(f"no answer on {reader.port.name} within {timeout_s:.0f} s: is the CM-530 powered, "
                       "the cable in, and did you press its reset button while this was running?")
    if not reader.seen.replace(b"#", b""):
        raise NotBootloader(f"the board only echoed '#' for {timeout_s:.0f} s and never printed the bootloader "
                            "banner: press reset (or power-cycle it) while `bipedq flash` is waiting")
    raise NotBootloader(f"the board answered {_printable(bytes(reader.seen))!r}, not the ROBOTIS bootloader "
                        "banner: is it running its application? Press reset while `bipedq flash` is waiting")


def _board_key(name: bytes) -> bytes:
    return name.upper().replace(b"-", b"")


def _check_board(banner: bytes) -> None:
    names = BOARD_NAME.findall(banner)
    if names and not any(_board_key(n) == _board_key(EXPECTED_BOARD) for n in names):
        raise WrongBoard(f"the bootloader names the board {names[0].decode()!r}, not a CM-530: "
                         "this firmware is built for the CM-530's STM32F103RE")


def _drain(reader: _Reader, quiet_s: float = 0.1) -> None:
    """Wait until the board stops echoing our '#' keys."""
    t_quiet = time.monotonic() + quiet_s
    while time.monotonic() < t_quiet:
        if reader.poll():
            t_quiet = time.monotonic() + quiet_s


def send_image(port, image: bytes, progress: Callable[[int, int], None] | None) -> None:
    sent = 0
    while sent < len(image):
        chunk = image[sent: sent + WRITE_CHUNK]
        n = port.write(chunk)
        if n is None:
            n = len(chunk)
        if n != len(chunk):
            raise ShortWrite(f"the port took {sent + n} of {len(image)} bytes; the board holds a partial image "
                             "and will not run it: flash again")
        sent += n
        if progress:
            progress(sent, len(image))
    port.flush()


def flash_image(port, image: bytes, *, enter_timeout_s: float = 15.0, ready_timeout_s: float = 3.0,
                done_timeout_s: float | None = None, run: bool = True,
                progress: Callable[[int, int], None] | None = None) -> FlashResult:
    """The whole dialogue on an open port (pyserial-like: read/write/in_waiting/flush/name)."""
    check_image(image)
    t0 = time.monotonic()
    reader = _Reader(port)
    banner = enter_bootloader(reader, enter_timeout_s)
    _drain(reader)
    mark = len(reader.seen)
    port.write(LOAD_COMMAND)
    if not reader.wait_for(READY, ready_timeout_s, mark):
        raise LoadRefused(f"the bootloader did not answer the load command within {ready_timeout_s:.0f} s "
                          f"(got {_printable(bytes(reader.seen[mark:]))!r})")
    _drain(reader, 0.05)
    mark = len(reader.seen)
    send_image(port, image, progress)
    # 10 bits per byte on the wire, plus flash programming time, plus a margin.
    done_timeout_s = done_timeout_s or 5.0 + len(image) * 10 / BOOTLOADER_BAUD
    done = reader.wait_for(re.compile(SUCCESS.pattern + rb"|" + FAILURE.pattern, re.I), done_timeout_s, mark)
    if not done:
        raise NoCompletion(f"sent {len(image)} bytes but the bootloader did not report success within "
                           f"{done_timeout_s:.0f} s: bytes were probably dropped; flash again")
    if FAILURE.search(done.group(0)):
        raise NoCompletion(f"the bootloader reported {_printable(bytes(reader.seen[mark:]))!r}")
    reader.wait_for(re.compile(rb"\n"), 0.3, done.end())
    expected = image_checksum(image)
    m = CHECKSUM.search(reader.seen, mark)
    if m:
        reported = int(m.group(1), 16)
        if reported != expected:
            raise ChecksumMismatch(f"the bootloader's checksum is 0x{reported:02x}, the image's 0x{expected:02x}: "
                                   "bytes were corrupted on the way; flash again")
    if run:
        port.write(GO_COMMAND)
        port.flush()
    return FlashResult(len(image), expected, banner, time.monotonic() - t0)


def elf_to_binary(path: Path) -> bytes:
    """The raw image of an ELF (what PlatformIO may hand an upload command), by objcopy."""
    import shutil
    import subprocess
    import tempfile

    objcopy = shutil.which("arm-none-eabi-objcopy")
    if not objcopy:
        raise BadImage(f"{path} is an ELF file and arm-none-eabi-objcopy is not installed to turn it into "
                       "the raw .bin: run `make setup`, or flash firmware.bin")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "image.bin"
        done = subprocess.run([objcopy, "-O", "binary", str(path), str(out)], capture_output=True, text=True)
        if done.returncode != 0:
            raise BadImage(f"arm-none-eabi-objcopy could not convert {path}: {done.stderr.strip()}")
        return out.read_bytes()


def load_image(path: Path) -> bytes:
    """The raw image of the file at path (an ELF converted), checked as check_image does."""
    path = Path(path)
    if path.is_dir():
        raise BadImage(f"{path} is a folder: give the firmware's .bin (firmware/.pio/build/cm530/firmware.bin)")
    if not path.is_file():
        raise BadImage(f"{path}: no such file (build it with `make -C firmware -f pio.mk build`)")
    image = path.read_bytes()
    if image[:4] == b"\x7fELF":
        image = elf_to_binary(path)
    check_image(image, str(path))
    return image


def flash_file(url: str, path: Path, ready: Callable[[], None] | None = None, **kwargs) -> FlashResult:
    """Open the port (any pyserial URL) and flash the binary at path. `ready()` is called once
    the file is read and checked and the port is open, before the dialogue begins: the moment
    to ask the user to press reset (not before: a missing file or port is said first)."""
    import serial

    image = load_image(path)
    try:
        port = serial.serial_for_url(url, baudrate=BOOTLOADER_BAUD, timeout=0.02, write_timeout=5.0)
    except (serial.SerialException, ValueError) as e:
        raise FlashError(f"cannot open {url}: {e}") from None
    try:
        if ready is not None:
            ready()
        return flash_image(port, image, **kwargs)
    except serial.SerialTimeoutException:
        raise ShortWrite(f"writing to {url} timed out: the port stopped taking bytes") from None
    finally:
        port.close()
