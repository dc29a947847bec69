"""Hypothesis: a stream of frames mixed with garbage, drops, duplicates, bit flips and cut
frames never yields a message that was not sent, and every intact frame that starts after a
delimiter is received, in order."""
from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from bipedq_core import messages as M
from bipedq_core import framing as F

u8 = st.integers(0, 0xFF)
u32 = st.integers(0, 0xFFFFFFFF)

messages = st.one_of(
    st.builds(M.Ping, token=u32),
    st.builds(M.Hello),
    st.builds(M.TableAck, table_id=u8, next_offset=u32, status=st.integers(0, 20), active_generation=u32),
    st.builds(M.TableChunk, table_id=u8, offset=u32, data=st.binary(max_size=M.MAX_CHUNK)),
    st.builds(M.Telemetry, cycle=u32, state=st.integers(0, 81),
              forces_mN=st.tuples(*[st.integers(0, 0xFFFF)] * 8),
              goal_position=st.tuples(*[st.integers(0, 1023)] * 18)),
)

# What happens to each frame on the way.
FATES = ("keep", "keep", "keep", "drop", "duplicate", "garbage_before", "flip_bit", "cut")


@st.composite
def streams(draw):
    sent = draw(st.lists(st.tuples(messages, u8, st.sampled_from(FATES)), min_size=1, max_size=12))
    stream = bytearray()
    expected = []  # intact frames that start right after a delimiter: must be received
    for msg, seq, fate in sent:
        wire = F.encode_frame(msg, seq)
        after_delimiter = not stream or stream[-1] == 0
        if fate == "drop":
            continue
        if fate == "garbage_before":
            stream += draw(st.binary(min_size=1, max_size=40))
            after_delimiter = False
        if fate == "flip_bit":
            i = draw(st.integers(0, len(wire) - 2))
            bad = bytearray(wire)
            bad[i] ^= 1 << draw(st.integers(0, 7))
            stream += bad
            continue
        if fate == "cut":
            stream += wire[:draw(st.integers(1, len(wire) - 1))]
            continue
        copies = 2 if fate == "duplicate" else 1
        for _ in range(copies):
            if after_delimiter:
                expected.append((seq, msg))
            stream += wire
            after_delimiter = True
    return [(seq, msg) for msg, seq, _ in sent], expected, bytes(stream)


def is_subsequence(needle, haystack) -> bool:
    it = iter(haystack)
    return all(any(x == y for y in it) for x in needle)


@settings(derandomize=True, max_examples=300, deadline=None)
@given(streams(), st.integers(1, 64))
def test_a_damaged_stream_never_yields_a_wrong_message(case, piece):
    sent, expected, stream = case
    framer = F.Framer()
    received = []
    for start in range(0, len(stream), piece):  # arbitrary read sizes, as a serial port gives
        received += [(e.seq, e.msg) for e in framer.feed(stream[start:start + piece]) if isinstance(e, F.Received)]
    for r in received:
        assert r in sent, f"received a message that was never sent: {r}"
    assert is_subsequence(expected, received), (expected, received)
    assert framer.counters.frames_ok == len(received)
