"""The package's own data files, by name, against the user's files, by path.

One rule for every option that takes a data file: a bare name (no '/' and no '.toml') names a
file the package ships, and anything that looks like a path is the user's file, resolved against
the current folder like any path on a command line:

| option | a name NAME is | e.g. |
|---|---|---|
| bipedq train --config | configs/NAME.toml | `--config flat_caq` |
| --robots (train, evaluate, hil, report, sweep files) | configs/robots/NAME.toml | `--robots bioloid` |
| bipedq train --disturbances | configs/disturbances/NAME.toml | `--disturbances pushes` |
| bipedq sweep FILE | configs/sweeps/NAME.toml | `bipedq sweep example --out runs/sweep` |

So `--config flat_caq` is the same experiment from any folder, while `--config configs/flat_caq.toml`
is the file of that path under the current folder (in the checkout's root, the same file). A
name is the package's even if a file of that name happens to be in the current folder. A
missing name is a UserError listing the names there are. Folders a run reads (a KTL config's
experiences, --init) are runs of the user's: always paths, from the current folder.
"""
from __future__ import annotations

import os
from pathlib import Path

from bipedq import paths
from bipedq.errors import UserError
from sim2d.datafile import CONFIGS, data_path   # the rule, one place for sim2d's files and ours

ROBOTS = CONFIGS / "robots"
SWEEPS = CONFIGS / "sweeps"
DISTURBANCES = CONFIGS / "disturbances"


def names(folder: Path) -> list[str]:
    """The names a folder of the package's data offers (its *.toml files' stems)."""
    return sorted(p.stem for p in folder.glob("*.toml"))


def _resolve(name_or_path, folder: Path, what: str, example: str) -> Path:
    known = ", ".join(names(folder)) or "none"
    path = data_path(name_or_path, folder)
    if path != Path(name_or_path):          # a bare name: the package's own file
        name = os.fspath(name_or_path)
        if not path.is_file():
            raise UserError(f"no {what} named {name!r}: the package's are {known} "
                            f"({_shown(folder)}/NAME.toml); a file of your own is given by its "
                            f"path, e.g. ./{name}.toml")
        return path
    if not path.exists():
        raise UserError(f"{what} {os.fspath(path)}: no such file (a path is read from the current "
                        f"folder, {Path.cwd()}; the package's own are given by name alone, e.g. "
                        f"{example}: {known})")
    return path


def _shown(folder: Path) -> str:
    """A folder of the package's data as the checkout names it (configs/robots)."""
    try:
        return str(folder.relative_to(paths.ROOT))
    except ValueError:
        return str(folder)


def config_file(name_or_path: str | os.PathLike) -> Path:
    """An experiment (bipedq train --config): 'flat_caq' -> the package's configs/flat_caq.toml;
    a path -> that file, relative to the current folder. UserError if it is missing."""
    return _resolve(name_or_path, CONFIGS, "config", "--config flat_caq")


def sweep_file(name_or_path: str | os.PathLike) -> Path:
    """A sweep file (bipedq sweep FILE): 'example' -> the package's configs/sweeps/example.toml;
    a path -> that file, relative to the current folder. UserError if it is missing."""
    return _resolve(name_or_path, SWEEPS, "sweep", "bipedq sweep example")


def family_file(name_or_path: str | os.PathLike) -> Path:
    """A robot family (--robots): 'bioloid' -> configs/robots/bioloid.toml; a path -> that file,
    relative to the current folder (sim2d.family.family_path follows the same rule). UserError
    if it is missing."""
    return _resolve(name_or_path, ROBOTS, "robot family", "--robots bioloid")


def disturbance_file(name_or_path: str | os.PathLike) -> Path:
    """A disturbance set (--disturbances): 'pushes' -> configs/disturbances/pushes.toml; a path ->
    that file, relative to the current folder (sim2d.disturbances.disturbance_path follows the
    same rule). UserError if it is missing."""
    return _resolve(name_or_path, DISTURBANCES, "disturbance set", "--disturbances pushes")
