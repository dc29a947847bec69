"""An in-process fake firmware for the client tests: the link semantics of docs/protocol.md
(replies echo seq; chunks written only at next_offset; resume on an identical BEGIN; COMMIT
verifies the CRC-32), served on a localhost socket with optional frame loss and duplication."""
from __future__ import annotations

import socket
import threading
import zlib
from dataclasses import dataclass, field
from typing import Callable

from bipedq_core import messages as M
from bipedq_core.framing import Framer, Received, encode_frame


@dataclass
class Transfer:
    length: int
    crc32: int
    generation: int
    data: bytearray
    next_offset: int = 0


@dataclass
class FakeRobot:
    schema_hash: int = M.SCHEMA_HASH
    capacity: int = 70000
    rx_window: int = 2
    # fault(direction, seq, msg) -> "drop", "dup" or None; direction "rx" (host->robot) or "tx"
    fault: Callable[[str, int, M.Message], str | None] = lambda direction, seq, msg: None
    silent: bool = False
    active: bytes = b""
    active_generation: int = 0
    transfer: Transfer | None = None
    log: list = field(default_factory=list)  # (seq, msg) of every request handled
    mode: int = M.Mode.IDLE

    def __post_init__(self) -> None:
        self._server = socket.create_server(("127.0.0.1", 0))
        self.url = f"socket://127.0.0.1:{self._server.getsockname()[1]}"
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()
        self._tx_seq = 0

    def close(self) -> None:
        self._server.close()

    # ---- transport ----

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self._server.accept()
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with conn:
                framer = Framer()
                while True:
                    try:
                        data = conn.recv(4096)
                    except OSError:
                        break
                    if not data:
                        break
                    for event in framer.feed(data):
                        if isinstance(event, Received):
                            self._receive(conn, event.seq, event.msg)

    def _receive(self, conn, seq: int, msg: M.Message) -> None:
        verdict = self.fault("rx", seq, msg)
        if verdict == "drop" or self.silent:
            return
        for _ in range(2 if verdict == "dup" else 1):
            self.log.append((seq, msg))
            for reply_seq, reply in self.handle(seq, msg):
                tx = self.fault("tx", reply_seq, reply)
                if tx != "drop":
                    conn.sendall(encode_frame(reply, reply_seq) * (2 if tx == "dup" else 1))

    def send_telemetry(self, n: int):
        out = []
        for i in range(n):
            self._tx_seq = (self._tx_seq + 1) & 0xFF
            out.append((self._tx_seq, M.Telemetry(cycle=i, mode=self.mode, state=40)))
        return out

    # ---- the link semantics ----

    def ack(self, status: int) -> M.TableAck:
        t = self.transfer
        return M.TableAck(table_id=1, next_offset=t.next_offset if t else 0, status=status,
                          active_generation=self.active_generation)

    def handle(self, seq: int, msg: M.Message):
        if isinstance(msg, M.Hello):
            return [(seq, M.Info(fw_major=0, fw_minor=1, board=M.Board.NATIVE, schema_hash=self.schema_hash,
                                 table_capacity=self.capacity, active_generation=self.active_generation,
                                 active_crc32=zlib.crc32(self.active), max_payload=M.MAX_PAYLOAD,
                                 rx_window=self.rx_window))]
        if isinstance(msg, M.Ping):
            return [(seq, M.Pong(token=msg.token))]
        if isinstance(msg, M.SetMode):
            if msg.mode == M.Mode.WALK and not self.active:
                return [(seq, M.Error(code=M.Err.NO_TABLE, about_id=msg.MSG_ID, detail=msg.mode))]
            self.mode = msg.mode
            return [(seq, M.ModeState(mode=msg.mode))]
        if isinstance(msg, M.SetTelemetry):
            return self.send_telemetry(msg.divider)  # no reply, but a burst of telemetry
        if isinstance(msg, M.TableBegin):
            return [(seq, self.begin(msg))]
        if isinstance(msg, M.TableChunk):
            return [(seq, self.chunk(msg))]
        if isinstance(msg, M.TableCommit):
            return [(seq, self.commit(msg))]
        if isinstance(msg, M.TableAbort):
            self.transfer = None
            return [(seq, self.ack(M.Err.OK))]
        if isinstance(msg, M.TableStatusRequest):
            t = self.transfer
            return [(seq, M.TableStatus(active_generation=self.active_generation, active_length=len(self.active),
                                        active_crc32=zlib.crc32(self.active) if self.active else 0,
                                        state=M.TableState.RECEIVING if t else M.TableState.NONE,
                                        pending_generation=t.generation if t else 0,
                                        pending_length=t.length if t else 0, pending_crc32=t.crc32 if t else 0,
                                        next_offset=t.next_offset if t else 0))]
        if isinstance(msg, M.TableRead):
            return [(seq, self.read(msg))]
        return [(seq, M.Error(code=M.Err.UNKNOWN_MESSAGE, about_id=msg.MSG_ID))]

    def begin(self, msg: M.TableBegin) -> M.TableAck:
        if msg.table_id != 1:
            return self.ack(M.Err.BAD_TABLE_ID)
        if msg.length > self.capacity:
            return self.ack(M.Err.TABLE_TOO_LARGE)
        if msg.generation <= self.active_generation:
            return self.ack(M.Err.STALE_GENERATION)
        t = self.transfer
        if t and (t.length, t.crc32, t.generation) == (msg.length, msg.crc32, msg.generation):
            return self.ack(M.Err.OK)  # resume
        self.transfer = Transfer(msg.length, msg.crc32, msg.generation, bytearray(msg.length))
        return self.ack(M.Err.OK)

    def chunk(self, msg: M.TableChunk) -> M.TableAck:
        t = self.transfer
        if t is None:
            return self.ack(M.Err.NO_TRANSFER)
        if msg.offset + len(msg.data) > t.length:
            return self.ack(M.Err.BAD_OFFSET)
        if msg.offset == t.next_offset:
            t.data[msg.offset:msg.offset + len(msg.data)] = msg.data
            t.next_offset += len(msg.data)
        return self.ack(M.Err.OK)  # duplicates and gaps are acked with next_offset

    def commit(self, msg: M.TableCommit) -> M.TableAck:
        t = self.transfer
        if t is None:
            return self.ack(M.Err.NO_TRANSFER)
        if t.next_offset < t.length:
            return self.ack(M.Err.INCOMPLETE)
        if msg.crc32 != t.crc32 or zlib.crc32(t.data) != t.crc32:
            return self.ack(M.Err.CRC_MISMATCH)
        self.active, self.active_generation, self.transfer = bytes(t.data), t.generation, None
        return self.ack(M.Err.OK)

    def read(self, msg: M.TableRead):
        if msg.source == M.TableReadSource.PENDING:
            src = bytes(self.transfer.data[:self.transfer.next_offset]) if self.transfer else b""
        else:
            src = self.active
        if msg.offset + msg.length > len(src):
            return M.Error(code=M.Err.BAD_OFFSET, about_id=msg.MSG_ID, detail=msg.offset)
        return M.TableData(source=msg.source, offset=msg.offset, data=src[msg.offset:msg.offset + msg.length])
