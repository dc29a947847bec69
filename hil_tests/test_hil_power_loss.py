"""Power loss during uploads: SIGKILL the firmware at a drawn point of an upload (chunks,
read-back or commit), boot it again on the same flash file, and check that the table in force
is the previous one, intact, or the new one, complete: never a mix, never nothing.

Each trial's cut point is drawn from a seeded rng as a point in the upload's progress, not as a
time: the upload thread stops there (a progress or on_stage callback), and the test thread cuts
the power while it waits. So no wall-clock timing decides where a cut falls, and the same seed
gives the same cut points on any machine, however loaded.

After a cut that left the previous table in force, the next trial resumes the same upload (the
firmware keeps the open transfer; BEGIN with the same table resumes it), so the cuts walk
through every stage of an upload, commit included."""
from __future__ import annotations

import math
import random
import threading
import time
import zlib
from collections import Counter

import pytest

from hil_support import random_table_bytes, require_firmware

from bipedq_core.messages import TableReadSource
from bipedq_rigs.rig import FaultRig
from bipedq.link import transfer

# 50 cuts of each: the native build and the QEMU image (whose uploads take about 2 s through
# its emulated USART).
TRIALS = {"native": 50, "qemu": 50}
# Reading the whole table back costs 0.6 s through QEMU's USART: there the firmware's own boot-time
# CRC-32 of the slot is checked every trial and the bytes every FULL_READ_EVERY trials.
FULL_READ_EVERY = {"native": 1, "qemu": 5}
# Where a cut falls, and how often: "chunks" when the acknowledged offset first reaches a drawn
# point between where the upload resumed and its end; transfer.UPLOAD_STAGES by name; "committed"
# once the commit's ack has been read. Before "commit_sent" the previous table must stay in force,
# after "committed" the new one must be; at "commit_sent" either may.
CUT_STAGES = {"chunks": 0.5, "chunks_done": 0.1, "verified": 0.1, "commit_sent": 0.15, "committed": 0.15}
BEFORE_COMMIT = ("chunks", "chunks_done", "verified")
SAFETY_S = 60.0  # a safety limit on waits for the upload thread, never a speed figure


class PowerCut(Exception):
    """Raised in the upload thread once the power is out: the upload ends where it stood."""


class CutPoint:
    """One trial's drawn cut point. The upload thread calls reached() there; it tells the test
    thread (which cuts the power), waits until the cut is done, and abandons the upload."""

    def __init__(self, rng: random.Random):
        self.stage = rng.choices(list(CUT_STAGES), weights=list(CUT_STAGES.values()))[0]
        self.fraction = rng.random()  # of the way from where the upload resumed to its end
        self.offset: int | None = None  # the byte offset that fraction makes, once the upload resumed
        self.stopped = threading.Event()  # set by the upload thread: at its point, or ended without it
        self.cut_done = threading.Event()  # set by the test thread once the power is out
        self.at_point = False
        self.error: BaseException | None = None

    def progress(self, acked: int, total: int) -> None:
        if self.stage != "chunks":
            return
        if self.offset is None:  # the first call: where BEGIN resumed
            self.offset = acked + math.ceil(self.fraction * (total - acked))
        if acked >= self.offset:
            self.reached()

    def on_stage(self, name: str) -> None:
        if name == self.stage:
            self.reached()

    def reached(self) -> None:
        self.at_point = True
        self.stopped.set()
        if not self.cut_done.wait(SAFETY_S):
            raise AssertionError("the test thread never cut the power")
        raise PowerCut


def upload_in_background(rig: FaultRig, data: bytes, cut: CutPoint) -> threading.Thread:
    def run():
        try:
            with rig.link() as link:
                transfer.TableTransfer(link.channel).upload(data, progress=cut.progress, on_stage=cut.on_stage)
            if cut.stage == "committed":
                cut.reached()  # the commit's ack has been read: the power goes out now
        except PowerCut:
            pass
        except BaseException as exc:  # noqa: BLE001  (reported by the test thread)
            cut.error = exc
        finally:
            cut.stopped.set()

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


@pytest.mark.parametrize("kind", ["native", "qemu"])
def test_random_power_cuts_during_uploads_leave_old_or_new_table(kind, capsys):
    require_firmware(kind)
    rng = random.Random(2026)
    cuts = [CutPoint(rng) for _ in range(TRIALS[kind])]
    tables = {1: random_table_bytes(1)}
    outcomes = {"previous kept": 0, "new complete": 0}
    by_stage: Counter[tuple[str, str]] = Counter()
    full_reads = 0
    with FaultRig(kind) as rig:
        t0 = time.monotonic()
        with rig.link() as link:
            link.upload_table(tables[1])
        upload_s = time.monotonic() - t0  # shown, never asserted
        active, new = 1, 2
        tables[new] = random_table_bytes(new)
        for trial, cut in enumerate(cuts):
            th = upload_in_background(rig, tables[new], cut)
            assert cut.stopped.wait(SAFETY_S), f"trial {trial}: the upload reached no point in {SAFETY_S:g} s"
            assert cut.at_point, f"trial {trial}: the upload ended before its cut point ({cut.stage}): {cut.error!r}"
            rig.power_cut()
            cut.cut_done.set()
            th.join(SAFETY_S)
            assert not th.is_alive()
            assert cut.error is None, f"trial {trial}: the upload failed after its cut: {cut.error!r}"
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
            if cut.stage in BEFORE_COMMIT:
                assert generation == active, f"trial {trial}: a cut at {cut.stage}, before any commit, changed the table"
            if cut.stage == "committed":
                assert generation == new, f"trial {trial}: the commit was acknowledged, then lost in the power cut"
            if generation == new:
                outcomes["new complete"] += 1
                by_stage[cut.stage, "new"] += 1
                active, new = new, new + 1
                tables[new] = random_table_bytes(new)
            else:
                outcomes["previous kept"] += 1
                by_stage[cut.stage, "previous"] += 1
    with capsys.disabled():
        print(f"\n{kind}: {TRIALS[kind]} power cuts during uploads of {len(tables[1])} bytes (one upload "
              f"{upload_s:.2f} s): {outcomes}; by stage {dict(sorted(by_stage.items()))}; "
              f"{full_reads} full read-backs, every one equal")
    assert outcomes["previous kept"] > 0 and outcomes["new complete"] > 0, "cuts never fell on both sides of a commit"
