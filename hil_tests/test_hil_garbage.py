"""Garbage and silence: 1 MB of random bytes on the host link does not stop the firmware answering
a ping promptly, and a servo or foot board that stops answering brings SAFE mode with its fault
bit in telemetry."""
from __future__ import annotations

import fcntl
import random
import struct
import termios
import time

import pytest

from hil_support import random_table_bytes

from bipedq_core import messages as M
from bipedq_rigs.rig import FaultRig

# Safety limits, not figures: a prompt answer takes about 0.4 ms native and 2-3 ms in QEMU (the
# test prints it, and `bipedq bench protocol` measures the link); what must never happen is an
# answer that waits for the garbage to time out or never comes.
PING_BOUND_S = {"native": 1.0, "qemu": 2.0}
# The megabyte on both. QEMU's emulated USART takes about 20 kB/s, so its megabyte
# costs about 50 s of the test run: the price of proving it on the cross-compiled image.
GARBAGE_BYTES = {"native": 1 << 20, "qemu": 1 << 20}


def bytes_waiting(fd: int) -> int:
    return struct.unpack("i", fcntl.ioctl(fd, termios.TIOCINQ, b"\0\0\0\0"))[0]


def test_ping_is_answered_promptly_after_garbage_on_the_link(firmware, capsys):
    garbage = random.Random(11).randbytes(GARBAGE_BYTES[firmware])
    with FaultRig(firmware) as rig, rig.link(timeout_s=1.0) as link:
        link.hello()
        before = link.ping().rx_errors
        t0 = time.monotonic()
        rig.inject_garbage(garbage + b"\x00")  # the delimiter ends the last garbage frame
        deadline = time.monotonic() + 120
        while bytes_waiting(rig.firmware_pty.slave) and time.monotonic() < deadline:
            time.sleep(0.005)
        swallow_s = time.monotonic() - t0
        t1 = time.monotonic()
        pong = link.ping()
        ping_s = time.monotonic() - t1
    with capsys.disabled():
        print(f"\n{firmware}: {len(garbage) >> 10} kB of garbage taken in {swallow_s:.2f} s, {pong.rx_errors - before} frames "
              f"dropped; the next ping answered in {1000 * ping_s:.1f} ms")
    assert pong.rx_errors > before, "the firmware did not count the garbage as bad frames"
    assert ping_s < PING_BOUND_S[firmware]


@pytest.mark.parametrize("device, fault", [
    (5, M.Fault.SERVO_SILENT),
    (111, M.Fault.FOOT_RIGHT_SILENT),
    (112, M.Fault.FOOT_LEFT_SILENT),
])
def test_a_silent_device_brings_safe_mode_and_a_fault_in_telemetry(firmware, device, fault):
    with FaultRig(firmware) as rig, rig.link(timeout_s=1.0) as link:
        link.upload_table(random_table_bytes(1))
        link.set_telemetry(1)
        link.set_mode(M.Mode.WALK)
        frames = link.telemetry(timeout_s=5)
        for t in frames:
            if t.mode == M.Mode.WALK and t.cycle > 3:
                break
        assert t.mode == M.Mode.WALK and not t.faults & fault
        rig.robot.silence(device)
        seen = []
        for t in frames:
            seen.append(t)
            if t.mode == M.Mode.SAFE and t.faults & fault:
                break
            assert len(seen) < 300, f"no SAFE mode with {fault.name} within 300 cycles of silencing {device}"
        assert t.mode == M.Mode.SAFE and t.faults & fault
