"""Host-link framing, the Python twin of firmware/core/frame.c (spec: docs/protocol.md).

    frame = COBS(header || payload || crc16_le) 0x00
    header = version u8, seq u8, msg_id u8, len u8
    crc16 = CRC-16/CCITT-FALSE over header || payload || crc_extra (u32 little-endian)

`Framer` is pure: feed it bytes, it returns decoded messages and error events and counts
errors, with the same checks in the same order as the C parser (the shared vectors in
protocol/vectors/ pin both). The generated bipedq_core.messages classes are the payload codecs.
"""
from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, field
from typing import Iterator

from bipedq_core import messages as M

HEADER_BYTES = 4
CRC_BYTES = 2
MAX_RAW = HEADER_BYTES + M.MAX_PAYLOAD + CRC_BYTES
# Largest encoded frame without its delimiter (the C parser's wire buffer, BQ_FRAME_MAX_WIRE).
MAX_WIRE = MAX_RAW + MAX_RAW // 254 + 2
CRC16_NAME = "CRC-16/CCITT-FALSE"
CRC32_NAME = "CRC-32/ISO-HDLC"


# ---- Checksums -----------------------------------------------------------------------------

def _crc16_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC16_TABLE = _crc16_table()


def crc16_ccitt_false(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, not reflected, xorout 0); check 0x29B1."""
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC16_TABLE[(crc >> 8) ^ b]
    return crc


def crc_extra_for(msg_id: int) -> int | None:
    """The schema hash folded into a frame's CRC (FROZEN_HASH for hello/info); None if unknown."""
    cls = M.MESSAGES.get(msg_id)
    if cls is None:
        return None
    return M.FROZEN_HASH if cls.FROZEN else M.SCHEMA_HASH


# ---- COBS (Cheshire & Baker 1999) ----------------------------------------------------------

def cobs_encode(data: bytes) -> bytes:
    """COBS without the delimiter. Like the PyPI `cobs` package (and frame.c), a full
    254-byte block that ends the data gets no trailing 0x01 block."""
    out = bytearray()
    block = bytearray()
    block_open = True  # False right after a full block, until another byte arrives
    for b in data:
        block_open = True
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
            continue
        block.append(b)
        if len(block) == 254:
            out.append(0xFF)
            out += block
            block.clear()
            block_open = False
    if block_open:
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes | None:
    """Inverse of cobs_encode; None when data is not valid COBS (zero byte, block past end)."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        i += 1
        if code == 0 or code - 1 > n - i:
            return None
        block = data[i:i + code - 1]
        if 0 in block:
            return None
        out += block
        i += code - 1
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)


# ---- Frames --------------------------------------------------------------------------------

def encode_raw_frame(seq: int, msg_id: int, payload: bytes, *, version: int = M.PROTOCOL_VERSION,
                     crc_extra: int | None = None, length: int | None = None) -> bytes:
    """A frame from its parts; the keyword overrides build the error vectors (bad version,
    wrong schema hash, lying length). Includes the trailing 0x00."""
    if crc_extra is None:
        crc_extra = crc_extra_for(msg_id)
        if crc_extra is None:
            raise ValueError(f"message id 0x{msg_id:02X} is not in the schema")
    header = bytes([version & 0xFF, seq & 0xFF, msg_id & 0xFF, (len(payload) if length is None else length) & 0xFF])
    crc = crc16_ccitt_false(header + payload + struct.pack("<I", crc_extra))
    return cobs_encode(header + payload + struct.pack("<H", crc)) + b"\x00"


def encode_frame(msg: M.Message, seq: int) -> bytes:
    """One message as wire bytes, trailing 0x00 included."""
    payload = msg.pack()
    if len(payload) > M.MAX_PAYLOAD:
        raise ValueError(f"{msg.NAME}: payload of {len(payload)} bytes exceeds {M.MAX_PAYLOAD}")
    return encode_raw_frame(seq, msg.MSG_ID, payload)


class ParseError(enum.IntEnum):
    """Why a frame was dropped; values as bq_parse_result_t, plus BAD_PAYLOAD (host only)."""

    BAD_CRC = 2  # CRC wrong: corruption, or a peer built from another schema
    BAD_COBS = 3  # encoding invalid
    BAD_LENGTH = 4  # header len does not match the bytes received, or too short
    OVERSIZE = 5  # longer than MAX_WIRE; dropped up to the next 0x00
    UNKNOWN_ID = 6  # msg_id not in the schema
    BAD_VERSION = 7  # header version != PROTOCOL_VERSION
    BAD_PAYLOAD = 8  # frame fine, but the payload does not fit its message's layout


@dataclass(frozen=True)
class Received:
    """A good frame and its decoded message."""

    seq: int
    msg: M.Message


@dataclass(frozen=True)
class FrameErrorEvent:
    """A dropped frame."""

    error: ParseError
    detail: str = ""


@dataclass
class FramerCounters:
    frames_ok: int = 0
    errors: dict = field(default_factory=lambda: {e: 0 for e in ParseError})

    @property
    def total_errors(self) -> int:
        return sum(self.errors.values())


class Framer:
    """Byte stream -> Received / FrameErrorEvent, resyncing at every 0x00."""

    def __init__(self) -> None:
        self._wire = bytearray()
        self._overflowed = False
        self.counters = FramerCounters()

    def feed(self, data: bytes) -> list[Received | FrameErrorEvent]:
        """Feed any number of bytes; returns the events they complete, in order."""
        return list(self.iter_feed(data))

    def iter_feed(self, data: bytes) -> Iterator[Received | FrameErrorEvent]:
        start = 0
        while start <= len(data):
            end = data.find(b"\x00", start)
            piece = data[start:] if end < 0 else data[start:end]
            event = self._take(piece)
            if event is not None:
                yield self._count(event)
            if end < 0:
                return
            event = self._delimit()
            if event is not None:
                yield self._count(event)
            start = end + 1

    def _take(self, piece: bytes) -> FrameErrorEvent | None:
        """Buffer non-zero bytes, reporting OVERSIZE once when the frame outgrows MAX_WIRE."""
        if self._overflowed or not piece:
            return None
        room = MAX_WIRE - len(self._wire)
        if len(piece) <= room:
            self._wire += piece
            return None
        self._overflowed = True
        self._wire.clear()
        return FrameErrorEvent(ParseError.OVERSIZE, f"frame longer than {MAX_WIRE} wire bytes")

    def _delimit(self) -> Received | FrameErrorEvent | None:
        wire, overflowed = bytes(self._wire), self._overflowed
        self._wire.clear()
        self._overflowed = False
        if overflowed or not wire:
            return None
        return decode_wire(wire)

    def _count(self, event: Received | FrameErrorEvent) -> Received | FrameErrorEvent:
        if isinstance(event, Received):
            self.counters.frames_ok += 1
        else:
            self.counters.errors[event.error] += 1
        return event


def decode_wire(wire: bytes) -> Received | FrameErrorEvent:
    """One frame's COBS bytes (no delimiter) -> message, with the C parser's check order:
    COBS, length, version, header length, id, CRC; then the payload layout (host only)."""
    raw = cobs_decode(wire)
    if raw is None:
        return FrameErrorEvent(ParseError.BAD_COBS, "not valid COBS")
    if len(raw) < HEADER_BYTES + CRC_BYTES:
        return FrameErrorEvent(ParseError.BAD_LENGTH, f"{len(raw)} bytes is shorter than a header and CRC")
    version, seq, msg_id, length = raw[:HEADER_BYTES]
    if version != M.PROTOCOL_VERSION:
        return FrameErrorEvent(ParseError.BAD_VERSION, f"protocol version {version}, expected {M.PROTOCOL_VERSION}")
    if length > M.MAX_PAYLOAD or len(raw) != HEADER_BYTES + length + CRC_BYTES:
        return FrameErrorEvent(ParseError.BAD_LENGTH, f"header says {length} payload bytes, frame holds "
                                                      f"{len(raw) - HEADER_BYTES - CRC_BYTES}")
    crc_extra = crc_extra_for(msg_id)
    if crc_extra is None:
        return FrameErrorEvent(ParseError.UNKNOWN_ID, f"message id 0x{msg_id:02X} is not in the schema")
    payload = raw[HEADER_BYTES:HEADER_BYTES + length]
    (got,) = struct.unpack_from("<H", raw, HEADER_BYTES + length)
    want = crc16_ccitt_false(raw[:HEADER_BYTES + length] + struct.pack("<I", crc_extra))
    if got != want:
        return FrameErrorEvent(ParseError.BAD_CRC, f"CRC 0x{got:04X}, expected 0x{want:04X}")
    try:
        msg = M.MESSAGES[msg_id].unpack(payload)
    except (ValueError, struct.error) as exc:
        return FrameErrorEvent(ParseError.BAD_PAYLOAD, str(exc))
    return Received(seq, msg)
