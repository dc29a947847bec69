"""What a folder holds, to compare before and after a command: the CLI tests' "nothing changed"."""
from __future__ import annotations

import hashlib
from pathlib import Path


def tree_digest(folder: Path) -> dict[str, str]:
    """Every path under folder: a file's sha256, a folder's "dir" (so a new empty one shows)."""
    return {p.relative_to(folder).as_posix(): "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*"))}
