"""Seed corpora for the fuzz targets, made from protocol/vectors/*.json and real host requests.

usage: make_seeds.py OUT_DIR          writes OUT_DIR/fuzz_frame/* and OUT_DIR/fuzz_robot/*
       make_seeds.py --regressions     rewrites the must-cover inputs in regressions/ (committed)
"""
from __future__ import annotations

import hashlib
import json
import sys
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "protocol"))   # bipedq_core, as python firmware/fuzz/make_seeds.py

from bipedq_core import messages as M  # noqa: E402
from bipedq_core.framing import encode_frame  # noqa: E402

CYCLE = b"\xff\xff\xff"  # fuzz_robot runs a control cycle at this mark


def frame_seeds() -> list[bytes]:
    vectors = ROOT / "protocol" / "vectors"
    frames = json.loads((vectors / "frames.json").read_text())["frames"]
    errors = json.loads((vectors / "frame_errors.json").read_text())["vectors"]
    seeds = [bytes.fromhex(v["wire_hex"]) for v in frames + errors]
    seeds.append(b"".join(seeds[:len(frames)]))
    return seeds


def requests(*msgs: M.Message) -> bytes:
    return b"".join(encode_frame(m, i + 1) for i, m in enumerate(msgs))


def upload(table: bytes, generation: int, commit: bool = True) -> list[M.Message]:
    crc = zlib.crc32(table)
    msgs: list[M.Message] = [M.TableBegin(table_id=1, length=len(table), crc32=crc, generation=generation)]
    for off in range(0, len(table), M.MAX_CHUNK):
        msgs.append(M.TableChunk(table_id=1, offset=off, data=table[off:off + M.MAX_CHUNK]))
    msgs.append(M.TableRead(source=M.TableReadSource.PENDING, offset=0, length=min(len(table), M.MAX_CHUNK)))
    msgs.append(M.TableStatusRequest())
    if commit:
        msgs.append(M.TableCommit(table_id=1, crc32=crc))
    return msgs


def robot_seeds() -> list[bytes]:
    small = bytes(range(256)) + b"BQQT" * 20
    return [
        requests(M.Hello(), M.Ping(token=7), M.TableStatusRequest()),
        requests(M.SetMode(mode=M.Mode.STAND)) + CYCLE + requests(M.SetTelemetry(divider=1)) + CYCLE + CYCLE,
        requests(M.SetMode(mode=M.Mode.WALK), M.SetMode(mode=9), M.SetMode(mode=M.Mode.STOP)) + CYCLE,
        requests(*upload(small, 1)) + CYCLE + requests(M.TableRead(source=0, offset=0, length=128)),
        requests(*upload(small, 2, commit=False), M.TableAbort(table_id=1), M.TableCommit(table_id=1, crc32=0)),
        requests(M.TableBegin(table_id=1, length=300, crc32=1, generation=1),
                 M.TableChunk(table_id=1, offset=128, data=b"\x01" * 128),
                 M.TableChunk(table_id=1, offset=0, data=b"\x02" * 128),
                 M.TableChunk(table_id=1, offset=0, data=b"\x02" * 128),
                 M.TableChunk(table_id=1, offset=256, data=b"\x03" * 100),
                 M.TableBegin(table_id=2, length=300, crc32=1, generation=1),
                 M.TableBegin(table_id=1, length=1 << 30, crc32=1, generation=1),
                 M.TableRead(source=1, offset=250, length=128)),
        requests(M.Pong(), M.Telemetry(), M.Error()),
    ]


def write(out: Path, name: str, seeds: list[bytes]) -> None:
    d = out / name
    d.mkdir(parents=True, exist_ok=True)
    for s in seeds:
        (d / hashlib.sha1(s).hexdigest()).write_bytes(s)


def must_cover() -> dict[str, dict[str, bytes]]:
    """Paths random mutation rarely reaches, replayed by every smoke run: a whole valid table
    uploaded, committed and switched in at a cycle, then walked; the largest frames."""
    import numpy as np

    from bipedq import tablefile

    table = tablefile.encode_table(tablefile.PolicyTable(
        q=np.zeros((1, 7, 82, 16)), bias_mean_cdeg=np.zeros((1, 7, 16, 7)), bias_var=np.zeros((1, 7, 16, 7)),
        ktl_q=None, generation=1))
    walk = requests(M.SetTelemetry(divider=1), M.SetMode(mode=M.Mode.WALK)) + CYCLE * 4
    return {
        "fuzz_robot": {
            "upload_commit_switch_walk": requests(*upload(table, 1)) + CYCLE + walk,
            "upload_twice_resume": requests(*upload(table, 1, commit=False)[:40], *upload(table, 1)) + CYCLE,
        },
        "fuzz_frame": {
            "largest_frame_all_zero": encode_frame(M.TableChunk(table_id=0, offset=0, data=bytes(M.MAX_CHUNK)), 0),
            "largest_frame_no_zero": encode_frame(M.TableChunk(table_id=1, offset=0x01010101, data=b"\x01" * 128), 1),
        },
    }


def main() -> int:
    if sys.argv[1:] == ["--regressions"]:
        for target, inputs in must_cover().items():
            d = Path(__file__).parent / "regressions" / target
            d.mkdir(parents=True, exist_ok=True)
            for name, data in inputs.items():
                (d / name).write_bytes(data)
        return 0
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(sys.argv[1])
    write(out, "fuzz_frame", frame_seeds())
    write(out, "fuzz_robot", robot_seeds())
    return 0


if __name__ == "__main__":
    sys.exit(main())
