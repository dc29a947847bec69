"""DIR/checkpoint.npz: the learner's arrays, the run's settings and its finalists, atomic and
resumable; and starting a learner from a trained run (fine-tuning, --init DIR)."""
from __future__ import annotations

import dataclasses
import io
import json
import time
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from bipedq.errors import UserError
from bipedq.learners.caq import CAQ
from bipedq.training.config import RunConfig, make_learner
from bipedq.training.export import export_table
from bipedq.training.logs import atomic_write

if TYPE_CHECKING:
    from bipedq.training.selection import Finalists

CHECKPOINT_FORMAT = 1


def save_checkpoint(path: Path, cfg: RunConfig, learner, episodes_done: int,
                    train_s: float = 0.0, finalists: "Finalists | None" = None,
                    selection_falls: list[int] | None = None) -> None:
    """train_s: wall time spent training so far (over resumes), for reports; not a result.
    "best" is the policy table.bin holds (init_learner and reexport_table read it); "finalists"
    the evaluations it is chosen from, and "selection_falls" the order the selection robots are
    walked in (SelectionJudge), both kept for a resume."""
    meta = {"format": CHECKPOINT_FORMAT, "episodes_done": episodes_done, "train_s": round(train_s, 3),
            "config": dataclasses.asdict(cfg)}
    if selection_falls is not None:
        meta["selection_falls"] = list(map(int, selection_falls))
    arrays = {f"learner_{k}": v for k, v in learner.arrays().items()}
    table = finalists.table if finalists is not None else None
    if table is not None:
        meta["best"] = table.figures()
        arrays.update({f"best_{k}": v for k, v in table.arrays.items()})
        meta["finalists"] = [c.figures() for c in finalists.kept]
        for i, c in enumerate(finalists.kept):
            arrays.update({f"finalist{i}_{k}": v for k, v in c.arrays.items()})
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
    atomic_write(path, buf.getvalue())


def read_checkpoint(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """(meta, learner arrays); UserError naming the file if it is not a checkpoint of ours."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k[len("learner_"):]: z[k] for k in z.files if k.startswith("learner_")}
            best = {k[len("best_"):]: z[k] for k in z.files if k.startswith("best_")}
            finalists: dict[int, dict] = {}
            for k in z.files:
                if k.startswith("finalist"):
                    i, name = k[len("finalist"):].split("_", 1)
                    finalists.setdefault(int(i), {})[name] = z[k]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as e:
        raise UserError(f"checkpoint {path} is corrupt ({type(e).__name__}: {e}); "
                        "delete it to start over") from None
    if not isinstance(meta, dict) or meta.get("format") != CHECKPOINT_FORMAT:
        raise UserError(f"checkpoint {path} has an unknown format; delete it to start over")
    if best:
        meta["best_arrays"] = best
    if finalists:
        meta["finalist_arrays"] = [finalists[i] for i in sorted(finalists)]
    return meta, arrays


def init_learner(learner, directory: str | Path) -> int:
    """Load a trained run into a fresh learner (fine-tuning: --init DIR): its checkpoint's best
    policy (the one its table.bin holds) or last one, else its table.bin. Returns the episodes
    that run trained (0 from a table alone). A DAQ run's Q starts a CAQ learner with Bm = 0 and
    Bv at its initial value; a CAQ run's Q starts a DAQ learner (its bias is dropped)."""
    directory = Path(directory)
    ckpt = directory / "checkpoint.npz"
    if not ckpt.exists() and not (directory / "table.bin").exists():
        raise UserError(f"--init {directory}: holds neither checkpoint.npz nor table.bin of a trained run")
    if ckpt.exists():
        meta, arrays = read_checkpoint(ckpt)
        arrays = dict(meta.get("best_arrays") or arrays)
        episodes = int(meta.get("episodes_done", 0))
    else:
        from bipedq import tablefile
        table = tablefile.read_table_file(directory / "table.bin")
        if table.is_ktl or table.experiences != 1:
            raise UserError(f"--init {directory}: a KTL table starts no learner; give its run's checkpoint")
        arrays = {"q": np.asarray(table.q[0], float), "bias_mean_cdeg": np.asarray(table.bias_mean_cdeg[0], float),
                  "bias_var_deg2": np.asarray(table.bias_var[0], float)}
        episodes = 0
    if isinstance(learner, CAQ):
        arrays.setdefault("bias_mean_cdeg", np.zeros_like(learner.bias_mean_cdeg))
        arrays.setdefault("bias_var_deg2", np.full_like(learner.bias_var_deg2, learner.config.bv_init_deg2))
    try:
        learner.load_arrays(arrays)
    except UserError as e:
        raise UserError(f"--init {directory}: {e}") from None
    return episodes


def reexport_table(out: str | Path, generation: int | None = None) -> Path:
    """Write DIR/table.bin again from its checkpoint's best policy (the last one if the run kept
    no best): for a table whose header names an older protocol schema or robot profile. The
    policy is the one trained; only the header changes. A KTL run's experiences must be
    current first."""
    out = Path(out)
    ckpt = out / "checkpoint.npz"
    if not ckpt.exists():
        raise UserError(f"{out}: no checkpoint.npz to export a table from")
    meta, arrays = read_checkpoint(ckpt)
    learner = make_learner(RunConfig(**meta["config"]))
    learner.load_arrays(meta.get("best_arrays") or arrays)
    export_table(out / "table.bin", learner, generation=generation or int(time.time()))
    return out / "table.bin"
