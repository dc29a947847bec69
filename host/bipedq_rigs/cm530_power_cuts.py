"""Power cuts at FPEC operations of an upload, replayed from one recorded upload.

Record the FPEC operations of one upload (Fpec.ops) and the flash before it; the flash after a
cut during operation k is then operations 0..k-1 applied and k torn, exactly what the FPEC
model's cut_at=k leaves (hil_tests/test_cm530_emu.py checks both agree). Each cut point is a
boot of the image on that flash and a TABLE_STATUS through the real host client.
"""
from __future__ import annotations

import zlib
from pathlib import Path

from cm530emu.board import FLASH_BASE
from cm530emu.peripherals import PAGE_BYTES


def flash_at_cut(before: bytes, ops, k: int) -> bytes:
    img = bytearray(before)
    for op in ops[:k]:
        o = op.addr - FLASH_BASE
        if op.kind == "erase":
            img[o:o + PAGE_BYTES] = b"\xff" * PAGE_BYTES
        elif int.from_bytes(img[o:o + 2], "little") == 0xFFFF or op.value == 0:
            img[o:o + 2] = op.value.to_bytes(2, "little")
    op, o = ops[k], ops[k].addr - FLASH_BASE
    if op.kind == "erase":
        img[o:o + PAGE_BYTES // 2] = b"\xff" * (PAGE_BYTES // 2)   # torn: half erased
    else:
        old = int.from_bytes(img[o:o + 2], "little")
        img[o:o + 2] = (old & (op.value | 0xFF00)).to_bytes(2, "little")  # torn: low byte only
    return bytes(img)


def sweep_points(ops, stride: int) -> list[int]:
    """Every erase, the first and last half-word of each page, the commit record's 12
    half-words, and every stride-th operation (stride 1: all of them)."""
    points = set()
    for i, op in enumerate(ops):
        page_edge = op.kind == "program" and op.addr % PAGE_BYTES in (0, PAGE_BYTES - 2)
        if op.kind == "erase" or page_edge or i >= len(ops) - 12 or i % stride == 0:
            points.add(i)
    return sorted(points)


def table_in_force(image: bytes, flash: Path, name: str = "sweep"):
    """Boot on flash; the firmware's TABLE_STATUS (its own CRC-32 of the slot in force)."""
    from bipedq.link.client import RobotLink

    from cm530emu import inprocess
    from cm530emu.board import Board
    from cm530emu.hostlink import QueueEndpoint
    board = Board(image, flash, pc_link=QueueEndpoint())
    try:
        board.run_for(0.03)
        with RobotLink(inprocess.register(name, board), timeout_s=2.0, retries=5) as link:
            return link.table_status()
    finally:
        board.close()


def check_cut(status, tables: dict[int, bytes], k: int, n_ops: int, old_generation: int) -> int:
    """The generation in force after a cut during op k; AssertionError on a mix or an early switch."""
    g = status.active_generation
    assert g in tables, f"cut at FPEC op {k}: generation {g} in force"
    assert status.active_length == len(tables[g]) and status.active_crc32 == zlib.crc32(tables[g]), \
        f"cut at FPEC op {k}: the table in force is not generation {g}'s, complete"
    # The record's checked 20 bytes end at its 10th half-word (ops[-3]); its last word is
    # reserved, so a cut there may already find the new table, complete.
    if k < n_ops - 2:
        assert g == old_generation, f"cut at FPEC op {k} of {n_ops}: the new table in force before its record"
    return g
