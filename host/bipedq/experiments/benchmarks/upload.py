"""Table uploads on the HIL rig: clean-link time, and through a proxy faulting 1% / 0.1% of bytes.

Figures, per firmware build present (native, QEMU): the median time of an upload + read-back
verify + commit of a 21,536-byte table over a clean link (the adaptive transfer keeps full
128-byte chunks there), then one upload through FaultSpec.uniform(p) each way (drop, corrupt,
duplicate, delay <= 5 ms; timeout 0.15 s: bipedq_rigs.rig.FaultRig.faulty_upload): completed or why
not, seconds, frames, mean chunk size, losses and timeouts per phase (~40 s native, ~70 s
QEMU). --quick: native only.
"""
from __future__ import annotations

import statistics
import time

CLEAN_UPLOADS = 3
FAULT_RATES = (0.01, 0.001)


def run(args) -> int:
    from bipedq import hil
    from bipedq.errors import UserError

    for kind in hil.FIRMWARES:
        try:
            hil.firmware_path(kind)
        except UserError as e:
            print(f"{kind}: {e}; skipped")
            continue
        if kind == "qemu" and getattr(args, "quick", False):
            print("qemu: skipped (--quick)")
            continue
        bench_board(kind)
    return 0


def bench_board(kind: str) -> None:
    from bipedq_rigs.rig import FaultRig
    from bipedq.tablefile import random_table_bytes   # the HIL tests' table (a real DAQ table's size)

    generation = 0
    with FaultRig(kind) as rig:
        clean_s = []
        for _ in range(CLEAN_UPLOADS):
            generation += 1
            table = random_table_bytes(generation)
            with rig.link() as link:
                started = time.monotonic()
                link.upload_table(table)
                clean_s.append(time.monotonic() - started)
                chunks = link.transfer_stats["upload"].mean_chunk
        print(f"{kind}: clean link, {len(table)}-byte table: upload + verify + commit median "
              f"{statistics.median(clean_s):.3f} s (min {min(clean_s):.3f}, n={CLEAN_UPLOADS}), mean chunk {chunks:.1f} B")
        for p in FAULT_RATES:
            generation += 1
            outcome, stats, seconds = rig.faulty_upload(p, random_table_bytes(generation))
            rig.set_faults()
            print(f"{kind}: {p:.1%} of each fault: {outcome} in {seconds:.1f} s")
            for s in stats.values():
                print(f"  {s.summary()}")
