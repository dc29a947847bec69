"""The host side of the link: RobotLink, the robot's requests (hello, status, mode, telemetry,
the host-driven walk, the table transfer) over any pyserial URL (/dev/ttyUSB0, socket://,
loop://).

The layers under it, each built on the one below and none importing one above: port.py
(LinkPort: open, write bytes, read bytes), channel.py (Channel: one request, its reply,
retries with a timeout from the measured round trip, sequence numbers; TELEMETRY, PHASE_REPORT
and unsolicited ERRORs set aside) and transfer.py (TableTransfer: the windowed table upload and
read over the channel's requests); as DynamixelSDK's PortHandler, PacketHandler and
GroupSyncRead. `link.channel` is the channel, for a caller that needs its requests themselves.
"""
from __future__ import annotations

import collections
import secrets
from typing import Callable, Iterator

from bipedq_core import messages as M
from bipedq_core.framing import Framer
from bipedq.link.port import LinkError, LinkPort
from bipedq.link.channel import TELEMETRY_BACKLOG, Channel, RobotError, SchemaMismatch, err_name
from bipedq.link.transfer import BUSY_RETRY_S, POLICY_TABLE_ID, TableTransfer, TransferStats, table_generation

# Re-exported: the names callers import from here.
__all__ = ["BUSY_RETRY_S", "POLICY_TABLE_ID", "TELEMETRY_BACKLOG", "LinkError", "RobotError", "RobotLink",
           "SchemaMismatch", "err_name", "table_generation"]


class RobotLink:
    """One connection to the firmware. Use as a context manager, or call close()."""

    def __init__(self, url: str, baud: int = 57600, timeout_s: float = 1.0, retries: int = 5) -> None:
        self.channel = Channel(LinkPort(url, baud), timeout_s, retries)
        self._tables = TableTransfer(self.channel)

    # ---- the channel's state, under the names RobotLink always had ----

    @property
    def url(self) -> str:
        return self.channel.url

    @property
    def timeout_s(self) -> float:
        return self.channel.timeout_s

    @timeout_s.setter
    def timeout_s(self, value: float) -> None:
        self.channel.timeout_s = value

    @property
    def retries(self) -> int:
        return self.channel.retries

    @retries.setter
    def retries(self, value: int) -> None:
        self.channel.retries = value

    @property
    def framer(self) -> Framer:
        return self.channel.framer

    @property
    def info(self) -> M.Info | None:
        return self.channel.info

    @property
    def faults(self) -> collections.deque[M.Error]:
        """Unsolicited ERRORs (about_id 0), oldest first."""
        return self.channel.faults

    @property
    def transfer_stats(self) -> dict[str, TransferStats]:
        """Of the last upload_table or read_table, by phase."""
        return self._tables.stats

    # ---- lifetime ----

    def close(self) -> None:
        self.channel.close()

    def __enter__(self) -> RobotLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- requests ----

    def send(self, msg: M.Message) -> int:
        """Send one message; returns its seq."""
        return self.channel.send(msg)

    def request(self, msg: M.Message, expect: type | tuple[type, ...], timeout_s: float | None = None) -> M.Message:
        """Send msg and return the reply of type expect, retrying on timeouts; an ERROR about
        msg raises RobotError."""
        return self.channel.request(msg, expect, timeout_s)

    def hello(self) -> M.Info:
        """Who the firmware is; SchemaMismatch when it speaks another schema."""
        return self.channel.hello()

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
        return self._tables.status()

    def telemetry(self, timeout_s: float | None = None) -> Iterator[M.Telemetry]:
        """TELEMETRY frames as they arrive (oldest first); the iterator ends when none arrived
        for timeout_s (default: the link's timeout)."""
        gap = self.timeout_s if timeout_s is None else timeout_s
        while (t := self.channel.take_telemetry(gap)) is not None:
            yield t

    # ---- host-driven walk (docs/protocol.md "Host-driven walk") ----

    def episode_start(self, wait_ms: int = 0, on_host_lost: M.HostLostAction | int = M.HostLostAction.STAND
                      ) -> M.ModeState:
        """Begin a host-driven walk from settling: a PHASE_REPORT then comes at each phase start
        (phase_report()), to be answered by phase_action() within wait_ms (0: the firmware's
        default). Reports still queued from an earlier walk are dropped."""
        if not 0 <= wait_ms <= 255:
            raise LinkError(f"wait_ms {wait_ms} is outside 0..255")
        state = self.request(M.EpisodeStart(wait_ms=wait_ms, on_host_lost=int(on_host_lost)), M.ModeState)
        self.channel.clear_reports()
        return state

    def episode_stop(self) -> M.ModeState:
        """End a host-driven walk: the robot stands at once."""
        return self.request(M.EpisodeStop(), M.ModeState)

    def phase_action(self, step: int, action: int, bias_cdeg) -> None:
        """Answer the PHASE_REPORT of `step` (no reply: the next report says whether it was in
        time). bias_cdeg: 7 ints."""
        self.send(M.PhaseAction(step=step, action=action, bias_cdeg=tuple(int(b) for b in bias_cdeg)))

    def host_alive(self) -> None:
        """Tell a host-driven walk the host is there (no reply): sent while a report is
        overdue, so that a lost answer or report costs steps, not the walk."""
        self.send(M.HostAlive())

    def phase_report(self, timeout_s: float) -> M.PhaseReport | None:
        """The oldest PHASE_REPORT not yet taken, waiting up to timeout_s; None if none came."""
        return self.channel.take_report(timeout_s)

    # ---- table transfer (transfer.TableTransfer) ----

    def upload_table(self, table: bytes, generation: int | None = None, window: int | None = None,
                     progress: Callable[[int, int], None] | None = None,
                     time_limit_s: float | None = None) -> M.TableAck:
        """Upload, verify by read-back and commit a table file's bytes; returns the commit's ack.
        The chunk size adapts to the link (see pacing.Pace); the whole upload gives up after
        time_limit_s (default: transfer.transfer_time_limit_s), naming the byte it reached. A
        slot that reads back wrong is aborted and uploaded afresh (transfer.WRONG_SLOT_RESTARTS),
        never committed."""
        return self._tables.upload(table, generation, window, progress, time_limit_s)

    def abort_table(self) -> M.TableAck:
        return self._tables.abort()

    def read_table(self, source: M.TableReadSource | int = M.TableReadSource.ACTIVE, length: int | None = None,
                   window: int | None = None, time_limit_s: float | None = None) -> bytes:
        """Read a slot back with TABLE_READs; length defaults to the slot's. The read length
        adapts to the link like the upload's chunks; gives up after time_limit_s."""
        return self._tables.read(source, length, window, time_limit_s)
