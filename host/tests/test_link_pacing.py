"""The link's pacing without wall time: the RFC 6298 retransmission timeout from values worked
by hand, its backoff, and the AIMD chunk size and window of a table transfer, on a clock the
test steps itself."""
from __future__ import annotations

import pytest

from bipedq.link.pacing import CHUNK_GROWTH, GROW_AFTER, MIN_CHUNK, RTO_MIN_S, Pace, RtoEstimator


class SteppedClock:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def test_rto_before_any_sample_is_the_links_timeout():
    assert RtoEstimator(cap_s=1.0).rto_s == 1.0  # RFC 6298 (2.1), with our cap as the initial RTO


def test_first_sample_sets_srtt_to_r_and_rttvar_to_half_of_it():
    rto = RtoEstimator(cap_s=10.0)
    rto.answered(0.100)  # (2.2): SRTT = 0.1, RTTVAR = 0.05, RTO = 0.1 + 4 * 0.05
    assert (rto.srtt_s, rto.rttvar_s) == pytest.approx((0.100, 0.050))
    assert rto.rto_s == pytest.approx(0.300)


def test_later_samples_update_rttvar_from_the_old_srtt_then_srtt():
    rto = RtoEstimator(cap_s=10.0)
    rto.answered(0.100)
    rto.answered(0.200)
    # (2.3): RTTVAR = 3/4 * 0.05 + 1/4 * |0.1 - 0.2| = 0.0625; SRTT = 7/8 * 0.1 + 1/8 * 0.2 = 0.1125
    assert (rto.srtt_s, rto.rttvar_s) == pytest.approx((0.1125, 0.0625))
    assert rto.rto_s == pytest.approx(0.1125 + 4 * 0.0625)  # 0.3625


def test_rto_stays_between_the_floor_and_the_links_timeout():
    fast = RtoEstimator(cap_s=1.0)
    fast.answered(0.001)  # 0.001 + 4 * 0.0005 = 0.003 s: below the floor
    assert fast.rto_s == RTO_MIN_S
    slow = RtoEstimator(cap_s=1.0)
    slow.answered(0.500)  # 0.5 + 4 * 0.25 = 1.5 s: above the cap
    assert slow.rto_s == 1.0


def test_each_timeout_doubles_the_rto_up_to_four_times_and_a_sample_ends_the_backoff():
    rto = RtoEstimator(cap_s=10.0)
    rto.answered(0.100)
    seen = []
    for _ in range(4):
        rto.timed_out()
        seen.append(rto.rto_s)
    assert seen == pytest.approx([0.6, 1.2, 1.2, 1.2])  # (5.5), at most MAX_BACKOFF = 2 doublings
    rto.answered(0.100)  # SRTT 0.1, RTTVAR 3/4 * 0.05 = 0.0375, no backoff
    assert rto.rto_s == pytest.approx(0.100 + 4 * 0.0375)


def test_backoff_never_exceeds_the_links_timeout():
    rto = RtoEstimator(cap_s=0.5)
    rto.answered(0.100)
    rto.timed_out()
    assert rto.rto_s == 0.5  # 0.6 capped


def make_pace(window=2, overhead=10, max_chunk=128, timeout_s=0.5, retries=3, clock=None) -> Pace:
    return Pace(timeout_s, retries, window, overhead, max_chunk=max_chunk, clock=clock or SteppedClock())


def test_chunk_size_starts_full_and_halves_per_loss_down_to_the_minimum():
    pace = make_pace(max_chunk=128)
    sizes = [pace.size]
    for _ in range(4):
        pace.lost()
        sizes.append(pace.size)
    assert sizes == [128, 64, 32, MIN_CHUNK, MIN_CHUNK]


def test_chunk_size_grows_additively_per_run_of_answered_frames_up_to_the_maximum():
    pace = make_pace(max_chunk=64)
    for _ in range(2):
        pace.lost()
    assert pace.size == 16
    grown = []
    for _ in range(4 * GROW_AFTER):
        pace.progressed()
        grown.append(pace.size)
    assert grown[GROW_AFTER - 2] == 16 and grown[GROW_AFTER - 1] == 16 + CHUNK_GROWTH
    assert grown[-1] == 64  # 16 -> 32 -> 48 -> 64, and no further


def test_a_loss_restarts_the_run_that_grows_the_chunk():
    pace = make_pace(max_chunk=64)
    pace.lost()  # 32
    for _ in range(GROW_AFTER - 1):
        pace.progressed()
    pace.lost()  # 16, and the run of GROW_AFTER - 1 answers is gone
    pace.progressed()
    assert pace.size == 16
    for _ in range(GROW_AFTER - 1):
        pace.progressed()
    assert pace.size == 16 + CHUNK_GROWTH


def test_window_holds_full_frames_worth_of_wire_bytes():
    pace = make_pace(window=2, overhead=10, max_chunk=128)  # 2 * (128 + 10) = 276 wire bytes
    assert pace.window_wire == 276
    assert pace.room(0)
    assert pace.room(138)  # 138 + 128 + 10 = 276: one more full frame fits
    assert not pace.room(139)
    pace.lost()  # 64-byte chunks: more of them fit in the same window
    assert pace.room(276 - 74) and not pace.room(276 - 73)


def test_an_empty_window_always_has_room_for_one_frame():
    assert make_pace(window=1).room(0)


def test_the_link_counts_as_dead_after_retries_plus_one_timeouts_without_progress():
    clock = SteppedClock()
    pace = make_pace(timeout_s=0.5, retries=3, clock=clock)  # stall after 4 * 0.5 = 2 s
    assert pace.stall_s == 2.0
    clock.now_s += 1.5
    assert not pace.timed_out()
    pace.progressed()  # progress restarts the stall clock
    clock.now_s += 2.0
    assert not pace.timed_out()
    clock.now_s += 0.001
    assert pace.timed_out()


def test_a_timeout_shrinks_the_chunk_and_backs_the_rto_off():
    pace = make_pace(max_chunk=128, timeout_s=10.0)
    pace.answered(0.100)
    assert pace.rto_s == pytest.approx(0.300)
    pace.timed_out()
    assert pace.size == 64 and pace.rto_s == pytest.approx(0.600)
    pace.answered(0.100)
    assert pace.rto_s == pytest.approx(0.100 + 4 * 0.0375)
