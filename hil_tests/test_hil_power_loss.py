"""Power loss during uploads: SIGKILL the firmware at a random moment of an upload (chunks,
read-back or commit), boot it again on the same flash file, and check that the table in force
is the previous one, intact, or the new one, complete: never a mix, never nothing.

After a cut that left the previous table in force, the next trial resumes the same upload (the
firmware keeps the open transfer; BEGIN with the same table resumes it), so the cuts walk
through every stage of an upload, commit included."""
from __future__ import annotations

import random
import threading
import time
import zlib

import pytest

from hil_support import random_table_bytes, require_firmware

from bipedq_core.messages import TableReadSource
from bipedq.hil import HilRig
from bipedq.link.client import LinkError

# 50 cuts of each: the native build and the QEMU image (whose uploads take about 2 s through
# its emulated USART).
TRIALS = {"native": 50, "qemu": 50}
# Reading the whole table back costs 0.6 s through QEMU's USART: there the firmware's own boot-time
# CRC-32 of the slot is checked every trial and the bytes every FULL_READ_EVERY trials.
FULL_READ_EVERY = {"native": 1, "qemu": 5}


def upload_in_background(rig: HilRig, data: bytes) -> threading.Thread:
    def run():
        try:
            with rig.link(timeout_s=0.1, retries=1) as link:
                link.upload_table(data)
        except (LinkError, OSError):
            pass  # the power went out under it: expected

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


@pytest.mark.parametrize("kind", ["native", "qemu"])
def test_random_power_cuts_during_uploads_leave_old_or_new_table(kind, capsys):
    require_firmware(kind)
    rng = random.Random(2026)
    tables = {1: random_table_bytes(1)}
    outcomes = {"previous kept": 0, "new complete": 0}
    full_reads = 0
    with HilRig(kind) as rig:
        t0 = time.monotonic()  # timed as the trials run it: thread, open, hello, upload, commit
        upload_in_background(rig, tables[1]).join(30)
        upload_s = time.monotonic() - t0
        active, new = 1, 2
        tables[new] = random_table_bytes(new)
        for trial in range(TRIALS[kind]):
            th = upload_in_background(rig, tables[new])
            time.sleep(rng.uniform(0.0, 1.5 * upload_s))  # anywhere in the upload, commit included
            rig.power_cut()
            th.join(10)
            assert not th.is_alive()
            rig.power_on()
            with rig.link(timeout_s=1.0) as link:
                status = link.table_status()
                generation = status.active_generation
                assert generation in (active, new), f"trial {trial}: generation {generation} in force"
                assert status.active_length == len(tables[generation])
                assert status.active_crc32 == zlib.crc32(tables[generation]), f"trial {trial}: CRC of the slot"
                if trial % FULL_READ_EVERY[kind] == 0 or trial == TRIALS[kind] - 1:
                    data = link.read_table(TableReadSource.ACTIVE, length=status.active_length)
                    assert data == tables[generation], f"trial {trial}: the table in force is not generation {generation}'s"
                    full_reads += 1
            if generation == new:
                outcomes["new complete"] += 1
                active, new = new, new + 1
                tables[new] = random_table_bytes(new)
            else:
                outcomes["previous kept"] += 1
    with capsys.disabled():
        print(f"\n{kind}: {TRIALS[kind]} power cuts during uploads of {len(tables[1])} bytes (one upload "
              f"{upload_s:.2f} s): {outcomes}; {full_reads} full read-backs, every one equal")
    assert outcomes["previous kept"] > 0 and outcomes["new complete"] > 0, "cuts never fell on both sides of a commit"
