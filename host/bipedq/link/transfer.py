"""The table transfers of the link: the resumable windowed upload and the windowed read.

upload_table(): BEGIN (resumes a matching pending upload), TABLE_CHUNKs with a window in flight,
rewinding to the acked next_offset on a gap or a timeout (go-back-N), then a read-back of the
pending slot, then COMMIT. read_table(): TABLE_READs with a window in flight, asking again only
for the lost ones (selective repeat). The chunk (and read) size adapts to the link
(pacing.Pace: AIMD between MIN_CHUNK and MAX_CHUNK, a timeout from the measured round trip),
so a noisy link gets the table through in small frames and a clean one keeps full ones.

Both run over a RobotLink's requests (client.py); RobotLink.upload_table and read_table are
the entry points callers use. upload_table() here also takes `on_stage`, a test hook (see
UPLOAD_STAGES) that lets a power-loss test cut the power at a named point of an upload.
"""
from __future__ import annotations

import collections
import time
import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Iterator

from bipedq_core import messages as M
from bipedq.link.client import POLICY_TABLE_ID, BUSY_RETRY_S, LinkError, RobotError, err_name, table_generation
from bipedq.link.framing import Received, encode_frame
from bipedq.link.pacing import Pace

if TYPE_CHECKING:
    from bipedq.link.client import RobotLink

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


def transfer_time_limit_s(nbytes: int) -> float:
    """How long moving nbytes may take before the link counts as hopeless."""
    return TRANSFER_GRACE_S + nbytes / MIN_GOODPUT_BPS


# The points of an upload that upload_table(on_stage=...) reports, in order:
UPLOAD_STAGES = (
    "chunks_done",  # every chunk acknowledged; the read-back of the pending slot comes next
    "verified",     # the read-back equals the table; TABLE_COMMIT comes next
    "commit_sent",  # a TABLE_COMMIT has been written to the link, its answer not yet read (once a try)
)


# ---- upload ----------------------------------------------------------------------------------

def upload_table(link: RobotLink, table: bytes, generation: int | None = None, window: int | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 time_limit_s: float | None = None,
                 on_stage: Callable[[str], None] | None = None) -> M.TableAck:
    """RobotLink.upload_table: upload, verify by read-back and commit; returns the commit's ack.

    on_stage(name), when given, is called in the uploading thread at each of UPLOAD_STAGES as
    it is reached; it may block, or raise to abandon the upload right there. It changes nothing
    else: the same frames go on the wire with or without it."""
    table = bytes(table)
    info = link.info or link.hello()
    generation = table_generation(table) if generation is None else generation
    window = max(1, info.rx_window if window is None else window)
    limit_s = transfer_time_limit_s(2 * len(table)) if time_limit_s is None else time_limit_s
    deadline = _Deadline(time.monotonic() + limit_s, limit_s)
    crc = zlib.crc32(table)
    link.transfer_stats = {}
    for _ in range(WRONG_SLOT_RESTARTS + 1):
        ack = link._table_ack(M.TableBegin(table_id=POLICY_TABLE_ID, length=len(table), crc32=crc,
                                           generation=generation))
        _send_chunks(link, table, ack.next_offset, window, progress, deadline)
        if on_stage:
            on_stage("chunks_done")
        wrong_at = _verify_pending(link, table, window, deadline)
        if wrong_at is None:
            if on_stage:
                on_stage("verified")
            return _commit(link, crc, generation, on_stage)
        link.abort_table()  # the slot cannot be rewritten in place: the next BEGIN starts afresh
    raise LinkError(f"read-back of the uploaded table differs from the file at byte {wrong_at} "
                    f"{WRONG_SLOT_RESTARTS + 1} times; not committing (transfer aborted)")


def _send_chunks(link: RobotLink, table: bytes, acked: int, window: int,
                 progress: Callable[[int, int], None] | None, deadline: _Deadline) -> None:
    """Go-back-N over TABLE_CHUNKs: the firmware writes only at next_offset, and every chunk's
    ack says what to send next. `window` full chunks' worth of wire bytes stay in flight."""
    total = len(table)
    pace = Pace(link.timeout_s, link.retries, window, CHUNK_OVERHEAD)
    stats = link.transfer_stats.setdefault("upload", TransferStats("upload"))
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
                _send_tracked(link, M.TableChunk(table_id=POLICY_TABLE_ID, offset=send_at, data=data), send_at,
                              len(data), None, in_flight, stats)
                send_at += len(data)
                sent_max = max(sent_max, send_at)
            reply = link._take_reply(lambda r: r.seq in in_flight and isinstance(r.msg, (M.TableAck, M.Error)),
                                     time.monotonic() + pace.rto_s)
            if reply is None:  # the whole window (or its acks) lost: resend from what the robot last acked
                stats.timeouts += 1
                if pace.timed_out():
                    raise LinkError(f"table upload stalled at byte {acked} of {total}: no TABLE_ACK in "
                                    f"{pace.stall_s:g} s ({link.retries + 1} tries of {link.timeout_s:g} s)")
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


def _wire(in_flight: dict[int, _Sent]) -> int:
    return sum(s.wire_bytes for s in in_flight.values())


def _send_tracked(link: RobotLink, msg: M.Message, offset: int, n: int, reply_wire: int | None,
                  in_flight: dict[int, _Sent], stats: TransferStats) -> None:
    """Send a chunk or read and note it in flight, with the wire bytes it occupies: its own
    frame's, or for a read its reply's (reply_wire)."""
    seq = link._next_seq()
    frame = encode_frame(msg, seq)
    link._write(frame)
    in_flight[seq] = _Sent(offset, n, reply_wire or len(frame), time.monotonic(), stats.frames)
    stats.count_frame(n)


def _chunk_ack(reply: Received, offset: int) -> M.TableAck:
    if isinstance(reply.msg, M.Error):
        raise RobotError(f"robot refused TABLE_CHUNK at {offset}: {err_name(reply.msg.code)}",
                         reply.msg.code, reply.msg.detail)
    if reply.msg.status != M.Err.OK:
        raise RobotError(f"robot refused TABLE_CHUNK at {offset}: {err_name(reply.msg.status)}",
                         reply.msg.status, reply.msg.next_offset)
    return reply.msg


def _verify_pending(link: RobotLink, table: bytes, window: int, deadline: _Deadline) -> int | None:
    """Read the pending slot back and compare; returns the first wrong byte, or None. A
    difference is read again first: a frame that passed the CRC-16 by chance (about 1 in
    65,536 garbled ones) may have garbled the read, not the write."""
    written = bytearray(_read_range(link, M.TableReadSource.PENDING, 0, len(table), window, deadline))
    for _ in range(VERIFY_REREADS):
        if written == table:
            return None
        lo, hi = _differing_span(written, table)
        written[lo:hi] = _read_range(link, M.TableReadSource.PENDING, lo, hi, window, deadline)
    return None if written == table else _differing_span(written, table)[0]


def _commit(link: RobotLink, crc: int, generation: int,
            on_stage: Callable[[str], None] | None = None) -> M.TableAck:
    """COMMIT; when its ack was lost and a retry finds no transfer open, the first one
    went through exactly when the committed generation is ours."""
    msg = M.TableCommit(table_id=POLICY_TABLE_ID, crc32=crc)
    sent = (lambda: on_stage("commit_sent")) if on_stage else None
    for attempt, try_s in link._tries(link.timeout_s):
        ack = link._request_once(msg, M.TableAck, try_s, after_send=sent)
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
    raise LinkError(f"no answer to TABLE_COMMIT within {(link.retries + 1) * link.timeout_s:g} s")


def _differing_span(a: bytes, b: bytes) -> tuple[int, int]:
    """[first, last + 1) of the bytes where equal-length a and b differ."""
    first = next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)
    last = next(i for i in range(len(a) - 1, -1, -1) if a[i] != b[i])
    return first, last + 1


# ---- read ------------------------------------------------------------------------------------

def read_table(link: RobotLink, source: M.TableReadSource | int = M.TableReadSource.ACTIVE,
               length: int | None = None, window: int | None = None, time_limit_s: float | None = None) -> bytes:
    """RobotLink.read_table: read a slot back with TABLE_READs; length defaults to the slot's."""
    if length is None:
        st = link.table_status()
        length = st.active_length if int(source) == M.TableReadSource.ACTIVE else st.pending_length
    if window is None:
        window = max(1, link.info.rx_window if link.info else 1)
    limit_s = transfer_time_limit_s(length) if time_limit_s is None else time_limit_s
    link.transfer_stats = {}
    return _read_range(link, source, 0, length, window, _Deadline(time.monotonic() + limit_s, limit_s))


def _read_range(link: RobotLink, source: M.TableReadSource | int, start: int, stop: int, window: int,
                deadline: _Deadline) -> bytes:
    """Selective repeat over TABLE_READs of [start, stop): each read stands alone, so only
    the lost ones are asked again. The firmware answers in order, so a reply overtaking an
    older outstanding read means that read (or its reply) was lost."""
    total = stop - start
    out = bytearray(total)
    pace = Pace(link.timeout_s, link.retries, window, CHUNK_OVERHEAD)
    stats = link.transfer_stats.setdefault("read", TransferStats("read"))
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
                _send_tracked(link, M.TableRead(source=int(source), offset=offset, length=n), offset, n,
                              n + TABLE_DATA_OVERHEAD, in_flight, stats)
            reply = link._take_reply(lambda r: r.seq in in_flight and isinstance(r.msg, (M.TableData, M.Error)),
                                     time.monotonic() + pace.rto_s)
            if reply is None:
                stats.timeouts += 1
                if pace.timed_out():
                    raise LinkError(f"table read stalled at byte {min(s.offset for s in in_flight.values())} "
                                    f"of {stop}: no TABLE_DATA in {pace.stall_s:g} s ({link.retries + 1} tries "
                                    f"of {link.timeout_s:g} s)")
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


def _split(reads, size: int) -> Iterator[tuple[int, int]]:
    """The reads as (offset, length) pieces of at most `size` bytes, lowest offset first."""
    for s in sorted(reads, key=lambda s: s.offset):
        for o in range(s.offset, s.offset + s.length, size):
            yield o, min(size, s.offset + s.length - o)
