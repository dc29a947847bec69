"""The executor's one progress view: runs done, running and waiting, episodes per second over
the whole grid, an ETA, and every failure with its run name and error line. On a terminal a
rich live panel (on stderr); otherwise plain lines, one per event, each ending in the counts."""
from __future__ import annotations

import sys
import time


def _duration(s: float | None) -> str:
    if s is None:
        return "?"
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


def summary(st) -> str:
    return (f"{st.done}/{st.total} done, {len(st.running)} running, {st.waiting} waiting, "
            f"{len(st.failed)} failed; {st.rate:.1f} episodes/s; ETA {_duration(st.eta_s)}")


class PlainView:
    """Lines on a stream: each event, and the counts every `every_s` seconds when nothing happens."""

    def __init__(self, stream=None, every_s: float = 30.0):
        self.stream = stream or sys.stdout
        self.every_s = every_s
        self._last = 0.0

    def _print(self, line: str) -> None:
        print(line, file=self.stream, flush=True)
        self._last = time.monotonic()

    def start(self, st) -> None:
        self._print(f"{st.title + ': ' if st.title else ''}{st.total} runs on {st.runner}; {summary(st)}")

    def event(self, line: str, st) -> None:
        self._print(f"  {line}  [{summary(st)}]")

    def update(self, st) -> None:
        if time.monotonic() - self._last >= self.every_s:
            self._print(f"  ... {summary(st)}")

    def stop(self, st) -> None:
        self._print(f"{summary(st)}; {_duration(st.elapsed_s)} wall")
        for key, line in st.failed.items():
            self._print(f"  failed {key}: {line}")


class RichView:
    """A live panel: the counts, the runs in flight with their episodes, the failures."""

    def __init__(self):
        from rich.console import Console
        self.console = Console(stderr=True)
        self._live = None

    def _render(self, st):
        from rich.console import Group
        from rich.table import Table
        from rich.text import Text
        head = Text(f"{st.title + ': ' if st.title else ''}{summary(st)}  ({st.runner}, "
                    f"{_duration(st.elapsed_s)})", style="bold")
        parts = [head]
        if st.running:
            t = Table(box=None, show_header=False, pad_edge=False)
            for key, done, work in st.running:
                frac = done / work if work else 0.0
                bar = "#" * int(20 * frac) + "." * (20 - int(20 * frac))
                t.add_row(Text(key), Text(f"[{bar}]"), Text(f"{done}/{work} ep"))
            parts.append(t)
        for key, line in st.failed.items():
            parts.append(Text(f"FAILED {key}: {line}", style="red"))
        return Group(*parts)

    def start(self, st) -> None:
        from rich.live import Live
        self._live = Live(self._render(st), console=self.console, refresh_per_second=4, transient=False)
        self._live.start()

    def event(self, line: str, st) -> None:
        if not line.startswith(("start ", "FAILED ")):     # failures stay in the panel
            self.console.print("  " + line)
        self.update(st)

    def update(self, st) -> None:
        if self._live:
            self._live.update(self._render(st))

    def stop(self, st) -> None:
        if self._live:
            self._live.update(self._render(st))
            self._live.stop()
            self._live = None


def make_view(plain: bool | None = None):
    """RichView on a terminal, PlainView otherwise (or when plain=True)."""
    if plain is None:
        plain = not sys.stderr.isatty()
    return PlainView() if plain else RichView()
