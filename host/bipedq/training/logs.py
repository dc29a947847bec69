"""The run folder's CSV logs: log.csv (one row per episode) and eval.csv (the greedy policy,
every eval_every episodes), read as columns; every file of the run written atomically."""
from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import numpy as np

LOG_FIELDS = ["episode", "steps", "distance_m", "fallen", "return", "random_steps", "epsilon",
              "crossed", "robot", "fallback_steps", "sim"]
LOG_TEXT_FIELDS = ("robot", "sim")   # the robot walked: "nominal" or the family draw's label;
                                     # the simulator it walked on
# For a run over a robot family, steps / distance_m / fallen / crossed of eval.csv are the mean
# steps and distance and the counts fallen and crossed over the selection robots it walked:
# robots says how many. An evaluation stops early (robots < selection_robots) once it can no
# longer enter the finalists, whatever the robots left would walk (SelectionJudge).
EVAL_FIELDS = ["episode", "steps", "distance_m", "fallen", "crossed", "robots"]


def log_fields(sims) -> list[str]:
    """log.csv's columns for a run on `sims` (RunConfig.sims): with both simulators LOG_FIELDS,
    the last, sim, saying which one each episode walked; on one, all but sim (as every log
    written before there was a choice: such a run's log is byte for byte what it was, and an
    older log resumes; its simulator is the run's, RunConfig.sim)."""
    return list(LOG_FIELDS) if len(sims) > 1 else LOG_FIELDS[:-1]


def eval_fields(sims) -> list[str]:
    """eval.csv's columns for a run on `sims`: EVAL_FIELDS, whose figures are over every walk on
    every simulator, and with both simulators each one's walks and falls after them
    (SIM_robots, SIM_fallen: fewer walks than the selection robots when the evaluation stopped
    early)."""
    if len(sims) < 2:
        return list(EVAL_FIELDS)
    return EVAL_FIELDS + [f"{s}_{k}" for s in sims for k in ("robots", "fallen")]


def atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)     # readers see the old file or the new one, never half of one


def log_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """DIR/log.csv as columns of floats (the robot and sim columns as text); a column an older
    log lacks reads as zeros (as "" for text: a run on one simulator writes no sim column)."""
    rows = log_rows(Path(path))
    out = {k: np.array([float(r.get(k) or 0) for r in rows]) for k in LOG_FIELDS if k not in LOG_TEXT_FIELDS}
    out.update({k: np.array([r.get(k) or "" for r in rows]) for k in LOG_TEXT_FIELDS})
    return out


def read_eval_log(path: str | Path) -> dict[str, np.ndarray]:
    """DIR/eval.csv as columns of floats (empty columns for a run without one); robots is 0 in
    an eval.csv written before that column, when every evaluation walked every robot."""
    rows = log_rows(Path(path))
    return {k: np.array([float(r.get(k) or 0) for r in rows]) for k in EVAL_FIELDS}


def rewrite_log(path: Path, rows: list[dict], fields: list[str] = LOG_FIELDS) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fields, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write(path, buf.getvalue().encode())
