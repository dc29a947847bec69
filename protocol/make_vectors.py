"""Write the shared vectors in protocol/vectors/*.json, read by the C tests and pytest.

Values come from the Python implementations (bipedq_core.framing, bipedq_core.chain) and, where an
outside reference exists, are checked against it here before being written: COBS against the
PyPI `cobs` package, CRCs against binascii/zlib and the catalogue check values. Every error
vector's expected result is written by hand below and asserted against the Python Framer, so
a vector never silently records a bug. Run: .venv/bin/python protocol/make_vectors.py [--check]
"""
from __future__ import annotations

import argparse
import binascii
import dataclasses
import json
import sys
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from bipedq_core import chain  # noqa: E402
from bipedq_core import messages as M  # noqa: E402
from bipedq_core import profile as P  # noqa: E402
from bipedq_core import framing as F  # noqa: E402

VECTORS = ROOT / "protocol" / "vectors"
CHECK_INPUT = b"123456789"


def hexs(data: bytes) -> str:
    return data.hex()


def fields_of(msg: M.Message) -> dict:
    out = {}
    for f in dataclasses.fields(msg):
        v = getattr(msg, f.name)
        out[f.name] = v.hex() if isinstance(v, bytes) else list(v) if isinstance(v, tuple) else v
    return out


# ---- frames.json ---------------------------------------------------------------------------

def sample_messages() -> list[tuple[str, int, M.Message]]:
    """One message of every type with distinctive field values, plus framing edge cases."""
    chunk = bytes((i * 37 + 11) & 0xFF for i in range(M.MAX_CHUNK))
    return [
        ("hello", 0, M.Hello()),
        ("info", 1, M.Info(fw_major=1, fw_minor=2, fw_patch=3, board=M.Board.QEMU_STM32VL,
                           schema_hash=M.SCHEMA_HASH, profile_hash=P.PROFILE_HASH, table_capacity=24576,
                           active_generation=7, active_crc32=0xDEADBEEF, max_payload=M.MAX_PAYLOAD,
                           rx_window=4)),
        ("ping", 2, M.Ping(token=0x04030201)),
        ("pong", 3, M.Pong(token=0x04030201, uptime_ms=123456, rx_frames=42, rx_errors=1)),
        ("set_mode_walk", 4, M.SetMode(mode=M.Mode.WALK)),
        ("mode_state", 5, M.ModeState(mode=M.Mode.SAFE, faults=M.Fault.FALLEN | M.Fault.OVERRUN)),
        ("set_telemetry", 6, M.SetTelemetry(divider=5)),
        ("table_begin", 7, M.TableBegin(table_id=1, length=21536, crc32=0xCBF43926, generation=3)),
        ("table_chunk_full", 8, M.TableChunk(table_id=1, offset=256, data=chunk)),
        ("table_chunk_zeros", 9, M.TableChunk(table_id=1, offset=0, data=bytes(M.MAX_CHUNK))),
        ("table_chunk_short", 10, M.TableChunk(table_id=1, offset=21504, data=b"\x01\x00\x02")),
        ("table_ack", 11, M.TableAck(table_id=1, next_offset=1024, status=M.Err.OK, active_generation=2)),
        ("table_ack_refused", 12, M.TableAck(table_id=1, next_offset=0, status=M.Err.STALE_GENERATION,
                                             active_generation=9)),
        ("table_commit", 13, M.TableCommit(table_id=1, crc32=0x12345678)),
        ("table_abort", 14, M.TableAbort(table_id=1)),
        ("table_status_request", 15, M.TableStatusRequest()),
        ("table_status", 16, M.TableStatus(active_generation=2, active_length=21536, active_crc32=0xA5A5A5A5,
                                           state=M.TableState.RECEIVING, pending_generation=3,
                                           pending_length=21536, pending_crc32=0x5A5A5A5A, next_offset=640)),
        ("table_read", 17, M.TableRead(source=M.TableReadSource.PENDING, offset=128, length=128)),
        ("table_data", 18, M.TableData(source=M.TableReadSource.ACTIVE, offset=0, data=b"BQQT\x01\x00")),
        ("telemetry", 19, M.Telemetry(cycle=100000, mode=M.Mode.WALK, phase=3, support_foot=1, state=40,
                                      action=5, experience=2, faults=0,
                                      forces_mN=(1000, 2000, 3000, 4000, 65535, 0, 1, 255),
                                      zmp_x_dmm=-330, zmp_y_dmm=500,
                                      goal_position=tuple(512 + 10 * j for j in range(18)),
                                      compute_us=250, cycle_us=9800, table_generation=3)),
        ("error", 20, M.Error(code=M.Err.BAD_OFFSET, about_id=M.TableChunk.MSG_ID, detail=640)),
        ("episode_start", 21, M.EpisodeStart(wait_ms=20, on_host_lost=M.HostLostAction.WALK_TABLE)),
        ("phase_report", 22, M.PhaseReport(step=301, cycles=3040, phase=7, state=81, zmp_x_dmm=-12,
                                           zmp_y_dmm=340, support_foot=1, stage=2,
                                           flags=M.PhaseFlags.FALLEN | M.PhaseFlags.ENDED, prev_action=255)),
        ("phase_action", 23, M.PhaseAction(step=2, action=15, bias_cdeg=(-300, 0, 1, -1, 300, 255, -256))),
        ("episode_stop", 24, M.EpisodeStop()),
        ("host_alive", 25, M.HostAlive()),
        ("seq_255", 255, M.Ping(token=0)),
    ]


def frames_vectors() -> dict:
    frames = []
    for name, seq, msg in sample_messages():
        wire = F.encode_frame(msg, seq)
        events = F.Framer().feed(wire)
        assert events == [F.Received(seq, msg)], (name, events)
        frames.append({
            "name": name, "seq": seq, "msg_id": msg.MSG_ID, "message": msg.NAME,
            "crc_extra": f"0x{msg.crc_extra:08X}", "fields": fields_of(msg),
            "payload_hex": hexs(msg.pack()), "wire_hex": hexs(wire),
        })
    return {
        "description": "Valid frames: wire bytes (delimiter included) and the decoded header, "
                       "payload and fields. Encoding the header and payload must give wire_hex.",
        "crc": F.CRC16_NAME, "protocol_version": M.PROTOCOL_VERSION,
        "schema_hash": f"0x{M.SCHEMA_HASH:08X}", "frozen_hash": f"0x{M.FROZEN_HASH:08X}",
        "frames": frames,
    }


# ---- frame_errors.json ---------------------------------------------------------------------

def raw_cobs(raw: bytes) -> bytes:
    return F.cobs_encode(raw) + b"\x00"


def error_cases() -> list[tuple[str, str, bytes, list[str]]]:
    ping = M.Ping(token=0x11223344)
    good = F.encode_frame(ping, 1)
    raw = F.cobs_decode(good[:-1])
    flipped_payload = bytearray(raw)
    flipped_payload[5] ^= 0x01
    flipped_crc = bytearray(raw)
    flipped_crc[-1] ^= 0x80
    chunk = F.encode_frame(M.TableChunk(table_id=1, offset=0, data=bytes(range(1, 100))), 2)
    return [
        ("bad_crc_payload_bit", "one payload bit flipped", raw_cobs(bytes(flipped_payload)), ["bad_crc"]),
        ("bad_crc_crc_bit", "one CRC bit flipped", raw_cobs(bytes(flipped_crc)), ["bad_crc"]),
        ("wrong_schema_hash", "a peer built from another schema (crc_extra differs)",
         F.encode_raw_frame(1, M.Ping.MSG_ID, ping.pack(), crc_extra=M.SCHEMA_HASH ^ 0x00010000), ["bad_crc"]),
        ("frozen_hello_with_schema_hash", "hello must fold FROZEN_HASH, not SCHEMA_HASH",
         F.encode_raw_frame(1, M.Hello.MSG_ID, b"", crc_extra=M.SCHEMA_HASH), ["bad_crc"]),
        ("truncated_raw", "valid COBS of a frame missing its last payload byte",
         raw_cobs(raw[:HEAD + 3] + raw[-2:]), ["bad_length"]),
        ("truncated_wire", "a frame's COBS bytes cut short, then the delimiter",
         chunk[:60] + b"\x00", ["bad_cobs"]),
        ("zero_length", "an empty frame: COBS 01 decodes to no bytes", b"\x01\x00", ["bad_length"]),
        ("header_only", "4 header bytes, no CRC", raw_cobs(raw[:HEAD]), ["bad_length"]),
        ("length_field_too_large", "header len says 5, frame holds 4",
         F.encode_raw_frame(1, M.Ping.MSG_ID, ping.pack(), length=5), ["bad_length"]),
        ("length_field_over_max", "header len 200 > max payload",
         F.encode_raw_frame(1, M.Ping.MSG_ID, ping.pack(), length=200), ["bad_length"]),
        ("oversize", "300 non-zero bytes with no delimiter in reach", bytes([0x5A]) * 300 + b"\x00",
         ["oversize"]),
        ("oversize_then_frame", "an oversize run is dropped up to its 0x00; the next frame parses",
         bytes([0x5A]) * 300 + b"\x00" + good, ["oversize", "ok"]),
        ("unknown_id", "message id 0x42 is not in the schema",
         F.encode_raw_frame(1, 0x42, ping.pack(), crc_extra=M.SCHEMA_HASH), ["unknown_id"]),
        ("bad_version", "protocol version 2",
         F.encode_raw_frame(1, M.Ping.MSG_ID, ping.pack(), version=2), ["bad_version"]),
        ("bad_cobs_run_past_end", "code byte 05 with only 2 bytes after it", bytes.fromhex("05010200"),
         ["bad_cobs"]),
        ("garbage_then_frame", "garbage is lost with at most the frame it precedes; resync at 0x00",
         b"\x13\x37" + good + good, ["bad_cobs", "ok"]),
        ("idle_delimiters", "repeated 0x00 are idle line, not frames", b"\x00\x00\x00" + good, ["ok"]),
        ("payload_does_not_fit", "a good frame whose payload does not fit its message (ping of 3 bytes):"
         " the C parser passes it (the handler answers ERROR bad_length); the host reports bad_payload",
         F.encode_raw_frame(1, M.Ping.MSG_ID, b"\x01\x02\x03"), ["ok"]),
    ]


HEAD = F.HEADER_BYTES
HOST_ONLY = {"payload_does_not_fit": ["bad_payload"]}


def frame_errors_vectors() -> dict:
    vectors = []
    for name, description, wire, results in error_cases():
        host_results = HOST_ONLY.get(name, results)
        got = [("ok" if isinstance(e, F.Received) else e.error.name.lower()) for e in F.Framer().feed(wire)]
        assert got == host_results, (name, got, host_results)
        entry = {"name": name, "description": description, "wire_hex": hexs(wire), "results": results}
        if name in HOST_ONLY:
            entry["host_results"] = host_results
        vectors.append(entry)
    return {
        "description": "Byte streams and the parser results they must produce, in order (results "
                       "other than incomplete). host_results, when present, is what the Python "
                       "Framer reports instead (it also decodes the payload).",
        "crc": F.CRC16_NAME, "max_wire": F.MAX_WIRE, "vectors": vectors,
    }


# ---- cobs.json -----------------------------------------------------------------------------

def cobs_vectors() -> dict:
    from cobs import cobs as reference

    valid = [
        ("empty", b""),
        ("one_zero", b"\x00"),
        ("two_zeros", b"\x00\x00"),
        ("one_byte", b"\x11"),
        ("zero_inside", b"\x11\x22\x00\x33"),
        ("run_253", bytes([0x01]) * 253),
        ("run_254", bytes([0x02]) * 254),
        ("run_255", bytes([0x03]) * 255),
        ("run_254_then_zero", bytes([0x04]) * 254 + b"\x00"),
        ("run_254_then_zero_then_byte", bytes([0x04]) * 254 + b"\x00\x05"),
        ("run_508", bytes(range(1, 255)) * 2),
        ("all_zero_max_frame", bytes(F.MAX_RAW)),
        ("bytes_0_to_255", bytes(range(256))),
    ]
    out_valid = []
    for name, data in valid:
        enc = F.cobs_encode(data)
        assert enc == reference.encode(data), name
        assert reference.decode(enc) == data and F.cobs_decode(enc) == data, name
        out_valid.append({"name": name, "decoded_hex": hexs(data), "encoded_hex": hexs(enc)})
    invalid = [
        ("code_zero", bytes.fromhex("0100")),
        ("run_past_end", bytes.fromhex("050102")),
        ("zero_in_block", bytes.fromhex("03110022")),
        ("full_block_short", bytes([0xFF]) + bytes([1]) * 100),
    ]
    out_invalid = []
    for name, enc in invalid:
        assert F.cobs_decode(enc) is None, name
        out_invalid.append({"name": name, "encoded_hex": hexs(enc)})
    return {
        "description": "COBS (Cheshire & Baker 1999) without the 0x00 delimiter, as the PyPI `cobs` "
                       "package encodes it (a full 254-byte final block gets no trailing 01). "
                       "invalid: inputs a decoder must reject.",
        "valid": out_valid, "invalid": out_invalid,
    }


# ---- crc.json ------------------------------------------------------------------------------

def crc_vectors() -> dict:
    samples = [("empty", b""), ("check", CHECK_INPUT), ("one_zero", b"\x00"), ("bytes_0_to_255", bytes(range(256))),
               ("ff_x16", b"\xFF" * 16)]
    crc16, crc32 = [], []
    for name, data in samples:
        c16 = F.crc16_ccitt_false(data)
        assert c16 == binascii.crc_hqx(data, 0xFFFF), name  # crc_hqx(.., 0xFFFF) is CCITT-FALSE
        crc16.append({"name": name, "data_hex": hexs(data), "crc": f"0x{c16:04X}"})
        crc32.append({"name": name, "data_hex": hexs(data), "crc": f"0x{zlib.crc32(data):08X}"})
    assert F.crc16_ccitt_false(CHECK_INPUT) == 0x29B1 and zlib.crc32(CHECK_INPUT) == 0xCBF43926
    return {
        "description": "Checksums by reveng catalogue name, with their parameters and check values "
                       "(CRC of the ASCII string 123456789).",
        "crc16": {"name": F.CRC16_NAME, "width": 16, "poly": "0x1021", "init": "0xFFFF", "refin": False,
                  "refout": False, "xorout": "0x0000", "check": "0x29B1", "vectors": crc16},
        "crc32": {"name": F.CRC32_NAME, "width": 32, "poly": "0x04C11DB7", "init": "0xFFFFFFFF", "refin": True,
                  "refout": True, "xorout": "0xFFFFFFFF", "check": "0xCBF43926", "vectors": crc32},
    }


# ---- zmp.json, state.json, policy.json: the control chain ----------------------------------

def zmp_vectors() -> dict:
    W, L = P.FOOT_WIDTH_DMM, P.FOOT_LENGTH_DMM
    t = P.STATE_MIN_SUPPORT_LOAD_MN
    sat = P.BUS_FORCE_SATURATED_MN
    cases = [
        ("even", (2500, 2500, 2500, 2500), W, L),
        ("all_on_f1", (8000, 0, 0, 0), W, L),
        ("all_on_f2", (0, 8000, 0, 0), W, L),
        ("all_on_f3", (0, 0, 8000, 0), W, L),
        ("all_on_f4", (0, 0, 0, 8000), W, L),
        ("truncate_positive", (1000, 1700, 1000, 1000), W, L),
        ("truncate_negative", (1700, 1000, 1700, 1000), W, L),
        ("odd_mix", (1234, 5678, 91, 2345), W, L),
        ("unloaded_zero", (0, 0, 0, 0), W, L),
        ("just_below_threshold", (t - 1, 0, 0, 0), W, L),
        ("at_threshold", (t, 0, 0, 0), W, L),
        ("saturated_all", (sat, sat, sat, sat), W, L),
        ("saturated_one", (sat, 0, 0, 0), W, L),
        ("saturated_three", (sat, sat, sat, 0), W, L),
        ("other_foot_size", (1000, 3000, 2000, 4000), 500, 800),
        ("other_foot_size_odd", (1111, 2222, 3333, 4444), 661, 1001),
    ]
    out = []
    for name, f, w, length in cases:
        zmp = chain.zmp_dmm(*f, width_dmm=w, length_dmm=length)
        out.append({"name": name, "f_mN": list(f), "width_dmm": w, "length_dmm": length,
                    "zmp_dmm": list(zmp) if zmp is not None else None})
    return {
        "description": "Paper Eq. 2 in 0.1 mm with C division (truncate toward zero): "
                       "x = W*((f2+f4)-(f1+f3)) / (2*sum), y = L*((f1+f2)-(f3+f4)) / (2*sum); "
                       "null when sum < min_support_load_mN (an unloaded foot has no ZMP).",
        "min_support_load_mN": t, "profile_hash": f"0x{P.PROFILE_HASH:08X}", "cases": out,
    }


def state_vectors() -> dict:
    hw, hl = P.FOOT_WIDTH_DMM // 2, P.FOOT_LENGTH_DMM // 2
    cell_w = P.FOOT_WIDTH_DMM / P.STATE_GRID_COLS
    grid_points = [(0, 0), (-hw, -hl), (hw, hl), (-hw, hl), (hw, -hl), (hw + 1, 0), (-hw - 1, 0), (0, hl + 1),
                   (0, -hl - 1), (int(-hw + cell_w) - 1, 0), (int(-hw + cell_w), 0), (int(-hw + cell_w) + 1, 0),
                   (0, -hl + P.FOOT_LENGTH_DMM // P.STATE_GRID_ROWS), (0, -hl + P.FOOT_LENGTH_DMM // P.STATE_GRID_ROWS + 1),
                   (hw - 1, hl - 1), (1000, 1000), (-32768, 32767)]
    grid = [{"zmp_dmm": [x, y], "state": chain.grid_state(x, y)} for x, y in grid_points]
    lim = P.STATE_FALL_TILT_CDEG
    percepts = [
        ("right_support_centre", (2500,) * 4 + (100,) * 4, (0, 0), (0, 0)),
        ("left_support_heel", (0, 0, 0, 0) + (500, 500, 3000, 3000), (0, 0), (0, 0)),
        ("tie_goes_right", (1000, 2000, 3000, 4000) + (4000, 3000, 2000, 1000), (0, 0), (0, 0)),
        ("both_unloaded_fallen", (100,) * 8, (0, 0), (0, 0)),
        ("support_tilt_at_limit", (3000,) * 4 + (0,) * 4, (lim, 0), (0, 0)),
        ("support_pitch_past_limit", (3000,) * 4 + (0,) * 4, (lim + 1, 0), (0, 0)),
        ("support_roll_past_limit_negative", (0,) * 4 + (3000,) * 4, (0, 0), (0, -lim - 1)),
        ("other_foot_tilt_ignored", (3000,) * 4 + (0,) * 4, (0, 9000), (0, -9000)),
        ("toe_edge", (65535, 65535, 0, 0) + (0,) * 4, (0, 0), (0, 0)),
        ("outer_edge", (0, 65535, 0, 65535) + (0,) * 4, (0, 0), (0, 0)),
    ]
    perceive = []
    for name, forces, pitch, roll in percepts:
        p = chain.perceive(forces, pitch, roll)
        perceive.append({"name": name, "forces_mN": list(forces), "pitch_cdeg": list(pitch), "roll_cdeg": list(roll),
                         "support_foot": p.support_foot, "state": p.state, "zmp_dmm": [p.zmp_x_dmm, p.zmp_y_dmm],
                         "fallen": p.fallen})
    return {
        "description": "grid: ZMP (0.1 mm) -> state row*9+col (row from the heel, col from -x), 81 = fallen "
                       "off the sole. perceive: 8 forces (right f1..f4, left f1..f4), pitch/roll (right, left) "
                       "-> support foot (0 right, 1 left; ties right), state, ZMP (0,0 when unloaded), fallen.",
        "fallen_state": P.STATE_FALLEN_STATE, "grid": grid, "perceive": perceive,
    }


def policy_vectors() -> dict:
    rows = [
        ("single_max", [0] * 5 + [100] + [0] * 10),
        ("tie_lowest_index", [5, 9, 9, 1] + [9] * 12),
        ("all_equal", [7] * 16),
        ("all_negative", [-30000 + a for a in range(16)][::-1]),
        ("extremes", [-32768] * 15 + [32767]),
        ("last_wins", list(range(16))),
    ]
    greedy = [{"name": n, "q": q, "action": chain.greedy_action(q)} for n, q in rows]
    goal_cases = [
        ("stand_no_bias", 4, [0] * 7, list(P.GAIT_STAND_POSE)),
        ("phase3_E_long_bias", 1, [50, -20, 20, 0, 0, 100, -100], list(P.GAIT_KEYFRAMES[2])),
        ("phase5_NW_long", 7, [0, 0, 0, 300, -300, 0, 0], list(P.GAIT_KEYFRAMES[4])),
        ("clamp_high", 5, [30000] * 7, list(P.GAIT_KEYFRAMES[0])),
        ("clamp_low", 13, [-30000] * 7, list(P.GAIT_KEYFRAMES[1])),
        ("rounding_negative", 12, [-7, -7, -7, -7, -7, -7, -7], list(P.GAIT_KEYFRAMES[3])),
    ]
    goals = []
    for name, action, bias, pose in goal_cases:
        theta = chain.element_angles_cdeg(action, bias)
        goals.append({"name": name, "action": action, "bias_mean_cdeg": bias, "pose": pose,
                      "theta_cdeg": theta, "goals": chain.goal_positions(pose, theta)})
    return {
        "description": "greedy: Q row (i16) -> argmax, ties to the lowest index. goals: action + bias "
                       "mean (cdeg per element) -> theta = delta_cdeg[action] + Bm (Eq. 3, Eq. 4) -> "
                       f"pose + round_half_away(sum gain*theta * {P.SERVOS_POSITION_COUNTS} / "
                       f"{P.SERVOS_POSITION_RANGE_CDEG}), clamped to servo limits.",
        "profile_hash": f"0x{P.PROFILE_HASH:08X}", "greedy": greedy, "goals": goals,
    }


# ---- main ----------------------------------------------------------------------------------

def all_vectors() -> dict[str, dict]:
    return {
        "frames.json": frames_vectors(), "frame_errors.json": frame_errors_vectors(),
        "cobs.json": cobs_vectors(), "crc.json": crc_vectors(), "zmp.json": zmp_vectors(),
        "state.json": state_vectors(), "policy.json": policy_vectors(),
    }


def render(doc: dict) -> str:
    return json.dumps(doc, indent=1) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="fail if a vector file would change")
    args = ap.parse_args(argv)
    stale = []
    VECTORS.mkdir(parents=True, exist_ok=True)
    for name, doc in all_vectors().items():
        path = VECTORS / name
        text = render(doc)
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(name)
        else:
            path.write_text(text)
    if stale:
        print(f"stale vectors (run protocol/make_vectors.py): {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
