"""The Python side of the shared vectors: framing, COBS, CRCs and the control chain agree with
protocol/vectors/*.json (which the C tests read too), and the vectors with outside references."""
from __future__ import annotations

import binascii
import json
import zlib

import pytest
from cobs import cobs as reference_cobs

from bipedq_core import chain
from bipedq_core import profile as P
from bipedq_core import messages as M
from bipedq_core import framing as F
from bipedq.paths import VECTORS


def load(name: str) -> dict:
    return json.loads((VECTORS / name).read_text())


def by_name(items):
    return pytest.mark.parametrize("v", items, ids=[i["name"] for i in items])


CHECK = b"123456789"


def test_crcs_match_their_catalogue_check_values():
    assert F.crc16_ccitt_false(CHECK) == 0x29B1  # reveng: CRC-16/CCITT-FALSE check
    assert zlib.crc32(CHECK) == 0xCBF43926  # reveng: CRC-32/ISO-HDLC check
    doc = load("crc.json")
    assert doc["crc16"]["name"] == F.CRC16_NAME == "CRC-16/CCITT-FALSE"
    assert doc["crc32"]["name"] == F.CRC32_NAME == "CRC-32/ISO-HDLC"
    assert int(doc["crc16"]["check"], 16) == 0x29B1 and int(doc["crc32"]["check"], 16) == 0xCBF43926


@by_name(load("crc.json")["crc16"]["vectors"])
def test_crc16_vectors_match_framing_and_binascii(v):
    data = bytes.fromhex(v["data_hex"])
    assert F.crc16_ccitt_false(data) == int(v["crc"], 16) == binascii.crc_hqx(data, 0xFFFF)


@by_name(load("crc.json")["crc32"]["vectors"])
def test_crc32_vectors_match_zlib(v):
    assert zlib.crc32(bytes.fromhex(v["data_hex"])) == int(v["crc"], 16)


@by_name(load("cobs.json")["valid"])
def test_cobs_vectors_match_the_pypi_cobs_package(v):
    decoded, encoded = bytes.fromhex(v["decoded_hex"]), bytes.fromhex(v["encoded_hex"])
    assert F.cobs_encode(decoded) == encoded == reference_cobs.encode(decoded)
    assert F.cobs_decode(encoded) == decoded == reference_cobs.decode(encoded)
    assert 0 not in encoded


@by_name(load("cobs.json")["invalid"])
def test_invalid_cobs_is_rejected(v):
    assert F.cobs_decode(bytes.fromhex(v["encoded_hex"])) is None


def test_cobs_vectors_cover_the_edge_cases_the_issue_names():
    names = {v["name"] for v in load("cobs.json")["valid"]}
    assert {"empty", "run_253", "run_254", "run_255", "all_zero_max_frame"} <= names


@by_name(load("frames.json")["frames"])
def test_valid_frame_decodes_to_its_fields_and_encodes_to_its_wire_bytes(v):
    wire = bytes.fromhex(v["wire_hex"])
    events = F.Framer().feed(wire)
    assert len(events) == 1 and isinstance(events[0], F.Received)
    got = events[0]
    assert got.seq == v["seq"] and got.msg.MSG_ID == v["msg_id"] and got.msg.NAME == v["message"]
    assert got.msg.pack().hex() == v["payload_hex"]
    for name, want in v["fields"].items():
        value = getattr(got.msg, name)
        assert (value.hex() if isinstance(value, bytes) else list(value) if isinstance(value, tuple) else value) == want
    assert F.encode_frame(got.msg, v["seq"]) == wire
    assert int(v["crc_extra"], 16) == (M.FROZEN_HASH if got.msg.FROZEN else M.SCHEMA_HASH)


def test_frames_vectors_cover_every_message_of_the_schema():
    ids = {v["msg_id"] for v in load("frames.json")["frames"]}
    assert ids == set(M.MESSAGES)


@by_name(load("frame_errors.json")["vectors"])
def test_error_vector_gives_its_results_and_counts_them(v):
    framer = F.Framer()
    events = framer.feed(bytes.fromhex(v["wire_hex"]))
    got = ["ok" if isinstance(e, F.Received) else e.error.name.lower() for e in events]
    assert got == v.get("host_results", v["results"])
    assert framer.counters.frames_ok == got.count("ok")
    assert framer.counters.total_errors == len(got) - got.count("ok")


@by_name(load("frame_errors.json")["vectors"])
def test_error_vector_gives_the_same_results_fed_one_byte_at_a_time(v):
    framer = F.Framer()
    events = [e for b in bytes.fromhex(v["wire_hex"]) for e in framer.feed(bytes([b]))]
    got = ["ok" if isinstance(e, F.Received) else e.error.name.lower() for e in events]
    assert got == v.get("host_results", v["results"])


def test_error_vectors_cover_the_failures_the_issue_names():
    names = {v["name"] for v in load("frame_errors.json")["vectors"]}
    assert {"bad_crc_payload_bit", "truncated_raw", "oversize", "zero_length", "unknown_id",
            "wrong_schema_hash", "bad_version"} <= names


def test_max_wire_agrees_with_the_c_header_formula():
    assert load("frame_errors.json")["max_wire"] == F.MAX_WIRE == 168


@by_name(load("zmp.json")["cases"])
def test_zmp_vector(v):
    got = chain.zmp_dmm(*v["f_mN"], width_dmm=v["width_dmm"], length_dmm=v["length_dmm"])
    assert (list(got) if got is not None else None) == v["zmp_dmm"]


def test_zmp_vectors_truncate_toward_zero_like_c():
    cases = {v["name"]: v["zmp_dmm"] for v in load("zmp.json")["cases"]}
    # 660 * (2000 - 3400) / 10800 = -85.6: C gives -85 where Python's // would give -86.
    assert cases["truncate_negative"][0] == -85
    assert cases["unloaded_zero"] is None and cases["just_below_threshold"] is None
    assert cases["saturated_all"] == [0, 0]


@pytest.mark.parametrize("v", load("state.json")["grid"], ids=lambda v: str(v["zmp_dmm"]))
def test_grid_state_vector(v):
    assert chain.grid_state(*v["zmp_dmm"]) == v["state"]


@by_name(load("state.json")["perceive"])
def test_perceive_vector(v):
    p = chain.perceive(v["forces_mN"], v["pitch_cdeg"], v["roll_cdeg"])
    assert (p.support_foot, p.state, [p.zmp_x_dmm, p.zmp_y_dmm], p.fallen) == (
        v["support_foot"], v["state"], v["zmp_dmm"], v["fallen"])


def test_state_vectors_include_the_sole_corners_and_the_fallen_state():
    states = {tuple(v["zmp_dmm"]): v["state"] for v in load("state.json")["grid"]}
    assert states[(-330, -500)] == 0 and states[(330, 500)] == 80 and states[(0, 0)] == 40
    assert states[(331, 0)] == chain.FALLEN == load("state.json")["fallen_state"]


@by_name(load("policy.json")["greedy"])
def test_greedy_vector(v):
    assert chain.greedy_action(v["q"]) == v["action"]


@by_name(load("policy.json")["goals"])
def test_goal_vector(v):
    theta = chain.element_angles_cdeg(v["action"], v["bias_mean_cdeg"])
    assert theta == v["theta_cdeg"]
    assert chain.goal_positions(v["pose"], theta) == v["goals"]


def test_goal_positions_is_the_gain_matrix_formula_on_random_poses_and_angles():
    """goal_positions reads only each servo's non-zero gains: the same counts as the profile's
    formula, pose + round(sum over all 7 elements of gain x theta, in counts), clamped."""
    import random
    rng = random.Random(13)
    for _ in range(3000):
        pose = [rng.randint(0, 1023) for _ in range(P.ROBOT_SERVO_COUNT)]
        theta = [rng.randint(-20000, 20000) for _ in range(len(P.ELEMENTS_NAMES))]
        expected = []
        for j in range(P.ROBOT_SERVO_COUNT):
            offset_cdeg = sum(g * t for g, t in zip(P.SERVOS_ELEMENT_GAIN[j], theta))
            counts = pose[j] + chain.div_round(offset_cdeg * P.SERVOS_POSITION_COUNTS, P.SERVOS_POSITION_RANGE_CDEG)
            expected.append(max(P.SERVOS_MIN_COUNT[j], min(P.SERVOS_MAX_COUNT[j], counts)))
        assert chain.goal_positions(pose, theta) == expected


def test_policy_vectors_include_ties_and_clamping():
    greedy = {v["name"]: v["action"] for v in load("policy.json")["greedy"]}
    assert greedy["tie_lowest_index"] == 1 and greedy["all_equal"] == 0
    from bipedq_core import profile as P
    goals = {v["name"]: v["goals"] for v in load("policy.json")["goals"]}
    assert any(g == hi for g, hi in zip(goals["clamp_high"], P.SERVOS_MAX_COUNT))
    assert any(g == lo for g, lo in zip(goals["clamp_low"], P.SERVOS_MIN_COUNT))
