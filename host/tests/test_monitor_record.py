"""bipedq monitor: telemetry frames written into a real pty come out decoded, on screen and in CSV."""
from __future__ import annotations

import csv
import os
import threading
import tty

import pytest
import serial

from bipedq import monitor as mon
from bipedq.cli import main
from bipedq_core import messages as M
from bipedq_core import profile as P
from bipedq_core.framing import encode_frame


def telemetry(cycle: int, **kw) -> M.Telemetry:
    base = dict(cycle=cycle, mode=M.Mode.WALK, phase=1 + cycle % 7, support_foot=cycle % 2,
                state=cycle % 82, action=cycle % 16, forces_mN=tuple(100 * k + cycle for k in range(8)),
                zmp_x_dmm=-50 + cycle, zmp_y_dmm=120 - cycle, goal_position=tuple(500 + j for j in range(18)),
                compute_us=40 + cycle, cycle_us=900 + cycle, table_generation=3)
    base.update(kw)
    return M.Telemetry(**base)


@pytest.fixture
def pty_pair():
    master, slave = os.openpty()
    tty.setraw(slave)
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


def write_stream(master: int, frames: list[bytes]) -> threading.Thread:
    def run():
        for i, f in enumerate(frames):
            # Garbage ended by a delimiter between frames: the framer drops it and loses no frame.
            os.write(master, (b"\x13\x37\xff\x00" if i % 3 == 0 else b"") + f)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def test_monitor_records_every_frame_from_a_pty(pty_pair, tmp_path, capsys):
    master, path = pty_pair
    sent = [telemetry(c) for c in range(40)] + [telemetry(40, faults=M.Fault.FALLEN | M.Fault.SERVO_SILENT,
                                                          state=P.STATE_FALLEN_STATE, action=255)]
    out = tmp_path / "telemetry.csv"
    # Open the port before the robot talks: opening a tty flushes what it holds.
    with serial.serial_for_url(path, baudrate=57600, timeout=0.05) as port:
        write_stream(master, [encode_frame(t, seq=i) for i, t in enumerate(sent)])
        stats = mon.monitor(mon.listen(port, silence_s=3), record=out, live=False, max_frames=len(sent))
    assert (stats.frames, stats.missed) == (len(sent), 0)
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == len(sent)
    assert list(rows[0].keys()) == mon.CSV_FIELDS
    for row, t in zip(rows, sent):
        assert int(row["cycle"]) == t.cycle
        assert int(row["state"]) == t.state
        assert [int(row[f"{foot}_f{i}_mN"]) for foot in ("right", "left") for i in range(1, 5)] == list(t.forces_mN)
        assert int(row["goal_18"]) == t.goal_position[17]
        assert int(row["zmp_x_dmm"]) == t.zmp_x_dmm
    assert rows[-1]["action_name"] == "none"
    assert rows[-1]["fault_names"] == "servo_silent|fallen"
    assert rows[5]["action_name"] == P.ACTIONS_NAMES[5]


def test_stats_count_missed_frames_from_cycle_gaps():
    stats = mon.TelemetryStats()
    for c in (10, 12, 14, 20, 22):  # divider 2: 16 and 18 missing
        stats.add(telemetry(c, cycle_us=1000 + c), divider=2)
    assert (stats.frames, stats.missed, stats.max_cycle_us) == (5, 2, 1022)


def test_view_marks_the_zmp_cell_on_the_grid():
    state = 3 * P.STATE_GRID_COLS + 7  # row 3 from the heel, col 7 from -x
    lines = mon.foot_grid_lines(state)
    assert len(lines) == P.STATE_GRID_ROWS
    row_from_top = P.STATE_GRID_ROWS - 1 - 3
    assert lines[row_from_top].split()[7] == "●"
    assert sum(line.count("●") for line in lines) == 1
    assert all("●" not in line for line in mon.foot_grid_lines(P.STATE_FALLEN_STATE))


def test_view_renders_a_frame():
    from rich.console import Console

    console = Console(width=140, record=True)
    stats = mon.TelemetryStats()
    t = telemetry(7, faults=M.Fault.FOOT_LEFT_SILENT)
    stats.add(t)
    console.print(mon.render(t, stats))
    text = console.export_text()
    assert "foot_left_silent" in text and "907 us" in text and P.ACTIONS_NAMES[7] in text


def test_silent_port_is_a_clear_error(pty_pair, capsys):
    _, path = pty_pair
    assert main(["monitor", "--port", path, "--listen", "--quiet", "--silence", "0.3"]) == 2
    assert "no telemetry" in capsys.readouterr().err


def test_zmp_plot_traces_the_last_points_and_skips_falls():
    import matplotlib

    matplotlib.use("Agg")  # the live window's drawing, without a display
    plot = mon.ZmpPlot(history=5)
    for c in range(8):
        plot.add(telemetry(c, state=10, zmp_x_dmm=10 * c, zmp_y_dmm=-10 * c))
    plot.add(telemetry(9, state=P.STATE_FALLEN_STATE, zmp_x_dmm=999))
    plot.draw()
    xs, ys = plot.line.get_data()
    assert list(xs) == [3.0, 4.0, 5.0, 6.0, 7.0]  # mm, the last five, the fall left out
    assert list(ys) == [-3.0, -4.0, -5.0, -6.0, -7.0]
    plot.plt.close(plot.fig)
