"""Live telemetry: a terminal view of one control cycle, a CSV recorder, a ZMP trace plot.

All three consume bipedq_core.messages.Telemetry objects, whatever they came from (a live
RobotLink, a recorded stream), so the decode and record paths are testable without a robot.
"""
from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Iterable, Iterator

from bipedq_core import messages as M
from bipedq_core import profile as P

FOOT_NAMES = ("right", "left")
MODE_NAMES = {m.value: m.name.lower() for m in M.Mode}
NO_ACTION = P.ACTIONS_NO_ACTION

CSV_FIELDS = (
    ["host_time_s", "cycle", "mode", "phase", "support_foot", "state", "action", "action_name",
     "experience", "faults", "fault_names"]
    + [f"{foot}_f{i}_mN" for foot in FOOT_NAMES for i in range(1, 5)]
    + ["zmp_x_dmm", "zmp_y_dmm"]
    + [f"goal_{j}" for j in range(1, P.ROBOT_SERVO_COUNT + 1)]
    + ["compute_us", "cycle_us", "table_generation"]
)


def action_name(action: int) -> str:
    if action == NO_ACTION:
        return "none"
    return P.ACTIONS_NAMES[action] if action < len(P.ACTIONS_NAMES) else f"?{action}"


def fault_names(faults: int) -> str:
    """'servo_silent|fallen', or '' when no fault bit is set."""
    return "|".join(f.name.lower() for f in M.Fault if faults & f.value)


def telemetry_row(t: M.Telemetry, host_time_s: float | None = None) -> dict:
    """One CSV row (CSV_FIELDS) for one telemetry frame."""
    row = {
        "host_time_s": round(host_time_s if host_time_s is not None else time.time(), 4),
        "cycle": t.cycle, "mode": MODE_NAMES.get(t.mode, str(t.mode)), "phase": t.phase,
        "support_foot": FOOT_NAMES[t.support_foot] if t.support_foot < 2 else t.support_foot,
        "state": t.state, "action": t.action, "action_name": action_name(t.action),
        "experience": t.experience, "faults": t.faults, "fault_names": fault_names(t.faults),
        "zmp_x_dmm": t.zmp_x_dmm, "zmp_y_dmm": t.zmp_y_dmm,
        "compute_us": t.compute_us, "cycle_us": t.cycle_us, "table_generation": t.table_generation,
    }
    for k, f in enumerate(t.forces_mN):
        row[f"{FOOT_NAMES[k // 4]}_f{k % 4 + 1}_mN"] = f
    for j, g in enumerate(t.goal_position, start=1):
        row[f"goal_{j}"] = g
    return row


class Recorder:
    """Writes one CSV row per telemetry frame, flushed as it goes (a crash keeps what came)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("w", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=CSV_FIELDS)
        self._writer.writeheader()
        self.rows = 0

    def write(self, t: M.Telemetry, host_time_s: float | None = None) -> None:
        self._writer.writerow(telemetry_row(t, host_time_s))
        self._file.flush()
        self.rows += 1

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @staticmethod
    def check(path: Path) -> None:
        """Raise now the OSError Recorder(path) would raise later (a folder the user cannot write,
        a path that is a folder), so `monitor --record` says so before it connects. It changes
        nothing the recorder would not: an existing file is opened to append and left as it is
        (the recording replaces it only once the link is up), a new one is created and removed
        again; missing folders above it are made, as the recorder makes them."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.exists():
            with open(path, "ab"):
                pass
        else:
            with open(path, "xb"):
                pass
            path.unlink()


def grid_cell(state: int) -> tuple[int, int] | None:
    """(row from the heel, col from -x) of a grid state; None for FALLEN."""
    if state >= P.STATE_GRID_ROWS * P.STATE_GRID_COLS:
        return None
    return divmod(state, P.STATE_GRID_COLS)


def foot_grid_lines(state: int) -> list[str]:
    """The 9x9 grid over the support sole, toe at the top, the ZMP's cell marked."""
    cell = grid_cell(state)
    lines = []
    for row in reversed(range(P.STATE_GRID_ROWS)):
        marks = ["●" if cell == (row, col) else "·" for col in range(P.STATE_GRID_COLS)]
        lines.append(" ".join(marks))
    return lines


class TelemetryStats:
    """Counts and worst figures over the frames seen, for the view and the final summary."""

    def __init__(self):
        self.frames = 0
        self.missed = 0
        self.last_cycle: int | None = None
        self.max_cycle_us = 0
        self.max_compute_us = 0

    def add(self, t: M.Telemetry, divider: int = 1) -> None:
        if self.last_cycle is not None and t.cycle > self.last_cycle + divider:
            self.missed += (t.cycle - self.last_cycle) // max(divider, 1) - 1
        self.last_cycle = t.cycle
        self.frames += 1
        self.max_cycle_us = max(self.max_cycle_us, t.cycle_us)
        self.max_compute_us = max(self.max_compute_us, t.compute_us)


def render(t: M.Telemetry, stats: TelemetryStats):
    """A rich renderable of one telemetry frame."""
    from rich.columns import Columns
    from rich.panel import Panel
    from rich.table import Table

    forces = Table(title="forces (mN)", show_edge=False)
    forces.add_column("foot")
    for i in range(1, 5):
        forces.add_column(f"f{i}", justify="right")
    forces.add_column("total", justify="right")
    for k, foot in enumerate(FOOT_NAMES):
        f = t.forces_mN[4 * k: 4 * k + 4]
        style = "bold" if t.support_foot == k else "dim"
        forces.add_row(foot + (" *" if t.support_foot == k else ""), *map(str, f), str(sum(f)), style=style)

    status = Table.grid(padding=(0, 2))
    status.add_column(style="cyan")
    status.add_column()
    faults = fault_names(t.faults)
    for key, value in [
        ("cycle", str(t.cycle)), ("mode", MODE_NAMES.get(t.mode, str(t.mode))), ("phase", str(t.phase)),
        ("state", "FALLEN" if t.state == P.STATE_FALLEN_STATE else str(t.state)),
        ("action", f"{t.action} {action_name(t.action)}"), ("experience", str(t.experience)),
        ("ZMP", f"x {t.zmp_x_dmm / 10:+.1f} mm  y {t.zmp_y_dmm / 10:+.1f} mm"),
        ("cycle time", f"{t.cycle_us} us (compute {t.compute_us} us, period {P.ROBOT_CONTROL_PERIOD_MS} ms)"),
        ("worst", f"{stats.max_cycle_us} us (compute {stats.max_compute_us} us)"),
        ("table", f"generation {t.table_generation}"),
        ("faults", f"[bold red]{faults}[/]" if faults else "none"),
        ("frames", f"{stats.frames} received, {stats.missed} missed"),
    ]:
        status.add_row(key, value)

    grid = Panel("\n".join(foot_grid_lines(t.state)), title=f"ZMP on {FOOT_NAMES[t.support_foot % 2]} sole",
                 subtitle="toe up, robot's right (-x) at the left", expand=False)
    return Panel(Columns([status, grid, forces]), title="bipedq monitor")


class ZmpPlot:
    """A live matplotlib trace of the ZMP over the sole outline (last `history` points)."""

    def __init__(self, history: int = 300):
        import matplotlib.pyplot as plt

        self.plt = plt
        self.history = history
        self.xs: list[float] = []
        self.ys: list[float] = []
        plt.ion()
        self.fig, self.ax = plt.subplots(figsize=(4, 6))
        half_w, half_l = P.FOOT_WIDTH_DMM / 20, P.FOOT_LENGTH_DMM / 20
        self.ax.add_patch(plt.Rectangle((-half_w, -half_l), 2 * half_w, 2 * half_l, fill=False))
        for k in range(1, P.STATE_GRID_COLS):
            self.ax.axvline(-half_w + 2 * half_w * k / P.STATE_GRID_COLS, lw=0.3, color="0.8")
        for k in range(1, P.STATE_GRID_ROWS):
            self.ax.axhline(-half_l + 2 * half_l * k / P.STATE_GRID_ROWS, lw=0.3, color="0.8")
        self.ax.set_xlim(-half_w * 1.2, half_w * 1.2)
        self.ax.set_ylim(-half_l * 1.2, half_l * 1.2)
        self.ax.set_aspect("equal")
        self.ax.set_xlabel("x (mm)")
        self.ax.set_ylabel("y (mm, toe +)")
        (self.line,) = self.ax.plot([], [], "-", lw=0.8)
        (self.dot,) = self.ax.plot([], [], "o", color="red")

    def add(self, t: M.Telemetry) -> None:
        if t.state == P.STATE_FALLEN_STATE:
            return
        self.xs = (self.xs + [t.zmp_x_dmm / 10])[-self.history:]
        self.ys = (self.ys + [t.zmp_y_dmm / 10])[-self.history:]

    def draw(self) -> None:
        self.line.set_data(self.xs, self.ys)
        self.dot.set_data(self.xs[-1:], self.ys[-1:])
        self.fig.canvas.draw_idle()
        self.plt.pause(0.001)


def monitor(frames: Iterable[M.Telemetry], *, divider: int = 1, record: Path | None = None,
            plot: bool = False, live: bool = True, max_frames: int | None = None,
            duration_s: float | None = None, redraw_s: float = 0.1) -> TelemetryStats:
    """Show (and record / plot) telemetry frames until they end, max_frames or duration_s."""
    from rich.live import Live

    stats = TelemetryStats()
    recorder = Recorder(record) if record else None
    zmp_plot = ZmpPlot() if plot else None
    t_end = time.monotonic() + duration_s if duration_s else None
    t_draw = 0.0
    view = Live(auto_refresh=False) if live else None
    try:
        if view:
            view.start()
        for t in frames:
            stats.add(t, divider)
            if recorder:
                recorder.write(t)
            if zmp_plot:
                zmp_plot.add(t)
            now = time.monotonic()
            if now >= t_draw:
                t_draw = now + redraw_s
                if view:
                    view.update(render(t, stats), refresh=True)
                if zmp_plot:
                    zmp_plot.draw()
            if max_frames and stats.frames >= max_frames:
                break
            if t_end and now >= t_end:
                break
    finally:
        if view:
            view.stop()
        if recorder:
            recorder.close()
    return stats


def listen(port, silence_s: float = 5.0) -> Iterator[M.Telemetry]:
    """Telemetry decoded from an open pyserial port without sending anything (another program
    drives the robot, or a recorded byte stream is replayed). Ends after silence_s of quiet."""
    from bipedq_core.framing import Framer, Received

    framer = Framer()
    quiet_since = time.monotonic()
    while time.monotonic() - quiet_since < silence_s:
        data = port.read(port.in_waiting or 1)
        if not data:
            continue
        quiet_since = time.monotonic()
        for event in framer.feed(data):
            if isinstance(event, Received) and isinstance(event.msg, M.Telemetry):
                yield event.msg
