"""Optional C build of the per-control-period hot path (_sensors.c), compiled once with the system C
compiler and loaded with cffi; sim2d falls back to the pure Python path (bit-identical
results, about 3x slower per control cycle) when no compiler is available or
SIM2D_PURE_PYTHON=1. The build goes to the user's cache (~/.cache/bipedq-sim2d/, or
$SIM2D_BUILD_DIR), keyed by the source's hash, written atomically so concurrent test
processes never load a half-written library."""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

_SOURCE = Path(__file__).with_name("_sensors.c")
_HEADER = _SOURCE.with_name("_sensors.h")   # the C declarations, also the cffi cdef
# The firmware's perception and goal positions, compiled in beside it: a walk in C perceives
# and turns actions into goals as the robot does.
_FIRMWARE_CORE = Path(__file__).resolve().parent.parent / "firmware" / "core"
_FIRMWARE_HAL = _FIRMWARE_CORE.parent / "hal"
_FIRMWARE_SOURCES = tuple(_FIRMWARE_CORE / n for n in ("state.c", "zmp.c", "policy.c", "gen/bq_profile.c"))
_FIRMWARE_HEADERS = (*(_FIRMWARE_CORE / n for n in ("state.h", "zmp.h", "policy.h", "table_format.h", "gen/bq_profile.h",
                                                    "gen/bq_messages.h", "gen/bq_table_layout.h")),
                     _FIRMWARE_HAL / "hal.h")


def build_dir(name: str, env_var: str) -> Path:
    """Outside the checkout: $env_var, else the user cache, else the temp dir."""
    if os.environ.get(env_var):
        return Path(os.environ[env_var])
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    try:
        cache.mkdir(parents=True, exist_ok=True)
        if os.access(cache, os.W_OK):
            return cache / name
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / name


# Same floating-point results as CPython's: no contraction into FMA, no fast-math.
_CFLAGS = ["-O2", "-shared", "-fPIC", "-std=c11", "-ffp-contract=off", "-fno-fast-math"]


def build_library(source: Path, header: Path, stem: str, where: Path,
                  extra_sources: tuple[Path, ...] = (), extra_headers: tuple[Path, ...] = (),
                  include_dirs: tuple[Path, ...] = ()) -> Path | None:
    """source (which includes header) and extra_sources compiled to where/stem_TAG.so, TAG the
    hash of every source and header and the flags, written atomically; None without a
    compiler or if it does not compile. sim3d's servo steps are built by this too."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None
    try:
        src = b"".join(f.read_bytes() for f in (source, header, *extra_sources, *extra_headers))
    except OSError:
        return None
    tag = hashlib.sha256(src + " ".join(_CFLAGS).encode()).hexdigest()[:16]
    target = where / f"{stem}_{tag}.so"
    if target.exists():
        return target
    where.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=where, suffix=".so")
    os.close(fd)
    try:
        includes = [arg for d in include_dirs for arg in ("-I", str(d))]
        subprocess.run([cc, *_CFLAGS, *includes, "-o", tmp, str(source), *map(str, extra_sources), "-lm"], check=True,
                       capture_output=True, timeout=60)
        os.replace(tmp, target)
    except (OSError, subprocess.SubprocessError):
        return None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def load():
    """(ffi, lib) of the C pipeline, or None for the pure Python path."""
    if os.environ.get("SIM2D_PURE_PYTHON") == "1":
        return None
    try:
        import cffi
        path = build_library(_SOURCE, _HEADER, "sim2d_sensors", build_dir("bipedq-sim2d", "SIM2D_BUILD_DIR"),
                             _FIRMWARE_SOURCES, _FIRMWARE_HEADERS, (_FIRMWARE_CORE, _FIRMWARE_HAL))
        if path is None:
            return None
        ffi = cffi.FFI()
        ffi.cdef(_HEADER.read_text())
        return ffi, ffi.dlopen(str(path))
    except Exception:  # any build or load problem: the Python path is always there
        return None
