"""Host link: wire efficiency of a table upload, and the C parser's instructions per byte.

Figures:
  - wire efficiency = table bytes / bytes the host puts on the wire for BEGIN + CHUNKs + COMMIT
    (exact: the frames are encoded, not estimated), for a real-size DAQ table and a KTL table;
    and the time that takes at 57,600 baud 8N1, with and without the read-back;
  - the window that keeps the link busy across a USB-serial adapter's 16 ms latency;
  - instructions per byte of bq_parser_feed (firmware/core/frame.c) under valgrind callgrind,
    over a stream of the upload's chunk frames (x86-64, gcc -O2: a relative figure).
"""
from __future__ import annotations

import math
import re
import shutil
import subprocess
import tempfile
import zlib
from pathlib import Path

BAUD = 57600
BYTES_PER_S = BAUD / 10  # 8N1: 10 bit times per byte
USB_LATENCY_S = 0.016  # FTDI-style adapters hold received bytes up to 16 ms


def sample_table(experiences: int, ktl: bool) -> bytes:
    import numpy as np

    from bipedq import tablefile as T

    rng = np.random.default_rng(0)
    return T.encode_table(T.PolicyTable(
        q=rng.normal(0, 10, (experiences, 7, 82, 16)),
        bias_mean_cdeg=rng.normal(0, 300, (experiences, 7, 16, 7)),
        bias_var=rng.uniform(0, 100, (experiences, 7, 16, 7)),
        ktl_q=rng.normal(0, 1, (3, experiences)) if ktl else None, generation=1))


def upload_frames(table: bytes) -> tuple[list[bytes], list[bytes], list[bytes]]:
    """(host frames of the upload, the robot's TABLE_ACKs, its TABLE_DATA of the read-back)."""
    from bipedq_core import messages as M
    from bipedq_core.framing import encode_frame

    crc = zlib.crc32(table)
    host = [encode_frame(M.TableBegin(table_id=1, length=len(table), crc32=crc, generation=1), 1)]
    acks, data_back = [], []
    for i, off in enumerate(range(0, len(table), M.MAX_CHUNK)):
        data = table[off:off + M.MAX_CHUNK]
        host.append(encode_frame(M.TableChunk(table_id=1, offset=off, data=data), i & 0xFF))
        acks.append(encode_frame(M.TableAck(table_id=1, next_offset=off + len(data), active_generation=0), i & 0xFF))
        data_back.append(encode_frame(M.TableData(source=1, offset=off, data=data), i & 0xFF))
    host.append(encode_frame(M.TableCommit(table_id=1, crc32=crc), 2))
    return host, acks, data_back


def efficiency_report(name: str, table: bytes) -> None:
    from bipedq_core import messages as M

    host, acks, data_back = upload_frames(table)
    up = sum(map(len, host))
    chunk_wire = len(host[1])
    upload_s = up / BYTES_PER_S
    # The read-back's cost is its TABLE_DATA replies, robot -> host (the requests overlap them).
    back_s = sum(map(len, data_back)) / BYTES_PER_S
    print(f"{name}: {len(table)} table bytes in {len(host) - 2} chunks of {M.MAX_CHUNK}: "
          f"{up} wire bytes host->robot, wire efficiency {len(table) / up:.3f}")
    print(f"{name}: at {BAUD} baud 8N1 the upload takes {upload_s:.2f} s, "
          f"{upload_s + back_s:.2f} s with the read-back")
    if name.startswith("DAQ"):
        chunk_s = chunk_wire / BYTES_PER_S
        ack_s = len(acks[0]) / BYTES_PER_S
        rtt = chunk_s + ack_s + USB_LATENCY_S
        print(f"window: one {chunk_wire}-byte chunk frame is {chunk_s * 1000:.1f} ms on the wire; chunk + ack + "
              f"{USB_LATENCY_S * 1000:.0f} ms USB latency = {rtt * 1000:.1f} ms, so {math.ceil(rtt / chunk_s)} "
              f"chunks in flight keep the link busy (stop-and-wait reaches {chunk_s / rtt:.0%} of line rate)")


def parser_cost(stream: bytes, frames: int) -> None:
    from bipedq.paths import ROOT

    if shutil.which("valgrind") is None:
        print("parser: valgrind not installed (make setup installs it); skipped")
        return
    make = subprocess.run(["make", "-s", "-C", str(ROOT / "protocol/tests/c"), "bench"], capture_output=True, text=True)
    if make.returncode != 0:
        print(f"parser: building the driver failed:\n{make.stderr}")
        raise SystemExit(1)
    driver = ROOT / "protocol/tests/c/build/bench_parser"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "stream.bin"
        path.write_bytes(stream)
        run = subprocess.run(["valgrind", "--tool=callgrind", "--toggle-collect=feed_stream",
                              f"--callgrind-out-file={tmp}/cg.out", str(driver), str(path), str(frames)],
                             capture_output=True, text=True)
    if run.returncode != 0:
        print(f"parser: the driver failed ({run.returncode}):\n{run.stdout}{run.stderr[-2000:]}")
        raise SystemExit(1)
    m = re.search(r"Collected\s*:\s*(\d+)", run.stderr)
    if not m:
        print(f"parser: no callgrind count in its output:\n{run.stderr[-2000:]}")
        raise SystemExit(1)
    instructions = int(m.group(1))
    print(f"parser: {instructions} instructions for {len(stream)} wire bytes ({frames} frames) = "
          f"{instructions / len(stream):.1f} instructions per byte (callgrind, x86-64 gcc -O2, "
          f"COBS decode + CRC-16 included)")


def run(args) -> int:
    daq = sample_table(1, ktl=False)
    efficiency_report("DAQ table (E=1)", daq)
    efficiency_report("KTL table (E=3)", sample_table(3, ktl=True))
    host, _, _ = upload_frames(daq)
    chunks = host[1:-1]
    if getattr(args, "quick", False):
        chunks = chunks[:40]
    parser_cost(b"".join(chunks), len(chunks))
    return 0
