"""A byte bridge between two file descriptors (pty masters, sockets): how `bipedq hil` joins the
firmware's host-link pty to the pty the host's RobotLink opens.

The copying loop is here; what happens to the bytes on the way is `_forward`'s, which passes
them as they are (the test rigs' fault proxy, bipedq_rigs.faultproxy, overrides it to drop,
corrupt, duplicate and delay them).
"""
from __future__ import annotations

import os
import select
import threading
import time
from dataclasses import dataclass

READ_BYTES = 4096


@dataclass
class Direction:
    """One way through the bridge: bytes read from src are written to dst."""
    src: int
    dst: int


class PtyBridge(threading.Thread):
    """Copies bytes a -> b and b -> a until stop().

    The endpoints are file descriptors the caller keeps open (for a pty, also keep its slave
    open, so a peer that dies and restarts does not make the master read fail)."""

    def __init__(self, fd_a: int, fd_b: int, name: str = "bridge"):
        super().__init__(daemon=True, name=name)
        self.a_to_b = self._direction(fd_a, fd_b, "a_to_b")
        self.b_to_a = self._direction(fd_b, fd_a, "b_to_a")
        self._lock = threading.Lock()
        self._halt = threading.Event()
        self.error: BaseException | None = None

    def _direction(self, src: int, dst: int, which: str) -> Direction:
        return Direction(src, dst)

    def run(self) -> None:
        fds = {self.a_to_b.src: self.a_to_b, self.b_to_a.src: self.b_to_a}
        try:
            while not self._halt.is_set():
                ready, _, _ = select.select(list(fds), [], [], 0.05)
                for fd in ready:
                    try:
                        data = os.read(fd, READ_BYTES)
                    except OSError:
                        time.sleep(0.01)  # a pty whose peer went away: wait for it to come back
                        continue
                    if data:
                        with self._lock:
                            self._forward(fds[fd], data)
        except BaseException as e:  # surfaced by stop(); a caller must not hang on a dead bridge
            self.error = e

    def _forward(self, d: Direction, data: bytes) -> None:
        """Pass `data` on (under the bridge's lock)."""
        write_all(d.dst, data)

    def stop(self) -> None:
        self._halt.set()
        self.join(2)
        if self.error:
            raise RuntimeError(f"{self.name} failed: {self.error}") from self.error


def write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        try:
            n = os.write(fd, view)
        except BlockingIOError:
            select.select([], [fd], [], 0.05)
            continue
        view = view[n:]
