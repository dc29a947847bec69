"""The training job: one `bipedq train` in a worker (the command itself, so a sweep's run is what
`bipedq train` writes for the same options), with a watcher that reports its episodes and, on
Ray, sends each new checkpoint back as a snapshot the driver can resume from."""
from __future__ import annotations

import contextlib
import io
import threading
from dataclasses import dataclass
from pathlib import Path

from bipedq.errors import UserError
from bipedq.experiments.sweep.executor import Interrupted

POLL_S = 0.3


@dataclass(frozen=True)
class TrainRun:
    """One run of a sweep: its folder under the sweep's --out and the `bipedq train` options
    that make it (without --out, --resume, --quiet: the job adds those)."""
    name: str
    options: tuple[str, ...]
    episodes: int
    deps: tuple[str, ...] = ()          # runs whose table.bin it reads (KTL's experiences)

    def argv(self, resume: bool = False) -> list[str]:
        return ["train", *self.options, "--out", self.name, "--quiet"] + (["--resume"] if resume else [])

    def command(self) -> str:
        """The shell command that makes this run by hand, from the sweep's --out."""
        import shlex
        return "bipedq " + " ".join(shlex.quote(a) for a in ["train", *self.options, "--out", self.name])


def parse_train_args(argv: list[str]):
    """bipedq train's own parser over argv; a UserError (not argparse's exit) if it refuses."""
    from bipedq import cli
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return cli.build_parser().parse_args(argv)
    except SystemExit:
        lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
        raise UserError(lines[-1] if lines else f"bipedq {' '.join(argv)}: refused") from None


def _complete_lines(data: bytes) -> bytes:
    """A CSV as far as its last complete row (the trainer may be writing the next one)."""
    end = data.rfind(b"\n")
    return data[:end + 1] if end >= 0 else b""


def _rows(path: Path) -> int:
    try:
        return max(0, path.read_bytes().count(b"\n") - 1)
    except OSError:     # not there yet, or its folder is a file: the training says so, not the watcher
        return 0


@contextlib.contextmanager
def watch_run(out: Path, progress):
    """While the body trains into `out`, report its episodes (log.csv rows); if the runner wants
    files, each new checkpoint.npz with the logs as far as they go (checkpoint read first, so
    the logs hold at least its episodes: bipedq train --resume drops the rows past it)."""
    stop = threading.Event()
    ckpt = out / "checkpoint.npz"

    def mtime() -> int:
        try:
            return ckpt.stat().st_mtime_ns
        except OSError:     # as _rows: a watcher thread never raises (nothing would report it)
            return 0

    def loop() -> None:
        rows, seen = -1, mtime()
        while not stop.wait(POLL_S):
            n = _rows(out / "log.csv")
            m = mtime()
            if getattr(progress, "files_wanted", False) and m != seen:
                seen = m
                try:
                    files = {f"{out.as_posix()}/checkpoint.npz": ckpt.read_bytes()}
                    logs = {f"{out.as_posix()}/{name}": _complete_lines((out / name).read_bytes())
                            for name in ("log.csv", "eval.csv")}
                except OSError:
                    continue
                progress(n, {**logs, **files})      # logs first: the driver writes in this order
                rows = n
            elif n != rows:
                progress(n)
                rows = n

    thread = threading.Thread(target=loop, name=f"watch {out}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def train_job(run: TrainRun, progress) -> str:
    """Run (or resume, from its checkpoint) one sweep run with `bipedq train`, in the sweep's
    root (the working directory). Returns bipedq train's summary line."""
    from bipedq.commands import train as train_command
    out = Path(run.name)
    resume = (out / "checkpoint.npz").exists()
    args = parse_train_args(run.argv(resume))
    printed, errors = io.StringIO(), io.StringIO()
    with watch_run(out, progress), contextlib.redirect_stdout(printed), contextlib.redirect_stderr(errors):
        status = train_command.run(args)
    if status == 130:     # bipedq train's line: "interrupted: checkpoint saved at episode N; ..."
        said = [ln for ln in errors.getvalue().splitlines() if ln.startswith("interrupted: ")]
        raise Interrupted(said[0].split(": ", 1)[1].split(";")[0] if said else "stopped at its checkpoint")
    if status != 0:
        raise RuntimeError(f"bipedq train exited with status {status}: {errors.getvalue().strip()}")
    return printed.getvalue().strip().splitlines()[0]
