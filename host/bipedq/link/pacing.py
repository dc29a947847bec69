"""How fast the link sends: the retransmission timeout (RFC 6298) and, for a table transfer,
the chunk size and window (AIMD, as TCP's congestion window).

Pure arithmetic over round-trip samples and a clock: no port, no frames. The clock is a
callable returning seconds (time.monotonic by default), so tests step it by hand.
"""
from __future__ import annotations

import time
from typing import Callable

from bipedq_core import messages as M

MIN_CHUNK = 16      # bytes: the smallest chunk (or read) the adaptive transfer shrinks to
CHUNK_GROWTH = 16   # bytes added to the chunk size ... (additive increase)
GROW_AFTER = 4      # ... per this many frames answered in a row
RTO_MIN_S = 0.01    # the shortest retransmission timeout: scheduling jitter on a busy host
MAX_BACKOFF = 2     # the timeout doubles per consecutive timeout up to 4x: losses here are noise, not congestion

Clock = Callable[[], float]  # seconds, monotonic


class RtoEstimator:
    """The retransmission timeout from measured round trips, RFC 6298 section 2 with
    K = 4, alpha = 1/8, beta = 1/4 and no clock granularity term, between RTO_MIN_S (not the
    RFC's 1 s: this is a serial line, not the Internet) and cap_s, the link's timeout, which is
    also the RTO before the first sample. Each consecutive timeout doubles it (section 5.5), up
    to MAX_BACKOFF times; a sample ends the backoff. Samples are exact (every send has its own
    seq), so Karn's rule has nothing to discard."""

    def __init__(self, cap_s: float) -> None:
        self.cap_s = cap_s
        self.srtt_s: float | None = None
        self.rttvar_s = 0.0
        self.backoff = 0  # consecutive timeouts

    @property
    def rto_s(self) -> float:
        base = self.cap_s if self.srtt_s is None else self.srtt_s + 4 * self.rttvar_s  # RFC 6298 (2.2), (2.3)
        return min(self.cap_s, max(RTO_MIN_S, base) * 2 ** min(self.backoff, MAX_BACKOFF))  # (5.5)

    def answered(self, rtt_s: float) -> None:
        """A round-trip sample R."""
        if self.srtt_s is None:  # (2.2): SRTT <- R, RTTVAR <- R/2
            self.srtt_s, self.rttvar_s = rtt_s, rtt_s / 2
        else:  # (2.3): RTTVAR first, from the old SRTT
            self.rttvar_s = 0.75 * self.rttvar_s + 0.25 * abs(self.srtt_s - rtt_s)
            self.srtt_s = 0.875 * self.srtt_s + 0.125 * rtt_s
        self.backoff = 0

    def timed_out(self) -> None:
        self.backoff += 1


class Pace:
    """Chunk size and retransmission timeout of one transfer phase, adapted to the link.

    The chance that a frame arrives intact falls geometrically with its length (0.97^140 at 1%
    drop + 1% corrupt + 1% duplicate per byte), so on a noisy link small frames carry more:
    AIMD, as TCP's congestion window: halve the size on each loss, add CHUNK_GROWTH bytes per
    GROW_AFTER frames answered in a row, between MIN_CHUNK and max_chunk (a clean link stays at
    max_chunk). The window is kept in wire bytes, `window` full chunk frames' worth (each
    frame adds frame_overhead bytes to its data): the firmware's receive buffer holds no more
    than before, and small chunks keep the line as busy as big ones. The timeout is `rtt`'s
    (RtoEstimator); the link counts as dead after `retries` + 1 timeout_s without progress, as
    a plain request does."""

    def __init__(self, timeout_s: float, retries: int, window: int, frame_overhead: int,
                 max_chunk: int = M.MAX_CHUNK, clock: Clock = time.monotonic) -> None:
        self.max_chunk = max_chunk
        self.size = max_chunk
        self.frame_overhead = frame_overhead
        self.window_wire = window * (max_chunk + frame_overhead)
        self.rtt = RtoEstimator(timeout_s)
        self.stall_s = (retries + 1) * timeout_s  # as long as `retries` full timeouts of a dead link
        self._clock = clock
        self.last_progress_s = clock()
        self.streak = 0  # frames answered since the last loss

    def room(self, wire_in_flight: int) -> bool:
        """Whether one more frame of `size` fits beside wire_in_flight bytes (always when none)."""
        if not wire_in_flight:
            return True
        return wire_in_flight + self.size + self.frame_overhead <= self.window_wire

    @property
    def rto_s(self) -> float:
        return self.rtt.rto_s

    def answered(self, rtt_s: float) -> None:
        self.rtt.answered(rtt_s)

    def progressed(self) -> None:
        """A frame moved the transfer on: additive increase."""
        self.streak += 1
        if self.streak % GROW_AFTER == 0:
            self.size = min(self.max_chunk, self.size + CHUNK_GROWTH)
        self.last_progress_s = self._clock()

    def lost(self) -> None:
        """A frame (or its answer) was lost: multiplicative decrease."""
        self.size = max(MIN_CHUNK, self.size // 2)
        self.streak = 0

    def timed_out(self) -> bool:
        """Shrinks and backs off; True when nothing progressed for stall_s: the link is dead."""
        self.lost()
        self.rtt.timed_out()
        return self._clock() - self.last_progress_s > self.stall_s
