"""The fault proxy itself: a faithful bridge with no faults, and the faults it claims at the rates asked."""
from __future__ import annotations

import os
import random
import select
import time

import pytest

from bipedq_rigs.faultproxy import FaultCounts, FaultProxy, FaultSpec, apply_faults
from bipedq.hil import Pty


def read_exactly(fd: int, n: int, timeout_s: float = 10.0) -> bytes:
    out = bytearray()
    deadline = time.monotonic() + timeout_s
    while len(out) < n and time.monotonic() < deadline:
        r, _, _ = select.select([fd], [], [], 0.05)
        if r:
            out += os.read(fd, n - len(out))
    return bytes(out)


def test_without_faults_the_proxy_is_a_transparent_bridge_both_ways():
    a, b = Pty(), Pty()
    proxy = FaultProxy(a.master, b.master)
    proxy.start()
    try:
        payload = bytes(random.Random(1).randrange(256) for _ in range(20000))
        os.write(a.slave, payload[:3000])     # firmware side -> host side
        assert read_exactly(b.slave, 3000) == payload[:3000]
        os.write(b.slave, payload[3000:6000])  # host side -> firmware side
        assert read_exactly(a.slave, 3000) == payload[3000:6000]
        proxy.inject_to_a(b"garbage")
        assert read_exactly(a.slave, 7) == b"garbage"
    finally:
        proxy.stop()
        a.close()
        b.close()


def test_each_fault_happens_at_its_rate():
    rng = random.Random(7)
    counts = FaultCounts()
    data = bytes(rng.randrange(256) for _ in range(100_000))
    out = apply_faults(data, FaultSpec.uniform(0.01), rng, counts)
    for n in (counts.dropped, counts.corrupted, counts.duplicated, counts.delayed):
        assert 800 < n < 1200  # 1% of 100k, well inside 4 sigma
    sent = b"".join(p for p in out if isinstance(p, bytes))
    assert len(sent) == len(data) - counts.dropped + counts.duplicated == counts.bytes_out
    assert sum(1 for p in out if isinstance(p, float)) == counts.delayed


def test_probabilities_outside_0_1_are_refused():
    with pytest.raises(ValueError, match="drop"):
        FaultSpec(drop=1.5)
