"""A byte-level proxy between two file descriptors (pty masters, sockets) that can drop,
corrupt, duplicate and delay bytes, each with its own probability, per direction.

The HIL tests put it between the host and the firmware's host link (bipedq_rigs.rig.FaultRig):
a lossy Bluetooth link and a flaky USB adapter do exactly these four things to a byte stream.
With no faults it is bipedq.bridge.PtyBridge, the plain bridge `bipedq hil` uses.
"""
from __future__ import annotations

import random
import time
from dataclasses import dataclass, field

from bipedq.bridge import READ_BYTES, Direction, PtyBridge, write_all


@dataclass(frozen=True)
class FaultSpec:
    """Per-byte fault probabilities for one direction of the link."""

    drop: float = 0.0        # the byte never arrives
    corrupt: float = 0.0     # one random bit of the byte flips
    duplicate: float = 0.0   # the byte arrives twice
    delay: float = 0.0       # the stream pauses before the byte
    delay_max_s: float = 0.02

    def __post_init__(self):
        for name in ("drop", "corrupt", "duplicate", "delay"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"fault probability {name}={p} is not in [0, 1]")

    @classmethod
    def uniform(cls, p: float, delay_max_s: float = 0.02) -> "FaultSpec":
        return cls(drop=p, corrupt=p, duplicate=p, delay=p, delay_max_s=delay_max_s)

    @property
    def any(self) -> bool:
        return any((self.drop, self.corrupt, self.duplicate, self.delay))


@dataclass
class FaultCounts:
    bytes_in: int = 0
    bytes_out: int = 0
    dropped: int = 0
    corrupted: int = 0
    duplicated: int = 0
    delayed: int = 0


def apply_faults(data: bytes, spec: FaultSpec, rng: random.Random, counts: FaultCounts) -> list[bytes | float]:
    """The bytes as they leave the proxy: a list of byte strings and pauses (seconds)."""
    counts.bytes_in += len(data)
    if not spec.any:
        counts.bytes_out += len(data)
        return [data]
    out: list[bytes | float] = []
    run = bytearray()
    for b in data:
        if rng.random() < spec.delay:
            counts.delayed += 1
            if run:
                out.append(bytes(run))
                run.clear()
            out.append(rng.uniform(0.0, spec.delay_max_s))
        if rng.random() < spec.drop:
            counts.dropped += 1
            continue
        if rng.random() < spec.corrupt:
            counts.corrupted += 1
            b ^= 1 << rng.randrange(8)
        run.append(b)
        if rng.random() < spec.duplicate:
            counts.duplicated += 1
            run.append(b)
    if run:
        out.append(bytes(run))
    counts.bytes_out += sum(len(p) for p in out if isinstance(p, bytes))
    return out


@dataclass
class _Direction(Direction):
    spec: FaultSpec = field(default_factory=lambda: FaultSpec())
    counts: FaultCounts = field(default_factory=FaultCounts)


class FaultProxy(PtyBridge):
    """Copies bytes a -> b and b -> a until stop(), applying `to_b` and `to_a` faults.

    The endpoints are file descriptors the caller keeps open (for a pty, also keep its slave
    open, so a peer that dies and restarts does not make the master read fail)."""

    def __init__(self, fd_a: int, fd_b: int, to_b: FaultSpec | None = None, to_a: FaultSpec | None = None,
                 seed: int = 0):
        super().__init__(fd_a, fd_b, name="faultproxy")
        self.set_faults(to_b, to_a)
        self.rng = random.Random(seed)

    def _direction(self, src: int, dst: int, which: str) -> _Direction:
        return _Direction(src, dst)

    def set_faults(self, to_b: FaultSpec | None = None, to_a: FaultSpec | None = None) -> None:
        with self._lock:
            self.a_to_b.spec = to_b or FaultSpec()
            self.b_to_a.spec = to_a or FaultSpec()

    def inject_to_a(self, data: bytes) -> None:
        """Write bytes towards endpoint a (e.g. garbage onto the firmware's host link). The lock
        is taken per piece, so traffic from a keeps flowing while a slow reader drains them."""
        for at in range(0, len(data), READ_BYTES):
            with self._lock:
                write_all(self.b_to_a.dst, data[at: at + READ_BYTES])

    def _forward(self, d: _Direction, data: bytes) -> None:
        for part in apply_faults(data, d.spec, self.rng, d.counts):
            if isinstance(part, float):
                time.sleep(part)
            else:
                write_all(d.dst, part)
