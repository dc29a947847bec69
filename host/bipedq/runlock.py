"""One writer per output folder: `train`, `sweep`, `report` and `demo` hold an exclusive lock on
DIR/.bipedq.lock while they write DIR, so a second run into the same folder is refused at once,
naming the holder's pid, instead of interleaving its rows with the first's.

The lock is fcntl.flock on an open file: the kernel drops it when the holder exits, however it
exits (a crash, kill -9, a power cut of the PC), so a stale lock file never blocks a new run.
The file holds the holder's pid and command for the message, and is removed when the holder is
done, so a run leaves its folder as it found it but for what it wrote (a folder it created and
left empty is removed too). A lock taken on a file that its holder has just removed is
refused by checking, after flock, that the path still names the file locked.
"""
from __future__ import annotations

import fcntl
import os
import sys
from contextlib import contextmanager
from pathlib import Path

from bipedq.errors import UserError

LOCK_NAME = ".bipedq.lock"


def _output_folder(out: Path) -> Path:
    """`out`, created if need be; a UserError if it is a file (or under one)."""
    if out.exists() and not out.is_dir():
        raise UserError(f"{out} is a file, not a folder: give --out a new or existing folder")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise UserError(f"{out}: {parent} is a file, not a folder")
            break
    out.mkdir(parents=True, exist_ok=True)
    return out


@contextmanager
def hold(out: str | Path, command: str):
    """Create `out` if need be and hold its lock for the block; UserError if another process
    holds it (or `out` is a file)."""
    out = Path(out)
    created = not out.exists()
    out = _output_folder(out)
    lock = out / LOCK_NAME
    fd = _lock(lock, out)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} ({command})\n".encode(), 0)
        yield out
    finally:
        lock.unlink(missing_ok=True)     # before the lock is released: see the module's note
        os.close(fd)
        if created and not any(out.iterdir()):
            out.rmdir()


def _lock(lock: Path, out: Path) -> int:
    """An fd holding the exclusive flock of the file `lock` names now."""
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise UserError(f"{out} is in use by {holder}: one run per folder; wait for it to "
                            "finish, or choose another --out") from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)      # its holder removed it as we locked it: lock the file there now


def argv_command() -> str:
    """The command line of this process, for the lock's holder message."""
    return " ".join(["bipedq", *sys.argv[1:]])[:150]
