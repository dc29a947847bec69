"""The link's channel: frames over a LinkPort, one request and its reply, retries, sequence
numbers (DynamixelSDK's PacketHandler, over its PortHandler; transfer.py and client.py are built
on it, as its GroupSyncRead is on the packet layer).

Requests carry a sequence number the firmware echoes in its reply (docs/protocol.md), so a
reply is matched by seq and type; TELEMETRY, PHASE_REPORT and unsolicited ERRORs are set aside
for take_telemetry(), take_report() and `faults`. Every request has a timeout and a number of
retries; requests are idempotent on the firmware side, so repeating one after a lost reply is
safe. A try's timeout follows the measured round trip (pacing.RtoEstimator), so a lossy but
live link is asked again quickly.
"""
from __future__ import annotations

import collections
import time
from typing import Callable, Iterator

from bipedq_core import messages as M
from bipedq_core.framing import Framer, Received, encode_frame
from bipedq.link.pacing import RtoEstimator
from bipedq.link.port import LinkError, LinkPort

__all__ = ["LinkError", "Channel", "RobotError", "SchemaMismatch", "err_name", "TELEMETRY_BACKLOG"]

TELEMETRY_BACKLOG = 4096  # frames kept when nobody reads them (~40 s at 100 Hz)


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


def err_name(code: int) -> str:
    """An error code as the messages name it (or its number, from another schema)."""
    c = _err(code)
    return c.name.lower() if isinstance(c, M.Err) else f"code {code}"


class Channel:
    """Requests and replies over one LinkPort, which the channel owns (close() closes it).

    send() is a request without waiting (txPacket), take_reply() waits for a matching reply
    (rxPacket), request() is both with retries (txRxPacket). A multi-frame operation (a windowed
    transfer) uses next_seq() and write() to keep several requests in flight, take_reply() to
    collect their replies, and tries() / request_once() to pace one request itself."""

    def __init__(self, port: LinkPort, timeout_s: float = 1.0, retries: int = 5) -> None:
        self.port = port
        self.timeout_s = timeout_s
        self.retries = retries
        self.framer = Framer()
        self.info: M.Info | None = None  # the firmware's INFO, once hello() was answered
        self.faults: collections.deque[M.Error] = collections.deque(maxlen=256)  # unsolicited ERRORs
        self.rtt = RtoEstimator(timeout_s)  # the round trip of plain requests
        self._telemetry: collections.deque[M.Telemetry] = collections.deque(maxlen=TELEMETRY_BACKLOG)
        self._reports: collections.deque[M.PhaseReport] = collections.deque(maxlen=TELEMETRY_BACKLOG)
        self._replies: collections.deque[Received] = collections.deque()
        self._seq = 0
        self.write(b"\x00")  # ends any partial frame the robot's parser holds from before

    @property
    def url(self) -> str:
        return self.port.url

    def close(self) -> None:
        self.port.close()

    # ---- frames ----

    def write(self, frame: bytes) -> None:
        """Put bytes (an encoded frame) on the wire."""
        self.port.write(frame)

    def next_seq(self) -> int:
        """The seq of the next request: 1..255, seq 0 being left to the robot's unsolicited frames."""
        self._seq = self._seq % 255 + 1
        return self._seq

    def send(self, msg: M.Message) -> int:
        """Send one message without waiting for an answer; returns its seq."""
        seq = self.next_seq()
        self.write(encode_frame(msg, seq))
        return seq

    def _pump(self, wait_s: float) -> None:
        """Read what arrives within wait_s (returns at the first bytes) and sort the frames."""
        for event in self.framer.feed(self.port.read(wait_s)):
            if not isinstance(event, Received):
                continue  # counted in framer.counters; the request's timeout handles the loss
            if isinstance(event.msg, M.Telemetry):
                self._telemetry.append(event.msg)
            elif isinstance(event.msg, M.PhaseReport):
                self._reports.append(event.msg)
            elif isinstance(event.msg, M.Error) and event.msg.about_id == 0:
                self.faults.append(event.msg)
            else:
                self._replies.append(event)

    def take_reply(self, match: Callable[[Received], bool], deadline: float) -> Received | None:
        """The first reply that match() accepts, waiting until deadline (time.monotonic());
        None if none came. Replies it passes over are stale ones to earlier, retried requests,
        and are dropped."""
        while True:
            while self._replies:
                r = self._replies.popleft()
                if match(r):
                    return r
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            self._pump(remaining)

    def take_telemetry(self, timeout_s: float) -> M.Telemetry | None:
        """The oldest TELEMETRY not yet taken, waiting up to timeout_s; None if none came."""
        return self._take(self._telemetry, timeout_s)

    def take_report(self, timeout_s: float) -> M.PhaseReport | None:
        """The oldest PHASE_REPORT not yet taken, waiting up to timeout_s; None if none came."""
        return self._take(self._reports, timeout_s)

    def clear_reports(self) -> None:
        """Drop the PHASE_REPORTs not yet taken (those of an earlier walk)."""
        self._reports.clear()

    def _take(self, queue: collections.deque, timeout_s: float):
        deadline = time.monotonic() + timeout_s
        while not queue:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            self._pump(remaining)
        return queue.popleft()

    # ---- requests ----

    def request(self, msg: M.Message, expect: type | tuple[type, ...], timeout_s: float | None = None) -> M.Message:
        """Send msg and return the reply of type expect, retrying on timeouts; an ERROR about
        msg raises RobotError."""
        timeout = self.timeout_s if timeout_s is None else timeout_s
        tries = 0
        for tries, try_s in self.tries(timeout):
            reply = self.request_once(msg, expect, try_s)
            if reply is not None:
                return reply
        raise LinkError(f"no answer to {msg.NAME.upper()} from {self.url} after {tries} tries "
                        f"within {(self.retries + 1) * timeout:g} s: is the robot on and the port right?")

    def tries(self, timeout_s: float) -> Iterator[tuple[int, float]]:
        """(try number, its timeout) for one request: `retries` + 1 tries of timeout_s, or once
        the link's round trip is measured, as many tries of its retransmission timeout as fit
        in that time, so a lossy but live link is asked again quickly. Ask for the next try
        only when this one timed out: that backs the timeout off."""
        budget_end = time.monotonic() + (self.retries + 1) * timeout_s
        tries = 0
        while tries <= self.retries or time.monotonic() < budget_end:
            tries += 1
            yield tries, min(timeout_s, self.rtt.rto_s)
            self.rtt.timed_out()  # reached only when that try timed out

    def request_once(self, msg: M.Message, expect, timeout: float,
                     after_send: Callable[[], None] | None = None) -> M.Message | None:
        """One try: send msg, wait up to timeout for its answer (None: none came); an ERROR
        about msg raises RobotError. after_send, when given, runs between the send and the wait
        (a test hook of the table upload)."""
        seq = self.send(msg)
        if after_send is not None:
            after_send()

        def match(r: Received) -> bool:
            return r.seq == seq and (isinstance(r.msg, expect) or
                                     (isinstance(r.msg, M.Error) and r.msg.about_id == msg.MSG_ID))

        sent_s = time.monotonic()
        reply = self.take_reply(match, sent_s + timeout)
        if reply is None:
            return None
        self.rtt.answered(time.monotonic() - sent_s)
        if isinstance(reply.msg, M.Error):
            e = reply.msg
            raise RobotError(f"robot refused {msg.NAME.upper()}: {err_name(e.code)} (detail {e.detail})",
                             e.code, e.detail)
        return reply.msg

    def hello(self) -> M.Info:
        """Who the firmware is (kept in `info`); SchemaMismatch when it speaks another schema."""
        info = self.request(M.Hello(), M.Info)
        self.info = info
        if info.schema_hash != M.SCHEMA_HASH:
            raise SchemaMismatch(f"the robot's firmware was built from schema 0x{info.schema_hash:08X}, this host "
                                 f"from 0x{M.SCHEMA_HASH:08X}: flash firmware built from this checkout")
        return info
