"""The host side of the link: a client over any pyserial URL (/dev/ttyUSB0, socket://, loop://).

Requests carry a sequence number the firmware echoes in its reply (docs/protocol.md), so a
reply is matched by seq and type; TELEMETRY and unsolicited ERRORs are set aside for
telemetry() and `faults`. Every request has a timeout and a number of retries; requests are
idempotent on the firmware side, so repeating one after a lost reply is safe.

upload_table() runs the resumable windowed transfer: BEGIN (resumes a matching pending upload),
TABLE_CHUNKs with a window in flight, rewinding to the acked next_offset on a gap or a timeout,
then a read-back of the pending slot, then COMMIT. The chunk (and read) size adapts to the link
(_Pace: AIMD between MIN_CHUNK and MAX_CHUNK, a timeout from the measured round trip), so a
noisy link gets the table through in small frames and a clean one keeps full ones.
"""
from __future__ import annotations

import collections
import secrets
import struct
import time
import zlib
from dataclasses import dataclass
from typing import Callable, Iterator

from bipedq.errors import UserError
from bipedq_core import messages as M
from bipedq.link.framing import Framer, Received, encode_frame

POLICY_TABLE_ID = 1
TABLE_HEADER_BYTES = 32
TABLE_MAGIC = 0x54515142  # "BQQT", as bipedq.tablefile
BUSY_RETRY_S = 0.02  # the firmware answers BUSY until its control cycle switched tables
TELEMETRY_BACKLOG = 4096  # frames kept when nobody reads them (~40 s at 100 Hz)
MIN_CHUNK = 16      # bytes: the smallest chunk (or read) the adaptive transfer shrinks to
CHUNK_GROWTH = 16   # bytes added to the chunk size ... (additive increase)
GROW_AFTER = 4  # ... per this many frames answered in a row
RTO_MIN_S = 0.01    # the shortest retransmission timeout: scheduling jitter on a busy host
MAX_BACKOFF = 2     # the timeout doubles per consecutive timeout up to 4x: losses here are noise, not congestion
VERIFY_REREADS = 2  # times a read-back difference is read again before it counts
WRONG_SLOT_RESTARTS = 1  # uploads started afresh when the written slot itself is wrong (a garbled
                         # chunk that passed the CRC-16 by chance); COMMIT would refuse it anyway
MIN_GOODPUT_BPS = 100  # table bytes/s below which a transfer counts as hopeless ...
TRANSFER_GRACE_S = 30.0  # ... once this much time (plus nbytes / MIN_GOODPUT_BPS) has passed


class LinkError(UserError):
    """The robot did not answer, or answered something unusable."""


class SchemaMismatch(LinkError):
    """The firmware was built from another messages.toml."""


class RobotError(LinkError):
    """The firmware refused a request: .code (messages.Err) and .detail say why."""

    def __init__(self, message: str, code: M.Err | int, detail: int = 0) -> None:
        super().__init__(message)
        self.code = _err(code)
        self.detail = detail


def _err(code: int) -> M.Err | int:
    try:
        return M.Err(code)
    except ValueError:
        return code


def _err_name(code: int) -> str:
    c = _err(code)
    return c.name.lower() if isinstance(c, M.Err) else f"code {code}"


class RobotLink:
    """One connection to the firmware. Use as a context manager, or call close()."""

    def __init__(self, url: str, baud: int = 57600, timeout_s: float = 1.0, retries: int = 5) -> None:
        import serial

        try:
            self._port = serial.serial_for_url(url, baudrate=baud, timeout=0)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkError(f"cannot open the robot link {url}: {exc}") from None
        _no_delay(self._port)
        self.url = url
        self.timeout_s = timeout_s
        self.retries = retries
        self.framer = Framer()
        self.info: M.Info | None = None
        self.faults: collections.deque[M.Error] = collections.deque(maxlen=256)  # unsolicited ERRORs
        self._telemetry: collections.deque[M.Telemetry] = collections.deque(maxlen=TELEMETRY_BACKLOG)
        self._replies: collections.deque[Received] = collections.deque()
        self._seq = 0
        self._rtt = _Pace(timeout_s, retries, 1)  # the round trip of plain requests
        self.transfer_stats: dict[str, TransferStats] = {}  # of the last upload_table or read_table, by phase
        self._write(b"\x00")  # ends any partial frame the robot's parser holds from before

    # ---- lifetime ----

    def close(self) -> None:
        if self._port is not None:
            self._port.close()
            self._port = None

    def __enter__(self) -> RobotLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- bytes ----

    def _write(self, data: bytes) -> None:
        import serial

        try:
            self._port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"writing to {self.url} failed: {exc}") from None

    def _pump(self, wait_s: float) -> None:
        """Read what arrives within wait_s (returns at the first bytes) and sort the frames."""
        import serial

        try:
            self._set_port_timeout(round(max(0.0, min(wait_s, 0.05)), 3))
            data = self._port.read(1)
            if data:
                self._set_port_timeout(0)
                data += self._port.read(4096)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"reading from {self.url} failed: {exc}") from None
        for event in self.framer.feed(data):
            if not isinstance(event, Received):
                continue  # counted in framer.counters; the request's timeout handles the loss
            if isinstance(event.msg, M.Telemetry):
                self._telemetry.append(event.msg)
            elif isinstance(event.msg, M.Error) and event.msg.about_id == 0:
                self.faults.append(event.msg)
            else:
                self._replies.append(event)

    def _set_port_timeout(self, timeout_s: float) -> None:
        if self._port.timeout != timeout_s:  # reconfiguring a real tty costs a system call
            self._port.timeout = timeout_s

    def _next_seq(self) -> int:
        self._seq = self._seq % 255 + 1  # 1..255: seq 0 is left to the robot's unsolicited frames
        return self._seq

    def send(self, msg: M.Message) -> int:
        """Send one message; returns its seq."""
        seq = self._next_seq()
        self._write(encode_frame(msg, seq))
        return seq

    def _take_reply(self, match: Callable[[Received], bool], deadline: float) -> Received | None:
        while True:
            while self._replies:
                r = self._replies.popleft()
                if match(r):
                    return r
                # anything else is a stale reply to an earlier, already retried request
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            self._pump(remaining)

    # ---- requests ----

    def request(self, msg: M.Message, expect: type | tuple[type, ...], timeout_s: float | None = None) -> M.Message:
        """Send msg and return the reply of type expect, retrying on timeouts; an ERROR about
        msg raises RobotError."""
        timeout = self.timeout_s if timeout_s is None else timeout_s
        tries = 0
        for tries, try_s in self._tries(timeout):
            reply = self._request_once(msg, expect, try_s)
            if reply is not None:
                return reply
        raise LinkError(f"no answer to {msg.NAME.upper()} from {self.url} after {tries} tries "
                        f"within {(self.retries + 1) * timeout:g} s: is the robot on and the port right?")

    def _tries(self, timeout_s: float) -> Iterator[tuple[int, float]]:
        """(try number, its timeout) for one request: `retries` + 1 tries of timeout_s, or once
        the link's round trip is measured, as many tries of its retransmission timeout as fit
        in that time, so a lossy but live link is asked again quickly."""
        budget_end = time.monotonic() + (self.retries + 1) * timeout_s
        tries = 0
        while tries <= self.retries or time.monotonic() < budget_end:
            tries += 1
            yield tries, min(timeout_s, self._rtt.rto_s)
            self._rtt.backoff += 1  # reached only when that try timed out

    def _request_once(self, msg: M.Message, expect, timeout: float) -> M.Message | None:
        seq = self.send(msg)

        def match(r: Received) -> bool:
            return r.seq == seq and (isinstance(r.msg, expect) or
                                     (isinstance(r.msg, M.Error) and r.msg.about_id == msg.MSG_ID))

        sent_s = time.monotonic()
        reply = self._take_reply(match, sent_s + timeout)
        if reply is None:
            return None
        self._rtt.answered(time.monotonic() - sent_s)
        if isinstance(reply.msg, M.Error):
            e = reply.msg
            raise RobotError(f"robot refused {msg.NAME.upper()}: {_err_name(e.code)} (detail {e.detail})",
                             e.code, e.detail)
        return reply.msg

    def hello(self) -> M.Info:
        """Who the firmware is; SchemaMismatch when it speaks another schema."""
        info = self.request(M.Hello(), M.Info)
        self.info = info
        if info.schema_hash != M.SCHEMA_HASH:
            raise SchemaMismatch(f"the robot's firmware was built from schema 0x{info.schema_hash:08X}, this host "
                                 f"from 0x{M.SCHEMA_HASH:08X}: flash firmware built from this checkout")
        return info

    def ping(self, token: int | None = None) -> M.Pong:
        token = secrets.randbits(32) if token is None else token
        pong = self.request(M.Ping(token=token), M.Pong)
        if pong.token != token:
            raise LinkError(f"PONG carries token 0x{pong.token:08X}, PING sent 0x{token:08X}")
        return pong

    def set_mode(self, mode: M.Mode | int) -> M.ModeState:
        return self.request(M.SetMode(mode=int(mode)), M.ModeState)

    def set_telemetry(self, divider: int) -> None:
        """One TELEMETRY every `divider` control cycles (0 = off). The firmware sends no reply,
        so a PING follows: once it is answered, the robot has handled the request."""
        if not 0 <= divider <= 255:
            raise LinkError(f"telemetry divider {divider} is outside 0..255")
        self.send(M.SetTelemetry(divider=divider))
        self.ping()

    def table_status(self) -> M.TableStatus:
        return self.request(M.TableStatusRequest(), M.TableStatus)

    def telemetry(self, timeout_s: float | None = None) -> Iterator[M.Telemetry]:
        """TELEMETRY frames as they arrive (oldest first); the iterator ends when none arrived
        for timeout_s (default: the link's timeout)."""
        gap = self.timeout_s if timeout_s is None else timeout_s
        while True:
            deadline = time.monotonic() + gap
            while not self._telemetry:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return
                self._pump(remaining)
            yield self._telemetry.popleft()

    # ---- table transfer ----

    def _table_ack(self, msg: M.Message) -> M.TableAck:
        """A table request whose TABLE_ACK must be ok; BUSY is waited out within the retries."""
        for _ in range(self.retries + 1):
            ack = self.request(msg, M.TableAck)
            if ack.status != M.Err.BUSY:
                break
            time.sleep(BUSY_RETRY_S)
        if ack.status != M.Err.OK:
            raise RobotError(f"robot refused {msg.NAME.upper()}: {_err_name(ack.status)} "
                             f"(next offset {ack.next_offset}, generation in force {ack.active_generation})",
                             ack.status, ack.next_offset)
        return ack

    def upload_table(self, table: bytes, generation: int | None = None, window: int | None = None,
                     progress: Callable[[int, int], None] | None = None,
                     time_limit_s: float | None = None) -> M.TableAck:
        """Upload, verify by read-back and commit a table file's bytes; returns the commit's ack.
        The chunk size adapts to the link (see _Pace); the whole upload gives up after
        time_limit_s (default: transfer_time_limit_s), naming the byte it reached. A slot that
        reads back wrong is aborted and uploaded afresh (WRONG_SLOT_RESTARTS), never committed."""
        table = bytes(table)
        info = self.info or self.hello()
        generation = table_generation(table) if generation is None else generation
        window = max(1, info.rx_window if window is None else window)
        limit_s = transfer_time_limit_s(2 * len(table)) if time_limit_s is None else time_limit_s
        deadline = _Deadline(time.monotonic() + limit_s, limit_s)
        crc = zlib.crc32(table)
        self.transfer_stats = {}
        for _ in range(WRONG_SLOT_RESTARTS + 1):
            ack = self._table_ack(M.TableBegin(table_id=POLICY_TABLE_ID, length=len(table), crc32=crc,
                                               generation=generation))
            self._send_chunks(table, ack.next_offset, window, progress, deadline)
            wrong_at = self._verify_pending(table, window, deadline)
            if wrong_at is None:
                return self._commit(crc, generation)
            self.abort_table()  # the slot cannot be rewritten in place: the next BEGIN starts afresh
        raise LinkError(f"read-back of the uploaded table differs from the file at byte {wrong_at} "
                        f"{WRONG_SLOT_RESTARTS + 1} times; not committing (transfer aborted)")

    def _send_chunks(self, table: bytes, acked: int, window: int,
                     progress: Callable[[int, int], None] | None, deadline: _Deadline) -> None:
        """Go-back-N over TABLE_CHUNKs: the firmware writes only at next_offset, and every chunk's
        ack says what to send next. `window` full chunks' worth of wire bytes stay in flight."""
        total = len(table)
        pace = _Pace(self.timeout_s, self.retries, window)
        stats = self.transfer_stats.setdefault("upload", TransferStats("upload"))
        started = time.monotonic()
        in_flight: dict[int, _Sent] = {}  # seq -> what it carried
        send_at = sent_max = acked
        if progress:
            progress(acked, total)
        try:
            while acked < total:
                deadline.check("table upload", acked, total)
                while send_at < total and pace.room(in_flight):
                    data = table[send_at:send_at + pace.size]
                    self._send_tracked(M.TableChunk(table_id=POLICY_TABLE_ID, offset=send_at, data=data), send_at,
                                       len(data), None, in_flight, stats)
                    send_at += len(data)
                    sent_max = max(sent_max, send_at)
                reply = self._take_reply(lambda r: r.seq in in_flight and isinstance(r.msg, (M.TableAck, M.Error)),
                                         time.monotonic() + pace.rto_s)
                if reply is None:  # the whole window (or its acks) lost: resend from what the robot last acked
                    stats.timeouts += 1
                    if pace.timed_out():
                        raise LinkError(f"table upload stalled at byte {acked} of {total}: no TABLE_ACK in "
                                        f"{pace.stall_s:g} s ({self.retries + 1} tries of {self.timeout_s:g} s)")
                    in_flight.clear()
                    send_at = acked
                    continue
                sent = in_flight.pop(reply.seq)
                pace.answered(time.monotonic() - sent.at_s)
                ack = self._chunk_ack(reply, sent.offset)
                if ack.next_offset > sent_max:  # past anything sent: a garbled ack that passed the CRC
                    continue
                if ack.next_offset > acked:
                    acked = ack.next_offset
                    send_at = max(send_at, acked)  # after a timeout, the robot may be ahead of what we resend
                    pace.progressed()
                    if progress:
                        progress(acked, total)
                if ack.next_offset <= sent.offset:  # a gap: this chunk (and all after it) were not written
                    stats.losses += 1
                    pace.lost()
                    in_flight.clear()
                    send_at = acked  # never below it: a stale ack (seq reused) can carry an older offset
        finally:
            stats.seconds += time.monotonic() - started

    def _send_tracked(self, msg: M.Message, offset: int, n: int, reply_wire: int | None,
                      in_flight: dict[int, _Sent], stats: TransferStats) -> None:
        """Send a chunk or read and note it in flight, with the wire bytes it occupies: its own
        frame's, or for a read its reply's (reply_wire)."""
        seq = self._next_seq()
        frame = encode_frame(msg, seq)
        self._write(frame)
        in_flight[seq] = _Sent(offset, n, reply_wire or len(frame), time.monotonic(), stats.frames)
        stats.count_frame(n)

    @staticmethod
    def _chunk_ack(reply: Received, offset: int) -> M.TableAck:
        if isinstance(reply.msg, M.Error):
            raise RobotError(f"robot refused TABLE_CHUNK at {offset}: {_err_name(reply.msg.code)}",
                             reply.msg.code, reply.msg.detail)
        if reply.msg.status != M.Err.OK:
            raise RobotError(f"robot refused TABLE_CHUNK at {offset}: {_err_name(reply.msg.status)}",
                             reply.msg.status, reply.msg.next_offset)
        return reply.msg

    def _verify_pending(self, table: bytes, window: int, deadline: _Deadline) -> int | None:
        """Read the pending slot back and compare; returns the first wrong byte, or None. A
        difference is read again first: a frame that passed the CRC-16 by chance (about 1 in
        65,536 garbled ones) may have garbled the read, not the write."""
        written = bytearray(self._read_range(M.TableReadSource.PENDING, 0, len(table), window, deadline))
        for _ in range(VERIFY_REREADS):
            if written == table:
                return None
            lo, hi = _differing_span(written, table)
            written[lo:hi] = self._read_range(M.TableReadSource.PENDING, lo, hi, window, deadline)
        return None if written == table else _differing_span(written, table)[0]

    def _commit(self, crc: int, generation: int) -> M.TableAck:
        """COMMIT; when its ack was lost and a retry finds no transfer open, the first one
        went through exactly when the committed generation is ours."""
        msg = M.TableCommit(table_id=POLICY_TABLE_ID, crc32=crc)
        for attempt, try_s in self._tries(self.timeout_s):
            ack = self._request_once(msg, M.TableAck, try_s)
            if ack is None:
                continue
            if ack.status == M.Err.BUSY:
                time.sleep(BUSY_RETRY_S)
                continue
            if ack.status == M.Err.NO_TRANSFER and attempt > 1 and ack.active_generation == generation:
                return M.TableAck(table_id=ack.table_id, next_offset=ack.next_offset, status=M.Err.OK,
                                  active_generation=ack.active_generation)
            if ack.status != M.Err.OK:
                raise RobotError(f"robot refused TABLE_COMMIT: {_err_name(ack.status)} "
                                 f"(generation in force {ack.active_generation})", ack.status, ack.next_offset)
            return ack
        raise LinkError(f"no answer to TABLE_COMMIT within {(self.retries + 1) * self.timeout_s:g} s")

    def abort_table(self) -> M.TableAck:
        return self._table_ack(M.TableAbort(table_id=POLICY_TABLE_ID))

    def read_table(self, source: M.TableReadSource | int = M.TableReadSource.ACTIVE, length: int | None = None,
                   window: int | None = None, time_limit_s: float | None = None) -> bytes:
        """Read a slot back with TABLE_READs; length defaults to the slot's. The read length
        adapts to the link like the upload's chunks; gives up after time_limit_s."""
        if length is None:
            st = self.table_status()
            length = st.active_length if int(source) == M.TableReadSource.ACTIVE else st.pending_length
        if window is None:
            window = max(1, self.info.rx_window if self.info else 1)
        limit_s = transfer_time_limit_s(length) if time_limit_s is None else time_limit_s
        self.transfer_stats = {}
        return self._read_range(source, 0, length, window, _Deadline(time.monotonic() + limit_s, limit_s))

    def _read_range(self, source: M.TableReadSource | int, start: int, stop: int, window: int,
                    deadline: _Deadline) -> bytes:
        """Selective repeat over TABLE_READs of [start, stop): each read stands alone, so only
        the lost ones are asked again. The firmware answers in order, so a reply overtaking an
        older outstanding read means that read (or its reply) was lost."""
        total = stop - start
        out = bytearray(total)
        pace = _Pace(self.timeout_s, self.retries, window)
        stats = self.transfer_stats.setdefault("read", TransferStats("read"))
        started = time.monotonic()
        todo: collections.deque[tuple[int, int]] = collections.deque()  # (offset, length) to ask again
        next_at, received = start, 0
        in_flight: dict[int, _Sent] = {}
        try:
            while received < total:
                deadline.check("table read", start + received, stop)
                while (todo or next_at < stop) and pace.room(in_flight):
                    if todo:
                        offset, n = todo.popleft()
                    else:
                        offset, n = next_at, min(pace.size, stop - next_at)
                        next_at += n
                    self._send_tracked(M.TableRead(source=int(source), offset=offset, length=n), offset, n,
                                       n + TABLE_DATA_OVERHEAD, in_flight, stats)
                reply = self._take_reply(lambda r: r.seq in in_flight and isinstance(r.msg, (M.TableData, M.Error)),
                                         time.monotonic() + pace.rto_s)
                if reply is None:
                    stats.timeouts += 1
                    if pace.timed_out():
                        raise LinkError(f"table read stalled at byte {min(s.offset for s in in_flight.values())} "
                                        f"of {stop}: no TABLE_DATA in {pace.stall_s:g} s ({self.retries + 1} tries "
                                        f"of {self.timeout_s:g} s)")
                    todo = collections.deque([*_split(in_flight.values(), pace.size), *todo])
                    in_flight.clear()
                    continue
                sent = in_flight.pop(reply.seq)
                pace.answered(time.monotonic() - sent.at_s)
                if isinstance(reply.msg, M.Error):
                    raise RobotError(f"robot refused TABLE_READ at {sent.offset}: {_err_name(reply.msg.code)}",
                                     reply.msg.code, reply.msg.detail)
                overtaken = [in_flight.pop(q) for q in [q for q, s in in_flight.items() if s.order < sent.order]]
                data = reply.msg
                if data.offset != sent.offset or len(data.data) != sent.length:  # not the answer to this read
                    overtaken.append(sent)
                else:
                    out[sent.offset - start:sent.offset - start + sent.length] = data.data
                    received += sent.length
                    pace.progressed()
                if overtaken:
                    stats.losses += 1
                    pace.lost()
                    todo = collections.deque([*_split(overtaken, pace.size), *todo])
        finally:
            stats.seconds += time.monotonic() - started
        return bytes(out)


@dataclass
class TransferStats:
    """What one transfer phase took: shown by the fault tests, useful when tuning a link."""

    phase: str
    frames: int = 0        # chunk or read frames sent, retransmissions included
    frame_bytes: int = 0   # table bytes they carried (or asked for)
    timeouts: int = 0
    losses: int = 0        # gaps or overtaken reads: a frame lost without a timeout
    seconds: float = 0.0

    def count_frame(self, n: int) -> None:
        self.frames += 1
        self.frame_bytes += n

    def summary(self) -> str:
        return (f"{self.phase}: {self.frames} frames, mean {self.mean_chunk:.1f} B, {self.losses} losses, "
                f"{self.timeouts} timeouts, {self.seconds:.1f} s")

    @property
    def mean_chunk(self) -> float:
        return self.frame_bytes / self.frames if self.frames else 0.0


@dataclass
class _Sent:
    offset: int
    length: int
    wire_bytes: int   # what it (or its reply, for a read) occupies on the wire
    at_s: float       # time.monotonic() when sent
    order: int        # send order within the phase


class _Pace:
    """Chunk size and retransmission timeout of one transfer phase, adapted to the link.

    The chance that a frame arrives intact falls geometrically with its length (0.97^140 at 1%
    drop + 1% corrupt + 1% duplicate per byte), so on a noisy link small frames carry more:
    AIMD, as TCP's congestion window: halve the size on each loss, add CHUNK_GROWTH bytes per
    GROW_AFTER frames answered in a row, between MIN_CHUNK and MAX_CHUNK (a clean link stays at
    MAX_CHUNK). The window
    is kept in wire bytes, `window` full chunk frames' worth: the firmware's receive buffer
    holds no more than before, and small chunks keep the line as busy as big ones. The timeout
    follows the measured round trip (RFC 6298: srtt + 4 rttvar, doubled per consecutive
    timeout up to MAX_BACKOFF times), between RTO_MIN_S and the link's timeout_s; the link
    counts as dead after `retries` + 1 timeout_s without progress, as a plain request does."""

    def __init__(self, timeout_s: float, retries: int, window: int) -> None:
        self.size = M.MAX_CHUNK
        self.window_wire = window * (M.MAX_CHUNK + CHUNK_OVERHEAD)
        self.cap_s = timeout_s
        self.stall_s = (retries + 1) * timeout_s  # as long as `retries` full timeouts of a dead link
        self.last_progress_s = time.monotonic()
        self.srtt_s: float | None = None
        self.rttvar_s = 0.0
        self.backoff = 0  # consecutive timeouts
        self.streak = 0   # frames answered since the last loss

    def room(self, in_flight: dict[int, _Sent]) -> bool:
        if not in_flight:
            return True
        used = sum(s.wire_bytes for s in in_flight.values())
        return used + self.size + CHUNK_OVERHEAD <= self.window_wire

    @property
    def rto_s(self) -> float:
        base = self.cap_s if self.srtt_s is None else self.srtt_s + 4 * self.rttvar_s
        return min(self.cap_s, max(RTO_MIN_S, base) * 2 ** min(self.backoff, MAX_BACKOFF))

    def answered(self, rtt_s: float) -> None:
        """An exact sample: every send has its own seq, so no retransmission ambiguity."""
        if self.srtt_s is None:
            self.srtt_s, self.rttvar_s = rtt_s, rtt_s / 2
        else:
            self.rttvar_s = 0.75 * self.rttvar_s + 0.25 * abs(self.srtt_s - rtt_s)
            self.srtt_s = 0.875 * self.srtt_s + 0.125 * rtt_s
        self.backoff = 0

    def progressed(self) -> None:
        self.streak += 1
        if self.streak % GROW_AFTER == 0:
            self.size = min(M.MAX_CHUNK, self.size + CHUNK_GROWTH)
        self.last_progress_s = time.monotonic()

    def lost(self) -> None:
        self.size = max(MIN_CHUNK, self.size // 2)
        self.streak = 0

    def timed_out(self) -> bool:
        """Shrinks and backs off; True when nothing progressed for stall_s: the link is dead."""
        self.lost()
        self.backoff += 1
        return time.monotonic() - self.last_progress_s > self.stall_s


def _differing_span(a: bytes, b: bytes) -> tuple[int, int]:
    """[first, last + 1) of the bytes where equal-length a and b differ."""
    first = next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)
    last = next(i for i in range(len(a) - 1, -1, -1) if a[i] != b[i])
    return first, last + 1


def _split(reads, size: int) -> Iterator[tuple[int, int]]:
    """The reads as (offset, length) pieces of at most `size` bytes, lowest offset first."""
    for s in sorted(reads, key=lambda s: s.offset):
        for o in range(s.offset, s.offset + s.length, size):
            yield o, min(size, s.offset + s.length - o)


def transfer_time_limit_s(nbytes: int) -> float:
    """How long moving nbytes may take before the link counts as hopeless."""
    return TRANSFER_GRACE_S + nbytes / MIN_GOODPUT_BPS


@dataclass(frozen=True)
class _Deadline:
    """When a whole transfer (upload and read-back) must be done by."""

    at_s: float      # time.monotonic()
    limit_s: float

    def check(self, what: str, reached: int, total: int) -> None:
        if time.monotonic() > self.at_s:
            raise LinkError(f"{what} gave up at byte {reached} of {total}: its time limit of {self.limit_s:g} s "
                            f"ran out, the link loses too much; an upload run again resumes from the byte reached")


# Wire bytes a chunk frame (TABLE_CHUNK) or a read's reply (TABLE_DATA) adds to its data.
CHUNK_OVERHEAD = len(encode_frame(M.TableChunk(table_id=1, offset=0, data=b"\xff" * M.MAX_CHUNK), 1)) - M.MAX_CHUNK
TABLE_DATA_OVERHEAD = len(encode_frame(M.TableData(source=1, offset=0, data=b"\xff" * M.MAX_CHUNK), 1)) - M.MAX_CHUNK


def _no_delay(port) -> None:
    """socket:// links (tests, ser2net bridges): send each frame at once. Nagle's algorithm
    would hold a chunk back until the previous one is acknowledged, which stalls a window."""
    import socket

    sock = getattr(port, "_socket", None)
    if isinstance(sock, socket.socket) and sock.family in (socket.AF_INET, socket.AF_INET6):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


def table_generation(table: bytes) -> int:
    """The generation field of a table file's header (docs/architecture.md)."""
    if len(table) < TABLE_HEADER_BYTES or struct.unpack_from("<I", table, 0)[0] != TABLE_MAGIC:
        raise LinkError("not a bipedq table file (no 'BQQT' header); pass generation= to upload raw bytes")
    return struct.unpack_from("<I", table, 16)[0]
