"""The qemu_stm32vl image boots in QEMU and serves its host link on USART1: it introduces itself
(board, schema and profile hashes), answers ping, takes a whole table upload that reads back
byte for byte, and still has that table in force after a power cut (QEMU killed) and a reboot
on the same semihosted flash file. USART2, the servo bus, is a pty nobody answers. And the
image, driven through all of that, stays inside the board's 8 KB of RAM with room to spare: the
stack it actually reached (read back from the painted stack) plus its static data."""
from __future__ import annotations

import shutil
import time
import zlib

import pytest

from bipedq import paths
from bipedq.experiments.benchmarks.firmware_size import QEMU_RAM_BYTES, QemuBoard, example_table, measure_stack_in_qemu
from bipedq_core import messages as M
from bipedq_core import profile as P

ELF = paths.QEMU_FIRMWARE_ELF
BUS_TIMEOUT_US = 2000  # the silent bus must not slow the link down: fail fast on it

pytestmark = [
    pytest.mark.skipif(not ELF.is_file(), reason=f"{ELF} is not built: make -C firmware -f pio.mk build"),
    pytest.mark.skipif(shutil.which("qemu-system-arm") is None, reason="qemu-system-arm is not installed"),
]


@pytest.fixture
def flash_file(tmp_path):
    return tmp_path / "flash.bin"


def _link(board: QemuBoard):
    from bipedq.link.client import RobotLink

    return RobotLink(board.host_pty, timeout_s=1.0, retries=10)


def _wait_in_force(link, generation: int, patience_s: float = 5.0) -> None:
    """A committed table takes over at the next control-cycle boundary, not at the ack."""
    deadline = time.monotonic() + patience_s
    while link.table_status().active_generation != generation:
        assert time.monotonic() < deadline, f"generation {generation} committed but never in force"
        time.sleep(0.02)


def test_boot_says_hello_and_answers_ping(flash_file):
    with QemuBoard(ELF, flash_file, bus_timeout_us=BUS_TIMEOUT_US) as board, _link(board) as link:
        info = link.hello()
        assert info.board == M.Board.QEMU_STM32VL
        assert info.schema_hash == M.SCHEMA_HASH
        assert info.profile_hash == P.PROFILE_HASH
        assert info.active_generation == 0  # a blank flash file holds no table
        assert info.table_capacity >= len(example_table())
        pong = link.ping(0xB1BED)
        assert pong.token == 0xB1BED
        # A hello sent while the guest was still booting can reach its USART mid-frame: the
        # parser drops that one and counts it (seen once in five CI runs). Once up, a clean
        # link adds no error.
        assert pong.rx_errors <= 1
        again = link.ping(0xC0FFEE)
        assert again.token == 0xC0FFEE and again.rx_errors == pong.rx_errors
        assert again.rx_frames == pong.rx_frames + 1
    assert flash_file.stat().st_size == 128 * 1024  # created blank: two 64 KB slots


def test_table_upload_reads_back_and_survives_a_power_cut(flash_file):
    table = example_table(generation=7)
    with QemuBoard(ELF, flash_file, bus_timeout_us=BUS_TIMEOUT_US) as board, _link(board) as link:
        ack = link.upload_table(table)  # also reads the pending slot back before committing
        assert ack.status == M.Err.OK
        assert ack.active_generation == 7
        _wait_in_force(link, 7)
        assert link.read_table(M.TableReadSource.ACTIVE, len(table)) == table
    # QemuBoard's exit killed QEMU (SIGKILL): a power cut. Boot again on the same flash file.
    with QemuBoard(ELF, flash_file, bus_timeout_us=BUS_TIMEOUT_US) as board, _link(board) as link:
        info = link.hello()
        assert info.active_generation == 7
        assert info.active_crc32 == zlib.crc32(table)
        assert link.read_table(M.TableReadSource.ACTIVE, len(table)) == table


RAM_HEADROOM_BYTES = 1024  # what a change may still add before the 8 KB board is at risk


def test_static_ram_plus_measured_stack_leaves_headroom_in_8kb():
    m = measure_stack_in_qemu(ELF)
    assert 0 < m.used_bytes < m.region_bytes  # the paint was found, and never fully consumed
    assert m.static_bytes + m.used_bytes <= QEMU_RAM_BYTES - RAM_HEADROOM_BYTES
