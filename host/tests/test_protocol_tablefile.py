"""The table file: round trip, policy-preserving quantisation, and a specific TableError for
every way a file can be wrong."""
from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from bipedq_core import chain
from bipedq import tablefile as T
from bipedq.errors import UserError
from bipedq_core import messages as M
from bipedq_core import profile as P


def make_table(experiences=1, ktl=False, seed=0, scale=5.0, generation=3) -> T.PolicyTable:
    rng = np.random.default_rng(seed)
    e = experiences
    return T.PolicyTable(
        q=rng.normal(0, scale, (e, 7, 82, 16)),
        bias_mean_cdeg=rng.normal(0, 200, (e, 7, 16, 7)),
        bias_var=rng.uniform(0, 50, (e, 7, 16, 7)),
        ktl_q=rng.normal(0, 1, (3, e)) if ktl else None,
        generation=generation,
    )


def test_length_matches_the_architecture_formula():
    assert T.table_length(1, 0) == 32 + 21504
    assert len(T.encode_table(make_table())) == 21536
    assert len(T.encode_table(make_table(3, ktl=True))) == 32 + 21504 * 3 + 2 * 3 * 3


def test_header_fields_are_where_the_firmware_reads_them():
    data = T.encode_table(make_table(generation=77))
    magic, version, hdr, schema, profile, gen, crc = struct.unpack_from("<IHHIIII", data)
    assert data[:4] == b"BQQT" and magic == 0x54515142 and version == 1 and hdr == 32
    assert (schema, profile, gen) == (M.SCHEMA_HASH, P.PROFILE_HASH, 77)
    assert crc == zlib.crc32(data[32:])
    assert tuple(data[24:29]) == (1, 7, 82, 16, 7) and data[30] == 0 and data[31] == 0


def test_round_trip_keeps_every_greedy_action_and_the_bias_means():
    t = make_table(seed=1)
    qt = T.decode_table(T.encode_table(t))
    assert not qt.is_ktl and qt.experience_for_stage(1) == 0
    for phase in range(1, 8):
        for state in range(82):
            assert qt.greedy_action(0, phase, state) == int(np.argmax(t.q[0, phase - 1, state]))
    assert qt.bias_mean(0, 3, 5) == [int(v) for v in T.round_half_away(t.bias_mean_cdeg[0, 2, 5])]
    assert np.allclose(qt.bias_var, t.bias_var, atol=0.005)
    assert np.allclose(qt.q, t.q, atol=2.0 ** -qt.q_frac_bits)


def test_fraction_bits_are_the_largest_that_fit_i16():
    t = make_table()
    t.q[:] = 0.0
    t.q[0, 0, 0, 0] = 100.0  # 100 * 2^8 = 25600 fits, 100 * 2^9 = 51200 does not
    qt = T.decode_table(T.encode_table(t))
    assert qt.q_frac_bits == 8 and qt.q_int[0, 0, 0, 0] == 25600


def test_a_quantisation_that_would_change_a_greedy_action_is_refused_naming_the_state():
    t = make_table()
    t.q[:] = 0.0
    t.q[0, :, :, 0] = 1000.0  # forces F = 5 (resolution 1/32)
    t.q[0, 4, 17, 3] = 1000.0 + 1e-4  # the float policy prefers action 3 in phase 5, state 17 ...
    with pytest.raises(T.QuantisationError, match=r"experience 0, phase 5, state 17") as err:
        T.encode_table(t)  # ... but i16 rounding ties it with action 0
    assert isinstance(err.value, UserError)


def test_ktl_table_chooses_the_experience_per_stage():
    t = make_table(3, ktl=True, seed=3)
    t.ktl_q = np.array([[0.1, 0.9, 0.2], [0.5, 0.1, 0.2], [0.0, 0.3, 0.8]])
    qt = T.decode_table(T.encode_table(t))
    assert qt.is_ktl and [qt.experience_for_stage(s) for s in range(3)] == [1, 0, 2]
    assert qt.greedy_action(2, 7, 81) == int(np.argmax(t.q[2, 6, 81]))
    assert qt.data[31] == T.FLAG_KTL and qt.data[30] == 3


def test_ties_in_the_float_policy_stay_ties_to_the_lowest_index():
    t = make_table()
    t.q[:] = 0.0  # an untrained table: every state picks action 0
    qt = T.decode_table(T.encode_table(t))
    assert all(qt.greedy_action(0, p, s) == 0 for p in range(1, 8) for s in range(82))


@pytest.mark.parametrize("field, value, message", [
    ("q", np.zeros((1, 7, 81, 16)), "q has shape"),
    ("bias_mean_cdeg", np.zeros((1, 7, 16, 6)), "bias_mean_cdeg has shape"),
    ("ktl_q", np.zeros((2, 1)), "ktl_q has shape"),
    ("generation", 0, "generation"),
    ("bias_var", -np.ones((1, 7, 16, 7)), "negative variance"),
    ("bias_mean_cdeg", np.full((1, 7, 16, 7), 40000.0), "bias_mean_cdeg exceeds i16"),
])
def test_bad_tables_are_refused_with_specific_messages(field, value, message):
    t = make_table()
    setattr(t, field, value)
    with pytest.raises(T.QuantisationError, match=message):
        T.encode_table(t)


def test_nan_q_is_refused():
    t = make_table()
    t.q[0, 0, 0, 0] = np.nan
    with pytest.raises(T.QuantisationError, match="NaN"):
        T.encode_table(t)


def patched(data: bytes, offset: int, fmt: str, value, fix_crc=False) -> bytes:
    out = bytearray(data)
    struct.pack_into(fmt, out, offset, value)
    if fix_crc:
        struct.pack_into("<I", out, 20, zlib.crc32(bytes(out[32:])))
    return bytes(out)


GOOD = T.encode_table(make_table())


@pytest.mark.parametrize("data, message", [
    (GOOD[:20], "shorter than its 32-byte header"),
    (patched(GOOD, 0, "<I", 0x12345678), "magic"),
    (patched(GOOD, 4, "<H", 2), "format version 2"),
    (patched(GOOD, 6, "<H", 40), "header of 40 bytes"),
    (patched(GOOD, 8, "<I", M.SCHEMA_HASH ^ 1), "schema"),
    (patched(GOOD, 12, "<I", P.PROFILE_HASH ^ 1), "robot profile"),
    (patched(GOOD, 16, "<I", 0), "generation is 0"),
    (patched(GOOD, 26, "<B", 81), "dimensions"),
    (patched(GOOD, 24, "<B", 0), "0 experiences"),
    (patched(GOOD, 30, "<B", 2), "KTL stages"),
    (patched(GOOD, 31, "<B", 1), "flags"),
    (GOOD[:-2], "header describes 21536"),
    (GOOD + b"\x00\x00", "header describes 21536"),
    (patched(GOOD, 1000, "<h", 1234), "CRC-32"),
])
def test_decode_names_what_is_wrong(data, message):
    with pytest.raises(T.TableError, match=message):
        T.decode_table(data)


def test_write_is_atomic_and_read_back_equal(tmp_path):
    path = tmp_path / "run" / "table.bin"
    data = T.write_table_file(path, make_table(seed=4))
    assert path.read_bytes() == data
    assert T.read_table_file(path).data == data
    assert [p.name for p in path.parent.iterdir()] == ["table.bin"]  # no temp file left


def test_a_refused_export_leaves_the_old_table_untouched(tmp_path):
    path = tmp_path / "table.bin"
    old = T.write_table_file(path, make_table(seed=5))
    bad = make_table()
    bad.q[0, 0, 0, 0] = np.inf
    with pytest.raises(T.QuantisationError):
        T.write_table_file(path, bad)
    assert path.read_bytes() == old and len(list(tmp_path.iterdir())) == 1


def test_reading_a_missing_or_corrupt_file_names_the_path(tmp_path):
    with pytest.raises(T.TableError, match="no table file at"):
        T.read_table_file(tmp_path / "nope.bin")
    (tmp_path / "bad.bin").write_bytes(b"BQQT" + bytes(40))
    with pytest.raises(T.TableError, match="bad.bin"):
        T.read_table_file(tmp_path / "bad.bin")


def test_greedy_action_agrees_with_the_chain_on_the_raw_rows():
    qt = T.decode_table(GOOD)
    row = [int(v) for v in qt.q_int[0, 2, 40]]
    assert qt.greedy_action(0, 3, 40) == chain.greedy_action(row)
    with pytest.raises(ValueError):
        qt.greedy_action(0, 0, 40)
