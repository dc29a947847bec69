"""The policy table file (DIR/table.bin): what `bipedq train` writes and the firmware runs.

Layout (little-endian; protocol/table_format.toml, generated into bipedq_core.table_layout and
the firmware's gen/bq_table_layout.h): a 32-byte header with magic, format version, schema and
profile hashes, generation and the CRC-32/ISO-HDLC of the body; then per experience e:
Q[phase][state][action] i16 (round(Q * 2^F)), Bm[phase][action][element] i16 (cdeg),
Bv[phase][action][element] u16 (variance * 100); then, for a KTL table, KTL_Q[stage][experience]
i16 with the same F. The firmware argmaxes the i16 rows in place.

The exporter is policy-preserving: it picks the largest F that fits every Q in i16, and refuses
(QuantisationError, naming experience, phase and state) when rounding would change any greedy
action. decode_table validates every header field with a specific TableError.
"""
from __future__ import annotations

import os
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bipedq_core import chain
from bipedq.errors import UserError
from bipedq_core import messages as M
from bipedq_core import profile as P
from bipedq_core import table_layout as L

MAGIC, FORMAT_VERSION, HEADER_BYTES, FLAG_KTL = L.MAGIC, L.FORMAT_VERSION, L.HEADER_BYTES, L.FLAG_KTL
PHASES, STATES, ACTIONS, ELEMENTS, KTL_STAGES = L.PHASES, L.STATES, L.ACTIONS, L.ELEMENTS, L.KTL_STAGES
MAX_FRAC_BITS = 30  # beyond this, round(Q * 2^F) of any representable Q is pointless
I16_MIN, I16_MAX, U16_MAX = -32768, 32767, 65535


class TableError(UserError):
    """A table file that cannot be used: wrong magic, version, hashes, dimensions, length, CRC."""


class QuantisationError(UserError):
    """Exporting would change the policy (or a value does not fit the file's integer types)."""


@dataclass
class PolicyTable:
    """A learned policy in floats, as the learners hold it.

    q: [E, 7, 82, 16] action values; bias_mean_cdeg, bias_var: [E, 7, 16, 7] per action and
    control element (Eq. 4's Bm and its variance); ktl_q: [S, E] (KTL's choice of experience
    per seesaw stage) or None; generation: > 0, increases with every table uploaded."""

    q: np.ndarray
    bias_mean_cdeg: np.ndarray
    bias_var: np.ndarray
    ktl_q: np.ndarray | None
    generation: int


def table_length(experiences: int, ktl_stages: int) -> int:
    """32 + 21504 * E + 2 * S * E (docs/architecture.md)."""
    return L.table_bytes(experiences, ktl_stages)


# ---- encoding ------------------------------------------------------------------------------

def _check_shapes(t: PolicyTable) -> int:
    q = np.asarray(t.q)
    if q.ndim != 4 or q.shape[1:] != (PHASES, STATES, ACTIONS) or not 1 <= q.shape[0] <= 255:
        raise QuantisationError(f"q has shape {q.shape}, expected (E, {PHASES}, {STATES}, {ACTIONS}) with 1 <= E <= 255")
    e = q.shape[0]
    for name in ("bias_mean_cdeg", "bias_var"):
        shape = np.shape(getattr(t, name))
        if shape != (e, PHASES, ACTIONS, ELEMENTS):
            raise QuantisationError(f"{name} has shape {shape}, expected ({e}, {PHASES}, {ACTIONS}, {ELEMENTS})")
    if t.ktl_q is not None and np.shape(t.ktl_q) != (KTL_STAGES, e):
        raise QuantisationError(f"ktl_q has shape {np.shape(t.ktl_q)}, expected ({KTL_STAGES}, {e})")
    if not isinstance(t.generation, (int, np.integer)) or not 0 < int(t.generation) <= 0xFFFFFFFF:
        raise QuantisationError(f"generation {t.generation!r} must be an integer in 1..2^32-1")
    for name in ("q", "bias_mean_cdeg", "bias_var", "ktl_q"):
        value = getattr(t, name)
        if value is not None and not np.all(np.isfinite(value)):
            raise QuantisationError(f"{name} holds NaN or infinite values")
    return e


def round_half_away(x: np.ndarray) -> np.ndarray:
    """Round half away from zero, as chain.div_round and the firmware do."""
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def fraction_bits(values: np.ndarray) -> int:
    """The largest F <= MAX_FRAC_BITS with every round(v * 2^F) inside i16."""
    peak = float(np.max(np.abs(values))) if values.size else 0.0
    for f in range(MAX_FRAC_BITS, -1, -1):
        scaled = round_half_away(np.asarray(values, dtype=np.float64) * 2.0 ** f)
        if scaled.size == 0 or (scaled.min() >= I16_MIN and scaled.max() <= I16_MAX):
            return f
    raise QuantisationError(f"Q values up to {peak:g} do not fit i16 even with 0 fraction bits")


def _first_argmax(rows: np.ndarray) -> np.ndarray:
    return np.argmax(rows, axis=-1)  # numpy returns the first maximum: ties to the lowest index


def _check_policy_preserved(q: np.ndarray, q_int: np.ndarray, f: int) -> None:
    """Eq. 1's greedy action argmax_a Q(s, a) must be the same before and after rounding."""
    want, got = _first_argmax(q), _first_argmax(q_int)
    bad = np.argwhere(want != got)
    if bad.size:
        e, phase0, state = (int(v) for v in bad[0])
        raise QuantisationError(
            f"quantising Q with {f} fraction bits changes the greedy action of experience {e}, "
            f"phase {phase0 + 1}, state {state}: {int(want[e, phase0, state])} -> {int(got[e, phase0, state])} "
            f"({len(bad)} states in all); the Q values of that state are too close to tell apart in i16")


def _quantise_i16(values: np.ndarray, name: str, dtype: str) -> np.ndarray:
    out = round_half_away(np.asarray(values, dtype=np.float64))
    if out.size and (out.min() < I16_MIN or out.max() > I16_MAX):
        raise QuantisationError(f"{name} exceeds i16 ({out.min():g}..{out.max():g})")
    return out.astype(dtype)


def encode_table(t: PolicyTable) -> bytes:
    """Quantise and lay out a table file; raises QuantisationError rather than change the policy."""
    e = _check_shapes(t)
    q = np.asarray(t.q, dtype=np.float64)
    ktl = None if t.ktl_q is None else np.asarray(t.ktl_q, dtype=np.float64)
    f = fraction_bits(q if ktl is None else np.concatenate([q.ravel(), ktl.ravel()]))
    q_int = round_half_away(q * 2.0 ** f).astype(L.Q.dtype)
    _check_policy_preserved(q, q_int, f)
    bias_mean = _quantise_i16(t.bias_mean_cdeg, "bias_mean_cdeg", L.BIAS_MEAN.dtype)
    var = np.asarray(t.bias_var, dtype=np.float64)
    if var.size and var.min() < 0:
        raise QuantisationError(f"bias_var holds a negative variance ({var.min():g})")
    # Bv is informational (the firmware runs Bm, Eq. 4 with B = Bm): saturate, do not refuse.
    bias_var = np.minimum(round_half_away(var * 100.0), U16_MAX).astype(L.BIAS_VAR.dtype)

    sections = {L.Q.name: q_int, L.BIAS_MEAN.name: bias_mean, L.BIAS_VAR.name: bias_var}
    body = bytearray()
    for k in range(e):
        for section in L.EXPERIENCE_SECTIONS:
            body += sections[section.name][k].tobytes()
    stages = 0
    if ktl is not None:
        stages = KTL_STAGES
        ktl_int = round_half_away(ktl * 2.0 ** f).astype(L.ktl_q_section(stages, e).dtype)
        want, got = _first_argmax(ktl), _first_argmax(ktl_int)
        for stage in range(stages):
            if want[stage] != got[stage]:
                raise QuantisationError(f"quantising KTL_Q with {f} fraction bits changes the experience "
                                        f"chosen at seesaw stage {stage}: {want[stage]} -> {got[stage]}")
        body += ktl_int.tobytes()
    header = L.pack_header(generation=int(t.generation), crc32=zlib.crc32(body), experiences=e, q_frac_bits=f,
                           ktl_stages=stages, flags=FLAG_KTL if stages else 0)
    data = header + bytes(body)
    assert len(data) == table_length(e, stages)
    return data


# ---- decoding ------------------------------------------------------------------------------

@dataclass
class QuantisedTable:
    """A table file as the firmware sees it: header fields and the integer sections."""

    version: int
    schema_hash: int
    profile_hash: int
    generation: int
    crc32: int  # of the body (bytes 32..end), as in the header
    experiences: int
    q_frac_bits: int
    ktl_stages: int
    flags: int
    q_int: np.ndarray  # [E, 7, 82, 16] i16
    bias_mean_cdeg: np.ndarray  # [E, 7, 16, 7] i16
    bias_var: np.ndarray  # [E, 7, 16, 7] float (stored as u16 variance * 100)
    ktl_q_int: np.ndarray | None  # [S, E] i16
    data: bytes  # the whole file, as uploaded

    @property
    def is_ktl(self) -> bool:
        return self.ktl_q_int is not None

    @property
    def q(self) -> np.ndarray:
        return self.q_int / 2.0 ** self.q_frac_bits

    def greedy_action(self, e: int, phase: int, state: int) -> int:
        """The firmware's choice: argmax over the i16 row, ties to the lowest index. phase 1..7."""
        if not 1 <= phase <= PHASES:
            raise ValueError(f"phase {phase} is outside 1..{PHASES}")
        return chain.greedy_action([int(v) for v in self.q_int[e, phase - 1, state]])

    def experience_for_stage(self, stage: int) -> int:
        """KTL: argmax_e KTL_Q[stage][e] (ties lowest); 0 for a single-experience table."""
        if self.ktl_q_int is None:
            return 0
        return chain.greedy_action([int(v) for v in self.ktl_q_int[stage]])

    def bias_mean(self, e: int, phase: int, action: int) -> list[int]:
        """Bm of one action in cdeg per control element (Eq. 4 with B = Bm). phase 1..7."""
        return [int(v) for v in self.bias_mean_cdeg[e, phase - 1, action]]


def _expect(cond: bool, message: str) -> None:
    if not cond:
        raise TableError(message)


def decode_table(data: bytes) -> QuantisedTable:
    """Parse and validate a table file; TableError names the first thing wrong."""
    data = bytes(data)
    _expect(len(data) >= HEADER_BYTES, f"table is {len(data)} bytes, shorter than its {HEADER_BYTES}-byte header")
    h = L.unpack_header(data)
    e, stages, flags, f = h.experiences, h.ktl_stages, h.flags, h.q_frac_bits
    _expect(h.magic == MAGIC, f"not a bipedq table: magic 0x{h.magic:08X}, expected 0x{MAGIC:08X} ('BQQT')")
    _expect(h.format_version == FORMAT_VERSION,
            f"table format version {h.format_version}, this build reads {FORMAT_VERSION}")
    _expect(h.header_bytes == HEADER_BYTES, f"table header of {h.header_bytes} bytes, expected {HEADER_BYTES}")
    _expect(h.schema_hash == M.SCHEMA_HASH, f"table built for schema 0x{h.schema_hash:08X}, "
                                            f"this build is schema 0x{M.SCHEMA_HASH:08X}: retrain or re-export")
    _expect(h.profile_hash == P.PROFILE_HASH, f"table built for robot profile 0x{h.profile_hash:08X}, "
                                              f"this build is profile 0x{P.PROFILE_HASH:08X}: retrain")
    _expect(h.generation > 0, "table generation is 0; generations start at 1")
    _expect((h.phases, h.states, h.actions, h.elements) == (PHASES, STATES, ACTIONS, ELEMENTS),
            f"table dimensions phases={h.phases} states={h.states} actions={h.actions} elements={h.elements}, "
            f"expected {PHASES}, {STATES}, {ACTIONS}, {ELEMENTS}")
    _expect(e >= 1, "table holds 0 experiences")
    _expect(stages in (0, KTL_STAGES), f"table has {stages} KTL stages, expected 0 or {KTL_STAGES}")
    _expect(bool(flags & FLAG_KTL) == (stages > 0) and flags & ~FLAG_KTL == 0,
            f"table flags 0x{flags:02X} disagree with its {stages} KTL stages")
    _expect(f <= MAX_FRAC_BITS, f"table Q fraction bits {f} exceed {MAX_FRAC_BITS}")
    want_len = table_length(e, stages)
    _expect(len(data) == want_len, f"table is {len(data)} bytes, its header describes {want_len}")
    body_crc = zlib.crc32(data[HEADER_BYTES:])
    _expect(body_crc == h.crc32, f"table body CRC-32 0x{body_crc:08X} does not match its header's 0x{h.crc32:08X}: "
                                 f"the file is corrupt")

    sections = {s.name: np.empty((e, *s.shape), dtype=s.dtype) for s in L.EXPERIENCE_SECTIONS}
    at = HEADER_BYTES
    for k in range(e):
        for s in L.EXPERIENCE_SECTIONS:
            sections[s.name][k] = np.frombuffer(data, s.dtype, s.count, at).reshape(s.shape)
            at += s.nbytes
    ktl_q = L.ktl_q_section(stages, e)
    ktl = np.frombuffer(data, ktl_q.dtype, ktl_q.count, at).reshape(ktl_q.shape).astype(np.int16) if stages else None
    return QuantisedTable(version=h.format_version, schema_hash=h.schema_hash, profile_hash=h.profile_hash,
                          generation=h.generation, crc32=h.crc32, experiences=e, q_frac_bits=f, ktl_stages=stages,
                          flags=flags, q_int=sections[L.Q.name], bias_mean_cdeg=sections[L.BIAS_MEAN.name],
                          bias_var=sections[L.BIAS_VAR.name] / 100.0, ktl_q_int=ktl, data=data)


# ---- files ---------------------------------------------------------------------------------

def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_table_file(path: str | os.PathLike, t: PolicyTable) -> bytes:
    """Encode and write atomically: a temp file in the same folder, fsync, os.replace. A reader
    sees the old table or the new one, never half of one. Returns the bytes written."""
    data = encode_table(t)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())   # mkstemp's 0600 would make table.bin the odd one out
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)  # make the rename itself durable
    finally:
        os.close(dir_fd)
    return data


def read_table_file(path: str | os.PathLike) -> QuantisedTable:
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise TableError(f"no table file at {path}") from None
    except IsADirectoryError:
        raise TableError(f"{path} is a directory; expected a table file (DIR/table.bin)") from None
    try:
        return decode_table(data)
    except TableError as exc:
        raise TableError(f"{path}: {exc}") from None


def random_table_bytes(generation: int, seed: int | None = None) -> bytes:
    """A valid single-experience table with random Q and biases (the size of a real DAQ/CAQ
    table), for link tests and upload benchmarks. Seeded by `seed`, else by the generation."""
    rng = np.random.default_rng(generation if seed is None else seed)
    for _ in range(5):
        table = PolicyTable(
            q=rng.uniform(-10, 10, (1, *L.Q.shape)),
            bias_mean_cdeg=rng.uniform(-200, 200, (1, *L.BIAS_MEAN.shape)),
            bias_var=rng.uniform(0, 50, (1, *L.BIAS_VAR.shape)),
            ktl_q=None, generation=generation)
        try:
            return encode_table(table)
        except QuantisationError:
            continue  # a near-tie that quantising would break: draw again
    raise RuntimeError("could not draw a quantisable random table")
