"""The table transfers of the link: the resumable windowed upload and the windowed read.

TableTransfer.upload(): BEGIN (resumes a matching pending upload), TABLE_CHUNKs with a window in
flight, rewinding to the acked next_offset on a gap or a timeout (go-back-N), then a read-back
of the pending slot, then COMMIT. TableTransfer.read(): TABLE_READs with a window in flight,
asking again only for the lost ones (selective repeat). The chunk (and read) size adapts to the
link (pacing.Pace: AIMD between MIN_CHUNK and MAX_CHUNK, a timeout from the measured round
trip), so a noisy link gets the table through in small frames and a clean one keeps full ones.

Both are built on a Channel's public requests (channel.py), as DynamixelSDK's GroupSyncRead
is on its PacketHandler; RobotLink.upload_table and read_table (client.py) are the entry points
callers use. upload() also takes `on_stage`, a test hook (see UPLOAD_STAGES) that lets a
power-loss test cut the power at a named point of an upload.
"""
from __future__ import annotations

import collections
import time
import zlib
from dataclasses import dataclass
from typing import Callable, Iterator

from bipedq_core import messages as M
from bipedq_core import table_layout as L
from bipedq_core.framing import Received, encode_frame
from bipedq.link.pacing import Pace
from bipedq.link.channel import LinkError, Channel, RobotError, err_name

POLICY_TABLE_ID = L.ID_POLICY
BUSY_RETRY_S = 0.02  # the firmware answers BUSY until its control cycle switched tables

VERIFY_REREADS = 2  # times a read-back difference is read again before it counts
WRONG_SLOT_RESTARTS = 1  # uploads started afresh when the written slot itself is wrong (a garbled
                         # chunk that passed the CRC-16 by chance); COMMIT would refuse it anyway
MIN_GOODPUT_BPS = 100  # table bytes/s below which a transfer counts as hopeless ...
TRANSFER_GRACE_S = 30.0  # ... once this much time (plus nbytes / MIN_GOODPUT_BPS) has passed

# Wire bytes a chunk frame (TABLE_CHUNK) or a read's reply (TABLE_DATA) adds to its data.
CHUNK_OVERHEAD = len(encode_frame(M.TableChunk(table_id=1, offset=0, data=b"\xff" * M.MAX_CHUNK), 1)) - M.MAX_CHUNK
TABLE_DATA_OVERHEAD = len(encode_frame(M.TableData(source=1, offset=0, data=b"\xff" * M.MAX_CHUNK), 1)) - M.MAX_CHUNK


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


@dataclass(frozen=True)
class _Deadline:
    """When a whole transfer (upload and read-back) must be done by."""

    at_s: float      # time.monotonic()
    limit_s: float

    def check(self, what: str, reached: int, total: int) -> None:
        if time.monotonic() > self.at_s:
            raise LinkError(f"{what} gave up at byte {reached} of {total}: its time limit of {self.limit_s:g} s "
                            f"ran out, the link loses too much; an upload run again resumes from the byte reached")


def table_generation(table: bytes) -> int:
    """The generation field of a table file's header (protocol/table_format.toml)."""
    if len(table) < L.HEADER_BYTES or L.unpack_header(table).magic != L.MAGIC:
        raise LinkError("not a bipedq table file (no 'BQQT' header); pass generation= to upload raw bytes")
    return L.unpack_header(table).generation


def transfer_time_limit_s(nbytes: int) -> float:
    """How long moving nbytes may take before the link counts as hopeless."""
    return TRANSFER_GRACE_S + nbytes / MIN_GOODPUT_BPS


# The points of an upload that TableTransfer.upload(on_stage=...) reports, in order:
UPLOAD_STAGES = (
    "chunks_done",  # every chunk acknowledged; the read-back of the pending slot comes next
    "verified",     # the read-back equals the table; TABLE_COMMIT comes next
    "commit_sent",  # a TABLE_COMMIT has been written to the link, its answer not yet read (once a try)
)


class TableTransfer:
    """The table transfers over one Channel (DynamixelSDK's GroupSyncRead: a multi-frame
    operation built on the packet layer). `stats` holds the figures of the last upload() or
    read(), by phase ("upload", "read")."""

    def __init__(self, channel: Channel, table_id: int = POLICY_TABLE_ID) -> None:
        self.channel = channel
        self.table_id = table_id
        self.stats: dict[str, TransferStats] = {}

    # ---- single requests ----

    def status(self) -> M.TableStatus:
        return self.channel.request(M.TableStatusRequest(), M.TableStatus)

    def abort(self) -> M.TableAck:
        """Drop the open transfer; the table in force is untouched."""
        return self._ack(M.TableAbort(table_id=self.table_id))

    def _ack(self, msg: M.Message) -> M.TableAck:
        """A table request whose TABLE_ACK must be ok; BUSY is waited out within the retries."""
        for _ in range(self.channel.retries + 1):
            ack = self.channel.request(msg, M.TableAck)
            if ack.status != M.Err.BUSY:
                break
            time.sleep(BUSY_RETRY_S)
        if ack.status != M.Err.OK:
            raise RobotError(f"robot refused {msg.NAME.upper()}: {err_name(ack.status)} "
                             f"(next offset {ack.next_offset}, generation in force {ack.active_generation})",
                             ack.status, ack.next_offset)
        return ack

    # ---- upload ----

    def upload(self, table: bytes, generation: int | None = None, window: int | None = None,
               progress: Callable[[int, int], None] | None = None,
               time_limit_s: float | None = None,
               on_stage: Callable[[str], None] | None = None) -> M.TableAck:
        """Upload, verify by read-back and commit a table file's bytes; returns the commit's ack
        (RobotLink.upload_table). window defaults to INFO's rx_window (a HELLO first, if the
        channel has none), time_limit_s to transfer_time_limit_s of the upload and its read-back.

        on_stage(name), when given, is called in the uploading thread at each of UPLOAD_STAGES as
        it is reached; it may block, or raise to abandon the upload right there. It changes nothing
        else: the same frames go on the wire with or without it."""
        table = bytes(table)
        info = self.channel.info or self.channel.hello()
        generation = table_generation(table) if generation is None else generation
        window = max(1, info.rx_window if window is None else window)
        limit_s = transfer_time_limit_s(2 * len(table)) if time_limit_s is None else time_limit_s
        deadline = _Deadline(time.monotonic() + limit_s, limit_s)
        crc = zlib.crc32(table)
        self.stats = {}
        for _ in range(WRONG_SLOT_RESTARTS + 1):
            ack = self._ack(M.TableBegin(table_id=self.table_id, length=len(table), crc32=crc,
                                         generation=generation))
            self._send_chunks(table, ack.next_offset, window, progress, deadline)
            if on_stage:
                on_stage("chunks_done")
            wrong_at = self._verify_pending(table, window, deadline)
            if wrong_at is None:
                if on_stage:
                    on_stage("verified")
                return self._commit(crc, generation, on_stage)
            self.abort()  # the slot cannot be rewritten in place: the next BEGIN starts afresh
        raise LinkError(f"read-back of the uploaded table differs from the file at byte {wrong_at} "
                        f"{WRONG_SLOT_RESTARTS + 1} times; not committing (transfer aborted)")

    def _send_chunks(self, table: bytes, acked: int, window: int,
                     progress: Callable[[int, int], None] | None, deadline: _Deadline) -> None:
        """Go-back-N over TABLE_CHUNKs: the firmware writes only at next_offset, and every chunk's
        ack says what to send next. `window` full chunks' worth of wire bytes stay in flight."""
        channel = self.channel
        total = len(table)
        pace = Pace(channel.timeout_s, channel.retries, window, CHUNK_OVERHEAD)
        stats = self.stats.setdefault("upload", TransferStats("upload"))
        started = time.monotonic()
        in_flight: dict[int, _Sent] = {}  # seq -> what it carried
        send_at = sent_max = acked
        if progress:
            progress(acked, total)
        try:
            while acked < total:
                deadline.check("table upload", acked, total)
                while send_at < total and pace.room(_wire(in_flight)):
                    data = table[send_at:send_at + pace.size]
                    self._send_tracked(M.TableChunk(table_id=self.table_id, offset=send_at, data=data), send_at,
                                       len(data), None, in_flight, stats)
                    send_at += len(data)
                    sent_max = max(sent_max, send_at)
                reply = channel.take_reply(
                    lambda r: r.seq in in_flight and isinstance(r.msg, (M.TableAck, M.Error)),
                    time.monotonic() + pace.rto_s)
                if reply is None:  # the whole window (or its acks) lost: resend from what the robot last acked
                    stats.timeouts += 1
                    if pace.timed_out():
                        raise LinkError(f"table upload stalled at byte {acked} of {total}: no TABLE_ACK in "
                                        f"{pace.stall_s:g} s ({channel.retries + 1} tries of "
                                        f"{channel.timeout_s:g} s)")
                    in_flight.clear()
                    send_at = acked
                    continue
                sent = in_flight.pop(reply.seq)
                pace.answered(time.monotonic() - sent.at_s)
                ack = _chunk_ack(reply, sent.offset)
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
        seq = self.channel.next_seq()
        frame = encode_frame(msg, seq)
        self.channel.write(frame)
        in_flight[seq] = _Sent(offset, n, reply_wire or len(frame), time.monotonic(), stats.frames)
        stats.count_frame(n)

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

    def _commit(self, crc: int, generation: int, on_stage: Callable[[str], None] | None = None) -> M.TableAck:
        """COMMIT; when its ack was lost and a retry finds no transfer open, the first one
        went through exactly when the committed generation is ours."""
        channel = self.channel
        msg = M.TableCommit(table_id=self.table_id, crc32=crc)
        sent = (lambda: on_stage("commit_sent")) if on_stage else None
        for attempt, try_s in channel.tries(channel.timeout_s):
            ack = channel.request_once(msg, M.TableAck, try_s, after_send=sent)
            if ack is None:
                continue
            if ack.status == M.Err.BUSY:
                time.sleep(BUSY_RETRY_S)
                continue
            if ack.status == M.Err.NO_TRANSFER and attempt > 1 and ack.active_generation == generation:
                return M.TableAck(table_id=ack.table_id, next_offset=ack.next_offset, status=M.Err.OK,
                                  active_generation=ack.active_generation)
            if ack.status != M.Err.OK:
                raise RobotError(f"robot refused TABLE_COMMIT: {err_name(ack.status)} "
                                 f"(generation in force {ack.active_generation})", ack.status, ack.next_offset)
            return ack
        raise LinkError(f"no answer to TABLE_COMMIT within {(channel.retries + 1) * channel.timeout_s:g} s")

    # ---- read ----

    def read(self, source: M.TableReadSource | int = M.TableReadSource.ACTIVE, length: int | None = None,
             window: int | None = None, time_limit_s: float | None = None) -> bytes:
        """Read a slot back with TABLE_READs (RobotLink.read_table); length defaults to the
        slot's, window to INFO's rx_window if the channel has one (else 1)."""
        if length is None:
            st = self.status()
            length = st.active_length if int(source) == M.TableReadSource.ACTIVE else st.pending_length
        if window is None:
            window = max(1, self.channel.info.rx_window if self.channel.info else 1)
        limit_s = transfer_time_limit_s(length) if time_limit_s is None else time_limit_s
        self.stats = {}
        return self._read_range(source, 0, length, window, _Deadline(time.monotonic() + limit_s, limit_s))

    def _read_range(self, source: M.TableReadSource | int, start: int, stop: int, window: int,
                    deadline: _Deadline) -> bytes:
        """Selective repeat over TABLE_READs of [start, stop): each read stands alone, so only
        the lost ones are asked again. The firmware answers in order, so a reply overtaking an
        older outstanding read means that read (or its reply) was lost."""
        channel = self.channel
        total = stop - start
        out = bytearray(total)
        pace = Pace(channel.timeout_s, channel.retries, window, CHUNK_OVERHEAD)
        stats = self.stats.setdefault("read", TransferStats("read"))
        started = time.monotonic()
        todo: collections.deque[tuple[int, int]] = collections.deque()  # (offset, length) to ask again
        next_at, received = start, 0
        in_flight: dict[int, _Sent] = {}
        try:
            while received < total:
                deadline.check("table read", start + received, stop)
                while (todo or next_at < stop) and pace.room(_wire(in_flight)):
                    if todo:
                        offset, n = todo.popleft()
                    else:
                        offset, n = next_at, min(pace.size, stop - next_at)
                        next_at += n
                    self._send_tracked(M.TableRead(source=int(source), offset=offset, length=n), offset, n,
                                       n + TABLE_DATA_OVERHEAD, in_flight, stats)
                reply = channel.take_reply(
                    lambda r: r.seq in in_flight and isinstance(r.msg, (M.TableData, M.Error)),
                    time.monotonic() + pace.rto_s)
                if reply is None:
                    stats.timeouts += 1
                    if pace.timed_out():
                        raise LinkError(f"table read stalled at byte {min(s.offset for s in in_flight.values())} "
                                        f"of {stop}: no TABLE_DATA in {pace.stall_s:g} s ({channel.retries + 1} "
                                        f"tries of {channel.timeout_s:g} s)")
                    todo = collections.deque([*_split(in_flight.values(), pace.size), *todo])
                    in_flight.clear()
                    continue
                sent = in_flight.pop(reply.seq)
                pace.answered(time.monotonic() - sent.at_s)
                if isinstance(reply.msg, M.Error):
                    raise RobotError(f"robot refused TABLE_READ at {sent.offset}: {err_name(reply.msg.code)}",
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


# ---- pure helpers ----------------------------------------------------------------------------

def _wire(in_flight: dict[int, _Sent]) -> int:
    return sum(s.wire_bytes for s in in_flight.values())


def _chunk_ack(reply: Received, offset: int) -> M.TableAck:
    if isinstance(reply.msg, M.Error):
        raise RobotError(f"robot refused TABLE_CHUNK at {offset}: {err_name(reply.msg.code)}",
                         reply.msg.code, reply.msg.detail)
    if reply.msg.status != M.Err.OK:
        raise RobotError(f"robot refused TABLE_CHUNK at {offset}: {err_name(reply.msg.status)}",
                         reply.msg.status, reply.msg.next_offset)
    return reply.msg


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
