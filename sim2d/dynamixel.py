"""Dynamixel Protocol 1.0 framing, pure and byte-fed (no ports, no threads).

Instruction packet: FF FF id len instr params... checksum, len = len(params) + 2,
checksum = ~(id + len + instr + sum(params)) & 0xFF (ROBOTIS e-manual, Protocol 1.0).
Status packet: FF FF id len error params... checksum.
"""
from __future__ import annotations

from dataclasses import dataclass

PING, READ, WRITE, REG_WRITE, ACTION, RESET, SYNC_WRITE = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x83
BROADCAST_ID = 0xFE
# status error bits
ERR_VOLTAGE, ERR_ANGLE, ERR_OVERHEAT, ERR_RANGE, ERR_CHECKSUM, ERR_OVERLOAD, ERR_INSTRUCTION = (
    0x01, 0x02, 0x04, 0x08, 0x10, 0x20, 0x40)
MAX_PARAMS = 250


def checksum(body: bytes | bytearray) -> int:
    """~(sum of id, len, instr/error and params) & 0xFF."""
    return (~sum(body)) & 0xFF


def instruction_packet(dxl_id: int, instr: int, params: bytes = b"") -> bytes:
    body = bytes([dxl_id, len(params) + 2, instr]) + bytes(params)
    return b"\xff\xff" + body + bytes([checksum(body)])


def status_packet(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    return instruction_packet(dxl_id, error, params)  # same layout, error in the instr slot


@dataclass(frozen=True)
class Packet:
    dxl_id: int
    instr: int
    params: bytes


class PacketParser:
    """Feed bytes, get whole packets. A bad checksum drops the frame's first byte and rescans,
    so a packet that follows a truncated one is still found; counts what it threw away."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.bad_checksums = 0
        self.dropped_bytes = 0

    def feed(self, data: bytes) -> list[Packet]:
        self.buf += data
        out: list[Packet] = []
        while True:
            pkt = self._next()
            if pkt is None:
                return out
            out.append(pkt)

    def reset(self) -> None:
        """Forget a partial packet (the bus went quiet in the middle of one)."""
        self.dropped_bytes += len(self.buf)
        self.buf.clear()

    @property
    def pending(self) -> bool:
        return bool(self.buf)

    def _next(self) -> Packet | None:
        buf = self.buf
        while True:
            start = buf.find(b"\xff\xff")
            if start < 0:
                keep = 1 if buf[-1:] == b"\xff" else 0  # a header may be split across reads
                self.dropped_bytes += len(buf) - keep
                del buf[:len(buf) - keep]
                return None
            if start:
                self.dropped_bytes += start
                del buf[:start]
            # FF FF FF ...: the id can't be 0xFF, so skip one header byte
            if len(buf) >= 3 and buf[2] == 0xFF:
                del buf[0]
                self.dropped_bytes += 1
                continue
            if len(buf) < 4:
                return None
            length = buf[3]
            if length < 2:
                del buf[0]
                self.dropped_bytes += 1
                continue
            end = 4 + length
            if len(buf) < end:
                return None
            body = bytes(buf[2:end - 1])
            if checksum(body) != buf[end - 1]:
                self.bad_checksums += 1
                del buf[0]
                self.dropped_bytes += 1
                continue
            del buf[:end]
            return Packet(body[0], body[2], body[3:])
