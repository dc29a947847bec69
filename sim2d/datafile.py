"""sim2d's data files (robot families, disturbance sets): one of the package's by name, or one of
the user's by path, read as TOML. The rule, as bipedq.datafiles has it for configs and sweep
files: a bare name (no '/', no .toml) is the package's own file in its folder, even if a file of
that name is in the current folder; anything else is a path from the current folder."""
from __future__ import annotations

import os
import tomllib
from pathlib import Path

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def data_path(name_or_path: str | Path, folder: Path) -> Path:
    """`folder`/NAME.toml for a bare name, else the path as given."""
    s = os.fspath(name_or_path)
    if "/" in s or os.sep in s or s.endswith(".toml"):
        return Path(name_or_path)
    return folder / f"{s}.toml"


def read_toml(name_or_path: str | Path, folder: Path, what: str, plural: str, error: type[Exception]) -> tuple[Path, dict]:
    """(path, contents) of a data file; `error` (one line naming the file) when it is missing or
    not TOML. what/plural: the kind of file in words ("robot family", "families")."""
    path = data_path(name_or_path, folder)
    try:
        with open(path, "rb") as f:
            return path, tomllib.load(f)
    except FileNotFoundError:
        known = ", ".join(sorted(p.stem for p in folder.glob("*.toml"))) or "none"
        if path.parent == folder:
            raise error(f"{what} {name_or_path!s}: no such file {path}: the {plural} by name are "
                        f"{known} (or give the path of a {what} file)") from None
        raise error(f"{what} {name_or_path!s}: no such file {path} (a path is read from the "
                    f"current folder; the {plural} by name: {known})") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML ({e})") from None
