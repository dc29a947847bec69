"""bipedq flash against a simulated ROBOTIS bootloader on a real pty.

The simulator plays the board's side of the dialogue in docs/hardware.md: the running
application until the user "presses reset" (after a few '#'), then the bootloader banner,
`L` -> ready, the raw image until the line goes idle, success + checksum, `GO` -> run.
Each misbehaviour a real board shows has a switch, and each must give its own error.

No test sleeps to let the simulator catch up: it sets an event when it has the whole image
(`loaded`) and when it runs it (`running`), and the tests wait for (or check) those. The timeouts given to
flash are short only where the error under test is that timeout running out; the others are
generous safety limits, not speed figures.
"""
from __future__ import annotations

import os
import struct
import threading
import time
import tty

import pytest

from bipedq import flash
from bipedq.cli import main

SAFETY_S = 30.0  # a limit on waits that should end at once: it only bounds a hung test
# The timeouts that end the dialogue when the error under test is that one running out.
RUNS_OUT = {"enter": 0.6, "ready": 0.5, "done": 0.8}


def cm530_image(n_bytes: int = 3000) -> bytes:
    """A plausible application: vector table (SP in RAM, reset vector in the image), then code."""
    head = struct.pack("<II", 0x2001_0000, flash.APP_BASE + 0x101)
    body = bytes((i * 7 + 3) & 0xFF for i in range(n_bytes - len(head)))
    return head + body


class SimBootloader(threading.Thread):
    """The CM-530 side of the link, on the master end of a pty."""

    def __init__(self, board="CM-530", behaviour="ok", hashes_before_reset=5):
        super().__init__(daemon=True)
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.slave_fd = slave  # kept open so the master never sees EIO between opens
        self.path = os.ttyname(slave)
        self.board, self.behaviour = board, behaviour
        self.hashes_before_reset = hashes_before_reset
        self.received = bytearray()
        self.loaded = threading.Event()   # success reported: `received` is the whole image
        self.running = threading.Event()  # GO received: the application runs
        self.stop = False
        self.start()

    @property
    def ran(self) -> bool:
        return self.running.is_set()

    def say(self, text: bytes) -> None:
        os.write(self.master, text)

    def read(self, timeout_s=0.05) -> bytes:
        import select
        r, _, _ = select.select([self.master], [], [], timeout_s)
        return os.read(self.master, 4096) if r else b""

    def run(self) -> None:
        b = self.behaviour
        hashes, state, line = 0, "app", b""
        last_rx = time.monotonic()
        while not self.stop:
            data = self.read()
            if b == "silent":
                continue
            if state == "app":
                hashes += data.count(b"#")
                if data and b == "app_only":
                    self.say(b"{[CM-530:1.1977]}\r\n")
                elif hashes >= self.hashes_before_reset and b != "echo_only":
                    state = "boot"
                    self.say(b"\r\n" + self.board.encode() + b" Boot Loader V1.41\r\n")
                elif data and b == "echo_only":
                    self.say(data)
            elif state == "boot":
                if data.strip(b"#"):
                    line += data.strip(b"#")
                    if line.endswith(b"\n"):
                        if line.strip().upper() == b"L" and b != "no_ready":
                            self.say(b"Ready to receive...\r\n")
                            state, last_rx = "load", time.monotonic()
                        line = b""
                elif data:
                    self.say(data)  # the bootloader echoes the '#' keys
            elif state == "load":
                if data:
                    self.received += data
                    last_rx = time.monotonic()
                elif self.received and time.monotonic() - last_rx > 0.15 and b != "no_completion":
                    got = bytes(self.received)
                    if b == "corrupt":
                        got = got[:-1] + bytes([got[-1] ^ 0x40])
                    self.loaded.set()
                    self.say(b"\r\nSuccess. Checksum: %02X\r\n" % flash.image_checksum(got))
                    state = "done"
            elif state == "done":
                line += data
                if b"GO" in line:
                    self.running.set()
                    self.say(b"\r\nGO\r\n")
                    state = "run"

    def close(self):
        self.stop = True
        self.join(1)
        os.close(self.master)
        os.close(self.slave_fd)


@pytest.fixture
def make_sim():
    sims = []

    def make(**kw):
        sims.append(SimBootloader(**kw))
        return sims[-1]

    yield make
    for s in sims:
        s.close()


def test_flash_loads_the_whole_image_and_runs_it(make_sim):
    sim = make_sim()
    image = cm530_image()
    seen = []
    import serial
    port = serial.serial_for_url(sim.path, baudrate=57600, timeout=0.02)
    try:
        result = flash.flash_image(port, image, enter_timeout_s=SAFETY_S, progress=lambda s, t: seen.append((s, t)))
    finally:
        port.close()
    assert sim.running.wait(SAFETY_S), "the simulated board never got GO"
    assert bytes(sim.received) == image
    assert result.checksum == flash.image_checksum(image)
    assert "CM-530" in result.banner
    assert seen[-1] == (len(image), len(image))


def test_cli_flashes_a_file_on_a_pty(make_sim, tmp_path, capsys):
    sim = make_sim()
    path = tmp_path / "firmware.bin"
    path.write_bytes(cm530_image(1000))
    assert main(["flash", "--port", sim.path, str(path), "--wait", str(SAFETY_S)]) == 0
    assert "flashed 1000 bytes" in capsys.readouterr().out
    assert sim.loaded.is_set()
    assert bytes(sim.received) == path.read_bytes()


@pytest.mark.parametrize("behaviour, board, error, words, runs_out", [
    ("silent", "CM-530", flash.NoAnswer, "no answer", "enter"),
    ("app_only", "CM-530", flash.NotBootloader, "not the ROBOTIS bootloader", "enter"),
    ("echo_only", "CM-530", flash.NotBootloader, "only echoed", "enter"),
    ("ok", "CM-510", flash.WrongBoard, "CM-510", None),
    ("no_ready", "CM-530", flash.LoadRefused, "load command", "ready"),
    ("no_completion", "CM-530", flash.NoCompletion, "did not report success", "done"),
    ("corrupt", "CM-530", flash.ChecksumMismatch, "checksum", None),
])
def test_each_failure_has_its_own_error(make_sim, behaviour, board, error, words, runs_out):
    import serial
    sim = make_sim(behaviour=behaviour, board=board)
    timeouts = {f"{stage}_timeout_s": RUNS_OUT[stage] if stage == runs_out else SAFETY_S for stage in RUNS_OUT}
    port = serial.serial_for_url(sim.path, baudrate=57600, timeout=0.02)
    try:
        with pytest.raises(error, match=words):
            flash.flash_image(port, cm530_image(600), **timeouts)
    finally:
        port.close()
    assert not sim.ran


class ShortPort:
    """A port whose driver stops taking bytes part-way (a pulled USB cable)."""
    name = "short"

    def __init__(self, sim_port, limit):
        self.inner, self.limit, self.written = sim_port, limit, 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def write(self, data):
        if self.written > 200:  # past the dialogue: the image itself
            n = max(0, min(len(data), self.limit - self.written))
        else:
            n = len(data)
        self.written += n
        return self.inner.write(data[:n]) if n else 0


def test_short_write_is_reported(make_sim):
    import serial
    sim = make_sim()
    port = ShortPort(serial.serial_for_url(sim.path, baudrate=57600, timeout=0.02), limit=900)
    try:
        with pytest.raises(flash.ShortWrite, match="partial image"):
            flash.flash_image(port, cm530_image(3000), enter_timeout_s=SAFETY_S)
    finally:
        port.inner.close()


@pytest.mark.parametrize("image, words", [
    (b"", "empty"),
    (b"\x7fELF" + bytes(100), "ELF"),
    (b":100000000C9434000C9434000C9434000C943400B8\r\n" * 3, "Intel HEX"),
    (struct.pack("<II", 0x2000_2000, 0x0800_0101) + bytes(100), "linked after the ROBOTIS bootloader"),
    (struct.pack("<II", 0x1000_0000, 0x0800_3101) + bytes(100), "stack pointer"),
    (cm530_image(flash.MAX_IMAGE_BYTES + 2), "application area"),
])
def test_bad_images_are_refused_before_the_board_is_touched(image, words):
    with pytest.raises(flash.BadImage, match=words):
        flash.check_image(image)


def test_missing_file_is_one_clear_line(tmp_path, capsys):
    assert main(["flash", "--port", "loop://", str(tmp_path / "nope.bin")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_an_elf_is_turned_into_its_raw_image(make_sim, tmp_path):
    """PlatformIO may pass the ELF to the upload command: flash sends the bytes objcopy makes."""
    from bipedq import paths

    elf = paths.PIO_BUILD / "cm530" / "firmware.elf"
    if not elf.is_file():
        pytest.skip(f"{elf} is not built")
    sim = make_sim()
    image = flash.elf_to_binary(elf)
    flash.check_image(image)  # a real CM-530 build passes the vector-table checks
    assert flash.flash_file(sim.path, elf, enter_timeout_s=SAFETY_S, done_timeout_s=SAFETY_S).image_bytes == len(image)
    assert sim.running.wait(SAFETY_S), "the simulated board never got GO"
    assert bytes(sim.received) == image
