"""RobotLink against an in-process fake firmware (protocol_fake_robot.py) over a socket: the
requests, the schema check, and a table upload that survives loss, duplication, interruption
and a lost commit ack. (The real firmware is exercised by hil_tests.)"""
from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from protocol_fake_robot import FakeRobot  # noqa: E402

from bipedq import tablefile as T  # noqa: E402
from bipedq_core import messages as M  # noqa: E402
from bipedq.link.client import LinkError, RobotError, RobotLink, SchemaMismatch  # noqa: E402


def table_bytes(generation=5, seed=0) -> bytes:
    rng = np.random.default_rng(seed)
    return T.encode_table(T.PolicyTable(q=rng.normal(0, 3, (1, 7, 82, 16)),
                                        bias_mean_cdeg=rng.normal(0, 100, (1, 7, 16, 7)),
                                        bias_var=rng.uniform(0, 9, (1, 7, 16, 7)), ktl_q=None,
                                        generation=generation))


@pytest.fixture
def robot():
    fake = FakeRobot()
    yield fake
    fake.close()


def connect(fake: FakeRobot, timeout_s=0.5, retries=5) -> RobotLink:
    return RobotLink(fake.url, timeout_s=timeout_s, retries=retries)


def test_hello_ping_mode_and_status(robot):
    with connect(robot) as link:
        info = link.hello()
        assert info.schema_hash == M.SCHEMA_HASH and info.rx_window == 2
        assert link.ping(0xCAFEF00D).token == 0xCAFEF00D
        assert link.set_mode(M.Mode.STAND).mode == M.Mode.STAND
        st = link.table_status()
        assert st.active_generation == 0 and st.state == M.TableState.NONE


def test_a_firmware_of_another_schema_is_refused_naming_both_hashes(robot):
    robot.schema_hash = 0x12345678
    with connect(robot) as link, pytest.raises(SchemaMismatch, match="0x12345678.*" + f"0x{M.SCHEMA_HASH:08X}"):
        link.hello()


def test_a_refusal_raises_robot_error_with_its_code(robot):
    with connect(robot) as link, pytest.raises(RobotError, match="no_table") as err:
        link.set_mode(M.Mode.WALK)
    assert err.value.code == M.Err.NO_TABLE and err.value.detail == M.Mode.WALK


def test_a_silent_robot_gives_a_link_error_after_the_retries(robot):
    robot.silent = True
    with connect(robot, timeout_s=0.05, retries=2) as link, pytest.raises(LinkError, match="after 3 tries"):
        link.ping()
    assert len(robot.log) == 0


def test_an_unopenable_port_is_a_link_error():
    with pytest.raises(LinkError, match="cannot open"):
        RobotLink("/dev/does-not-exist-bipedq")


def test_upload_commits_the_table_and_reads_it_back(robot):
    table = table_bytes(generation=5)
    seen = []
    with connect(robot) as link:
        ack = link.upload_table(table, progress=lambda sent, total: seen.append((sent, total)))
        assert ack.status == M.Err.OK and ack.active_generation == 5
        assert link.read_table() == table
    assert robot.active == table and robot.active_generation == 5
    assert seen[0] == (0, len(table)) and seen[-1] == (len(table), len(table))
    assert [s for s, _ in seen] == sorted(s for s, _ in seen)


def test_upload_keeps_the_window_in_flight(robot):
    """With window 4, the robot sees 4 chunks before the host waits for the first ack."""
    table = table_bytes()
    with connect(robot) as link:
        link.hello()
        link.upload_table(table, window=4)
    chunks = [m for _, m in robot.log if isinstance(m, M.TableChunk)]
    assert len(chunks) == -(-len(table) // M.MAX_CHUNK)  # no loss: each chunk exactly once
    assert [c.offset for c in chunks] == list(range(0, len(table), M.MAX_CHUNK))


def lossy(every_rx: int, every_tx: int, dup_every: int):
    counter = itertools.count(1)

    def fault(direction, seq, msg):
        n = next(counter)
        if isinstance(msg, (M.Hello, M.Info)):
            return None
        if direction == "rx" and n % every_rx == 0:
            return "drop"
        if direction == "tx" and n % every_tx == 0:
            return "drop"
        if n % dup_every == 0:
            return "dup"
        return None
    return fault


def test_upload_survives_lost_and_duplicated_frames(robot):
    robot.fault = lossy(every_rx=7, every_tx=11, dup_every=5)
    table = bytes(np.random.default_rng(1).integers(0, 256, 6000, dtype=np.uint8))  # 47 chunks
    with connect(robot, timeout_s=0.05, retries=8) as link:
        ack = link.upload_table(table, generation=9, window=3)
    assert ack.active_generation == 9 and robot.active == table


def test_an_interrupted_upload_resumes_from_the_acked_offset(robot):
    table = table_bytes(generation=6)
    chunks_before_cut = 40

    def cut(direction, seq, msg):
        return "drop" if isinstance(msg, M.TableChunk) and msg.offset >= chunks_before_cut * M.MAX_CHUNK else None

    robot.fault = cut
    with connect(robot, timeout_s=0.05, retries=1) as link, pytest.raises(LinkError, match="stalled at byte 5120"):
        link.upload_table(table)
    assert robot.transfer.next_offset == chunks_before_cut * M.MAX_CHUNK and robot.active_generation == 0

    robot.fault = lambda direction, seq, msg: None
    robot.log.clear()
    with connect(robot) as link:
        assert link.upload_table(table).active_generation == 6
    offsets = [m.offset for _, m in robot.log if isinstance(m, M.TableChunk)]
    assert min(offsets) == chunks_before_cut * M.MAX_CHUNK  # nothing before the acked offset is resent
    assert robot.active == table


def test_a_lost_commit_ack_is_recognised_on_the_retry(robot):
    table = table_bytes(generation=4)
    dropped = []

    def lose_first_commit_ack(direction, seq, msg):
        if direction == "tx" and isinstance(msg, M.TableAck) and msg.active_generation == 4 and not dropped:
            dropped.append(seq)
            return "drop"
        return None

    robot.fault = lose_first_commit_ack
    with connect(robot, timeout_s=0.05) as link:
        ack = link.upload_table(table)
    assert dropped and ack.status == M.Err.OK and ack.active_generation == 4


def test_a_stale_generation_is_refused_with_its_code(robot):
    with connect(robot) as link:
        link.upload_table(table_bytes(generation=5))
        with pytest.raises(RobotError, match="stale_generation") as err:
            link.upload_table(table_bytes(generation=5, seed=2))
    assert err.value.code == M.Err.STALE_GENERATION


def test_raw_bytes_need_an_explicit_generation(robot):
    with connect(robot) as link:
        with pytest.raises(LinkError, match="not a bipedq table"):
            link.upload_table(b"\x01\x02\x03")
        assert link.upload_table(b"\x01" * 300, generation=1).active_generation == 1
    assert robot.active == b"\x01" * 300


def test_telemetry_frames_are_iterated_apart_from_replies(robot):
    with connect(robot) as link:
        link.set_telemetry(5)  # the fake answers with a burst of 5 TELEMETRY frames
        got = [t.cycle for t in link.telemetry(timeout_s=0.2)]
    assert got == [0, 1, 2, 3, 4]


# ---- the adaptive transfer: chunk and read sizes follow the link ----

def sizes(robot, kind):
    return [len(m.data) if kind is M.TableChunk else m.length for _, m in robot.log if isinstance(m, kind)]


def test_a_clean_link_keeps_full_chunks_and_reads(robot):
    table = table_bytes()
    with connect(robot) as link:
        link.upload_table(table)
        stats = link.transfer_stats
    full = [M.MAX_CHUNK] * (len(table) // M.MAX_CHUNK)
    assert sizes(robot, M.TableChunk)[:-1] == full and sizes(robot, M.TableRead)[:-1] == full
    assert stats["upload"].timeouts == stats["upload"].losses == 0 and stats["read"].timeouts == 0


def drop_frames_longer_than(limit: int):
    """A link on which long frames never get through: chunks host->robot, TABLE_DATA back."""
    def fault(direction, seq, msg):
        if isinstance(msg, M.TableChunk) and len(msg.data) > limit:
            return "drop"
        if isinstance(msg, M.TableData) and len(msg.data) > limit:
            return "drop"
        return None
    return fault


def test_losing_long_frames_shrinks_chunks_and_reads_until_they_pass(robot):
    robot.fault = drop_frames_longer_than(40)
    table = table_bytes(generation=7)
    with connect(robot, timeout_s=0.2) as link:
        assert link.upload_table(table).active_generation == 7
        stats = link.transfer_stats
    assert robot.active == table
    assert stats["upload"].mean_chunk < 64 and stats["read"].mean_chunk < 64


def test_chunks_grow_back_to_full_once_the_link_clears(robot):
    lost = []

    def burst(direction, seq, msg):  # the first 20 chunks over 16 bytes are lost, then a clean link
        if isinstance(msg, M.TableChunk) and len(msg.data) > 16 and len(lost) < 20:
            lost.append(msg.offset)
            return "drop"
        return None

    robot.fault = burst
    table = table_bytes(generation=3)
    with connect(robot, timeout_s=0.2) as link:
        link.upload_table(table)
    chunk_sizes = sizes(robot, M.TableChunk)
    assert min(chunk_sizes) == 16 and chunk_sizes[-2] == M.MAX_CHUNK and robot.active == table


def test_random_byte_loss_still_gets_the_table_through(robot):
    """Each frame is lost with the chance that one of its bytes is hit (3% per byte), both ways."""
    rng = np.random.default_rng(0)

    def per_byte(direction, seq, msg):
        if isinstance(msg, (M.Hello, M.Info)):
            return None
        n = 13 + (len(msg.data) if isinstance(msg, (M.TableChunk, M.TableData)) else 4)
        return "drop" if rng.random() > 0.97 ** n else None

    robot.fault = per_byte
    table = bytes(np.random.default_rng(2).integers(0, 256, 4000, dtype=np.uint8))
    with connect(robot, timeout_s=0.1, retries=20) as link:
        assert link.upload_table(table, generation=2).active_generation == 2
        stats = link.transfer_stats
    assert robot.active == table and stats["upload"].mean_chunk < 64


def test_a_hopeless_link_gives_up_in_bounded_time_naming_the_byte_reached(robot):
    rng = np.random.default_rng(1)
    # 19 of 20 chunks lost: progress never stalls for long, but the upload crawls
    robot.fault = lambda d, seq, msg: "drop" if isinstance(msg, M.TableChunk) and rng.random() < 0.95 else None
    with connect(robot, timeout_s=0.2) as link, pytest.raises(LinkError, match=r"gave up at byte \d+ of 21"):
        link.upload_table(table_bytes(generation=8), time_limit_s=1.0)
    assert robot.active_generation == 0


def test_a_garbled_read_back_is_read_again_and_the_upload_commits(robot):
    table = table_bytes(generation=5)
    garbled = []
    real_read = robot.read

    def read_once_garbled(msg):
        reply = real_read(msg)
        if isinstance(reply, M.TableData) and msg.offset == 1024 and not garbled:
            garbled.append(msg.offset)
            return M.TableData(source=reply.source, offset=reply.offset, data=bytes(b ^ 1 for b in reply.data))
        return reply

    robot.read = read_once_garbled
    with connect(robot) as link:
        assert link.upload_table(table).active_generation == 5
    assert garbled and robot.active == table


def test_a_wrongly_written_slot_is_never_committed_and_the_transfer_is_aborted(robot):
    table = table_bytes(generation=5)
    real_chunk = robot.chunk

    def chunk_with_a_flipped_byte(msg):
        if msg.offset == 2048:
            msg = M.TableChunk(table_id=msg.table_id, offset=msg.offset, data=bytes([msg.data[0] ^ 1]) + msg.data[1:])
        return real_chunk(msg)

    robot.chunk = chunk_with_a_flipped_byte
    with connect(robot) as link, pytest.raises(LinkError, match="differs from the file at byte 2048 2 times; not co"):
        link.upload_table(table)
    assert robot.active_generation == 0 and robot.transfer is None
    begins = [m for _, m in robot.log if isinstance(m, M.TableBegin)]
    assert len(begins) == 2  # started afresh once: a garbled chunk may have passed the CRC by chance


def test_a_slot_garbled_once_is_uploaded_afresh_and_committed(robot):
    table = table_bytes(generation=5)
    real_chunk = robot.chunk
    flipped = []

    def flip_once(msg):
        if msg.offset == 2048 and not flipped:
            flipped.append(msg.offset)
            msg = M.TableChunk(table_id=msg.table_id, offset=msg.offset, data=bytes([msg.data[0] ^ 1]) + msg.data[1:])
        return real_chunk(msg)

    robot.chunk = flip_once
    with connect(robot) as link:
        assert link.upload_table(table).active_generation == 5
    assert flipped and robot.active == table
