"""The host-driven walk's link budget (docs/protocol.md "Host-driven walk"): one phase's
exchange, every frame with its framing (COBS, delimiter, header, CRC), fits in 10% of the
shortest gait phase at 57,600 baud."""
from bipedq_core.framing import encode_frame
from bipedq_core import messages as M
from bipedq_core import profile as P

BAUD = 57_600
BITS_PER_BYTE = 10            # 8N1: start, 8 data, stop


def exchange_wire_bytes() -> dict[str, int]:
    """Wire bytes of one phase: the report, the answer, and the one HOST_ALIVE the host sends
    while it waits for the next report."""
    report = M.PhaseReport(step=65535, cycles=65535, phase=7, state=81, zmp_x_dmm=-32768, zmp_y_dmm=32767,
                           support_foot=1, stage=2, flags=7, prev_action=255)
    answer = M.PhaseAction(step=65535, action=15, bias_cdeg=(-3000,) * 7)
    return {"phase_report": len(encode_frame(report, 255)), "phase_action": len(encode_frame(answer, 255)),
            "host_alive": len(encode_frame(M.HostAlive(), 255))}


def test_a_phase_exchange_takes_at_most_a_tenth_of_the_shortest_phase_at_57600_baud():
    sizes = exchange_wire_bytes()
    assert sizes == {"phase_report": 22, "phase_action": 25, "host_alive": 8}   # the figures of the doc
    line_ms = sum(sizes.values()) * BITS_PER_BYTE / BAUD * 1000.0
    shortest_phase_ms = min(P.GAIT_PHASE_CYCLES) * P.ROBOT_CONTROL_PERIOD_MS
    assert shortest_phase_ms == 100
    assert line_ms <= 0.10 * shortest_phase_ms, f"{line_ms:.2f} ms of a {shortest_phase_ms} ms phase"
