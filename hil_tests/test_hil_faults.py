"""Uploads through a proxy that drops, corrupts, duplicates and delays bytes (issue 6 "Faults"):
the adaptive transfer (docs/protocol.md, "Adapting to the link") gets the table through and
verified at 1% of each fault on the native firmware; wherever an upload is given less time
than it needs, it fails with a clear error naming the byte it reached. Whatever happened, the
table in force afterwards (read back over a clean link) is a complete table, never a corrupt
one. `-s` prints the figures: attempts, completed, seconds, mean chunk size, frames, losses."""
from __future__ import annotations

import re
import time
import zlib

import pytest

from hil_support import random_table_bytes

from bipedq_core.messages import TableReadSource
from bipedq.hil import wait_active
from bipedq_rigs.rig import FaultRig

# (per-byte probability of each of the four faults, {board: (uploads, time limit per upload in
# s or None, must every upload complete?)}). At 1% a full 141-byte chunk frame arrives intact
# about once in 70 tries, so only the chunk size shrinking gets a table through; the native
# build does that in ~35 s. QEMU's emulated UART is ~10x slower per frame, too slow for this
# file's time budget at 1%: there a 10 s limit checks that a hopeless upload stops, clearly.
CASES = [
    (0.01, {"native": (1, None, True), "qemu": (1, 10.0, False)}),
    (0.001, {"native": (1, None, True), "qemu": (1, None, True)}),
]


def read_active(rig: FaultRig, maybe_generation: int):
    """The table in force, over a clean link; a commit that went through switches the table at
    the next control cycle, so give `maybe_generation` a moment to appear."""
    rig.set_faults()
    with rig.link(timeout_s=1.0) as link:
        status = wait_active(link, maybe_generation, timeout_s=1.0)
        data = link.read_table(TableReadSource.ACTIVE, length=status.active_length)
    return status, data


def faulty_upload(rig: FaultRig, p: float, table: bytes, time_limit_s: float | None) -> tuple[str, dict, float]:
    """rig.faulty_upload, and a failure must say where it stopped."""
    outcome, stats, seconds = rig.faulty_upload(p, table, time_limit_s)
    if outcome != "completed":
        assert re.search(r"at byte \d+ of \d+|differs from the file at byte \d+", outcome), \
            f"a failed upload must say where it stopped: {outcome}"
    return outcome, stats, seconds


@pytest.mark.parametrize("p, plan", CASES, ids=["1%", "0.1%"])
def test_uploads_through_a_faulty_link_complete_and_verify_or_fail_clearly(firmware, p, plan, capsys):
    uploads, time_limit_s, must_complete = plan[firmware]
    tables = {1: random_table_bytes(1)}
    results, figures = [], []
    with FaultRig(firmware, fault_seed=int(p * 1e4)) as rig:
        with rig.link() as link:
            clean_started = time.monotonic()
            link.upload_table(tables[1])
            clean_s = time.monotonic() - clean_started
        active = 1
        for _ in range(uploads):
            new = active + 1
            tables[new] = random_table_bytes(new)
            outcome, stats, seconds = faulty_upload(rig, p, tables[new], time_limit_s)
            status, data = read_active(rig, new)
            assert status.active_generation in (active, new)
            assert data == tables[status.active_generation], "the table in force is corrupt"
            assert status.active_crc32 == zlib.crc32(data)
            if outcome == "completed":
                assert status.active_generation == new, "an upload that reported success did not commit"
            results.append(outcome)
            figures.append((seconds, stats))
            active = status.active_generation
        counts = rig.proxy.b_to_a.counts
    with capsys.disabled():
        print(f"\n{firmware} at {p:.1%} per fault: {sum(r == 'completed' for r in results)}/{uploads} uploads "
              f"completed (clean-link upload {clean_s:.2f} s); to firmware: {counts.dropped} dropped, "
              f"{counts.corrupted} corrupted, {counts.duplicated} duplicated, {counts.delayed} delayed of "
              f"{counts.bytes_in} bytes")
        for (seconds, stats), outcome in zip(figures, results):
            phases = "; ".join(s.summary() for s in stats.values())
            print(f"  {outcome[:110]} in {seconds:.1f} s; {phases}")
    if must_complete:
        assert all(r == "completed" for r in results), results
