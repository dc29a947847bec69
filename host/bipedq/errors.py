"""Errors shared by the host tools."""
from __future__ import annotations

import errno
import linecache
import os


class UserError(Exception):
    """A problem the user can fix (bad file, missing port, wrong table): one clear line, exit 2."""


_CAUSES = {   # errno -> the cause in the user's words (os.strerror's, where it says it plainly)
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOENT: "no such file or folder",
    errno.EEXIST: "a file of that name is already there",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EISDIR: "it is a folder, not a file",
    errno.ENOSPC: "no space left on the device",
    errno.EROFS: "the file system is read-only",
}


_OPERATIONS = {   # the call that failed (pathlib's method, or a builtin on the failing line)
    "mkdir": "create the folder", "touch": "create", "write_text": "write", "write_bytes": "write",
    "read_text": "read", "read_bytes": "read", "unlink": "remove", "rmdir": "remove the folder",
    "rename": "rename", "replace": "replace", "iterdir": "list the folder", "open": "open",
    "chmod": "change the mode of", "stat": "look at",
}


def _operation(e: BaseException) -> str | None:
    """What the program was doing when `e` was raised, from the innermost frame: a pathlib
    method's name, or a builtin call (open, os.replace, ...) on the line that raised."""
    tb = e.__traceback__
    if tb is None:
        return None
    while tb.tb_next is not None:
        tb = tb.tb_next
    name = tb.tb_frame.f_code.co_name
    if name in _OPERATIONS:
        return _OPERATIONS[name]
    line = linecache.getline(tb.tb_frame.f_code.co_filename, tb.tb_lineno)
    for call, words in _OPERATIONS.items():
        if f"{call}(" in line:
            return words
    return None


def describe_os_error(e: OSError | UnicodeDecodeError) -> str:
    """One line for an OSError: the operation, the path and the cause ("cannot create the
    folder runs/x: permission denied"). A UnicodeDecodeError is a binary file read as text."""
    if isinstance(e, UnicodeDecodeError):
        return f"a file is not text (byte {e.start} is not valid {e.encoding}): give a text file"
    cause = _CAUSES.get(e.errno) or e.strerror or str(e) or type(e).__name__
    if e.filename is None:
        return cause
    where = os.fspath(e.filename)
    if e.filename2 is not None:
        where = f"{where} -> {os.fspath(e.filename2)}"
    operation = _operation(e)
    return f"cannot {operation} {where}: {cause}" if operation else f"{where}: {cause}"
