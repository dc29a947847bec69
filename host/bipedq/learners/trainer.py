"""A training run: learner + env + episode loop, with DIR/log.csv (one row per episode),
DIR/eval.csv (the greedy policy, every eval_every episodes), DIR/checkpoint.npz (atomic,
resumable), a progress bar, and DIR/table.bin at the end: the best greedy policy evaluated.

The run is a pure function of its RunConfig: the learner's random stream and the env seed of
episode k both derive from (seed, k) (common.episode_rng/env_seed), so a resumed run writes
exactly the log and table of an uninterrupted one.
"""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import shutil
import signal
import time
import tomllib
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from bipedq.errors import UserError
from bipedq.learners import common
from bipedq.learners.caq import CAQ, CAQConfig
from bipedq.learners.daq import DAQ, DAQConfig
from bipedq.learners.ktl import KTL, KTLConfig, load_experience
from bipedq_core import task

CHECKPOINT_FORMAT = 1
LOG_FIELDS = ["episode", "steps", "distance_m", "fallen", "return", "random_steps", "epsilon",
              "crossed", "robot", "fallback_steps"]
LOG_TEXT_FIELDS = ("robot",)     # the robot walked: "nominal" or the family draw's label
# For a run over a robot family, steps / distance_m / fallen / crossed of eval.csv are the mean
# steps and distance and the counts fallen and crossed over the selection robots it walked:
# robots says how many. An evaluation stops early (robots < selection_robots) once it can no
# longer enter the finalists, whatever the robots left would walk (SelectionJudge).
EVAL_FIELDS = ["episode", "steps", "distance_m", "fallen", "crossed", "robots"]
# finalists.csv (a family run): each finalist's figures on the selection robots, then on the
# confirmation robots, and which one table.bin holds.
FINALIST_FIELDS = ["episode", "selection_steps", "selection_distance_m", "selection_crossed",
                   "confirm_steps", "confirm_distance_m", "confirm_fallen", "confirm_crossed", "chosen"]
ALGO_TERRAINS = {"daq": ("flat", "uphill", "downhill"), "caq": ("flat", "uphill", "downhill"),
                 "ktl": ("seesaw",)}
HYPER_CLASSES = {"daq": DAQConfig, "caq": CAQConfig, "ktl": KTLConfig}


def hyper_fields(algo: str) -> set[str]:
    """The names of the learner parameters `algo` takes (RunConfig.hyper's keys)."""
    return {f.name for f in dataclasses.fields(HYPER_CLASSES[algo])}


@dataclass
class RunConfig:
    """Everything a run's result depends on (written into its checkpoint)."""
    algo: str
    terrain: str
    episodes: int
    seed: int = 0
    reward_lambda: float = task.REWARD_LAMBDA
    max_steps: int | None = None          # None: the terrain's episode length (300 / 100)
    experiences: list[str] = field(default_factory=list)
    hyper: dict = field(default_factory=dict)   # overrides of the learner's config dataclass
    robots: str | None = None             # a robot family (configs/robots/NAME.toml or a path):
                                          # a new robot each episode; None: the nominal robot
    selection_robots: int = 50            # with robots: how many of the family's selection
                                          # robots each greedy evaluation walks: as many as
                                          # the held-out judgement (docs/learners.md, "A prior
                                          # margin"; 20 can all be walked by the prior itself)
    finalists: int = 5                    # with robots: the best greedy evaluations kept, the
                                          # untrained policy (the prior) among them, and walked
                                          # again on as many fresh confirmation robots at the
                                          # end; the best there becomes table.bin (finalists.csv)
    eval_every: int = 25                  # episodes between greedy evaluations (eval.csv)
    sim: str = "sim2d"                    # the simulator trained on: sim2d or sim3d
    init: str | None = None               # a trained run (DIR: its checkpoint.npz, else its
                                          # table.bin) the learner starts from (fine-tuning)
    episode_offset: int = 0               # exploration (and the random streams) continue from
                                          # this many episodes: with init, the init run's
    checkpoint_every: int = 50            # episodes between checkpoints (not part of the result)

    def validate(self) -> "RunConfig":
        if self.algo not in ALGO_TERRAINS:
            raise UserError(f"unknown algorithm {self.algo!r}: choose daq, caq or ktl")
        common.check_terrain(self.terrain)
        common.check_terrain(self.terrain, ALGO_TERRAINS[self.algo])
        if self.episodes < 1:
            raise UserError(f"--episodes must be at least 1, not {self.episodes}")
        if self.eval_every < 1:
            raise UserError(f"eval_every must be at least 1, not {self.eval_every}")
        if not 0.0 <= self.reward_lambda <= 0.5:
            raise UserError(f"reward_lambda {self.reward_lambda} is outside the paper's [0, 0.5] (Eq. 9)")
        if self.algo == "ktl" and not self.experiences:
            raise UserError("--algo ktl needs --experience DIR (one per CAQ experience)")
        if self.algo != "ktl" and self.experiences:
            raise UserError("--experience is only for --algo ktl")
        fields = hyper_fields(self.algo)
        unknown = sorted(set(self.hyper) - fields)
        if unknown:
            raise UserError(f"unknown {self.algo} parameter(s) {', '.join(unknown)}: "
                            f"known are {', '.join(sorted(fields))}")
        if float(self.hyper.get("prior_margin", 0.0)) < 0:
            raise UserError(f"prior_margin must be >= 0, not {self.hyper['prior_margin']}")
        if self.robots is not None:
            common.load_robot_family(self.robots)
        if self.selection_robots < 1:
            raise UserError(f"selection_robots must be at least 1, not {self.selection_robots}")
        if self.finalists < 1:
            raise UserError(f"finalists must be at least 1, not {self.finalists}")
        common.check_sim(self.sim)
        if self.episode_offset < 0:
            raise UserError(f"episode_offset must be >= 0, not {self.episode_offset}")
        return self

    @property
    def steps_per_episode(self) -> int:
        return self.max_steps or task.EPISODE_STEPS[self.terrain]

    def result_fields(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("checkpoint_every")
        d.pop("episodes")     # a run may be extended on resume
        return d


def load_config_file(path: str | Path) -> dict:
    """A configs/*.toml experiment: top-level RunConfig fields, [hyper] for the learner."""
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise UserError(f"config {path}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"config {path}: not valid TOML ({e})") from None
    known = {f.name for f in dataclasses.fields(RunConfig)} | {"description"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise UserError(f"config {path}: unknown key(s) {', '.join(unknown)}")
    data.pop("description", None)
    return data


def make_learner(cfg: RunConfig):
    hyper = HYPER_CLASSES[cfg.algo](**cfg.hyper)
    if cfg.algo == "daq":
        return DAQ(hyper)
    if cfg.algo == "caq":
        return CAQ(hyper)
    return KTL([load_experience(d) for d in cfg.experiences], hyper)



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


# ---- files in the run directory ---------------------------------------------------------------

def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)     # readers see the old file or the new one, never half of one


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
    _atomic_write(path, buf.getvalue())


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


def _log_rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """DIR/log.csv as columns of floats (the robot column as text); a column an older log
    lacks reads as zeros."""
    rows = _log_rows(Path(path))
    out = {k: np.array([float(r.get(k) or 0) for r in rows]) for k in LOG_FIELDS if k not in LOG_TEXT_FIELDS}
    out.update({k: np.array([r.get(k) or "" for r in rows]) for k in LOG_TEXT_FIELDS})
    return out


def read_eval_log(path: str | Path) -> dict[str, np.ndarray]:
    """DIR/eval.csv as columns of floats (empty columns for a run without one); robots is 0 in
    an eval.csv written before that column, when every evaluation walked every robot."""
    rows = _log_rows(Path(path))
    return {k: np.array([float(r.get(k) or 0) for r in rows]) for k in EVAL_FIELDS}


def _rewrite_log(path: Path, rows: list[dict], fields: list[str] = LOG_FIELDS) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fields, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    _atomic_write(path, buf.getvalue().encode())


# ---- export -----------------------------------------------------------------------------------

def _separate_greedy(q: np.ndarray, margin: float) -> np.ndarray:
    """A copy of q (rows on the last axis) where every action with a lower index than a row's
    greedy action sits at least `margin` below it. Quantising then cannot create a tie that
    hands the firmware's lowest-index tie-break a different action; only non-greedy values
    move, by less than `margin`."""
    q = np.array(q, dtype=float)
    rows = q.reshape(-1, q.shape[-1])
    best = rows.argmax(axis=1)
    for r in np.nonzero(best > 0)[0]:
        g = best[r]
        lower = rows[r, :g]
        np.minimum(lower, rows[r, g] - margin, out=lower)
    return q


def export_table(path: Path, learner, generation: int) -> None:
    """Write the learner's policy (learner.policy(): a common.Policy; a learner or a
    ktl.Experience) as DIR/table.bin (atomic, via bipedq.tablefile) so that the quantised
    table's greedy actions are the learner's."""
    from bipedq import tablefile
    policy: common.Policy = learner.policy()
    q, ktl_q = policy.q, policy.ktl_q
    values = q.ravel() if ktl_q is None else np.concatenate([q.ravel(), ktl_q.ravel()])
    lsb = 2.0 ** -tablefile.fraction_bits(values)        # the resolution encode_table will use
    for attempt in range(4):
        margin = 2.0 * lsb * (4 ** attempt)   # separating may widen the range and cost a bit
        table = tablefile.PolicyTable(
            q=_separate_greedy(q, margin), bias_mean_cdeg=policy.bias_mean_cdeg,
            bias_var=policy.bias_var,
            ktl_q=None if ktl_q is None else _separate_greedy(ktl_q, margin),
            generation=max(1, generation))
        try:
            tablefile.write_table_file(path, table)
            return
        except tablefile.QuantisationError:
            if attempt == 3:
                raise


# ---- the run ----------------------------------------------------------------------------------

class _StopRequest:
    """First Ctrl-C: finish the episode, checkpoint, stop. Second: stop at once (the last
    checkpoint stays valid; table.bin is only ever written whole)."""

    def __init__(self):
        self.requested = False
        self._old = None

    def __enter__(self):
        try:
            self._old = signal.signal(signal.SIGINT, self._handle)
        except ValueError:        # not the main thread: no handler, Ctrl-C is not ours
            self._old = None
        return self

    def _handle(self, signum, frame):
        self.requested = True
        signal.signal(signal.SIGINT, signal.default_int_handler)

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


@dataclass
class Candidate:
    """One greedy evaluation that table.bin may hold: its episode, its figures (one robot's, or
    the mean and counts over the selection robots) and the learner's arrays then."""
    episode: int
    steps: float
    distance_m: float
    crossed: int
    arrays: dict

    def key(self) -> tuple:
        return (self.crossed, self.steps, self.distance_m)

    def figures(self) -> dict:
        return {"episode": self.episode, "steps": self.steps, "distance_m": self.distance_m,
                "crossed": self.crossed}


class Finalists:
    """The greedy policies table.bin is chosen from: the `size` best evaluations so far, one that
    crossed the seesaw first, then most phases walked, then farthest (a crossing ends the
    episode, so it can be shorter). table.bin holds the best, not the last: with alpha = 0.9
    one fall rewrites the Q entry of a state the walk passes every gait cycle, so the last
    policy of a run can fall where an earlier one walked (docs/learners.md, "Evaluation").
    On the nominal robot size is 1. Over a family the best of ~100 evaluations on the same
    selection robots is the luckiest on them (a winner's curse), so the finalists are walked
    again on fresh robots at the end (confirm)."""

    def __init__(self, size: int = 1, kept: list[Candidate] | None = None):
        self.size = size
        self.kept = sorted(kept or [], key=Candidate.key, reverse=True)[:size]
        self.chosen: Candidate | None = None      # set by confirm_finalists

    @classmethod
    def from_checkpoint(cls, size: int, meta: dict) -> "Finalists":
        """The finalists a checkpoint kept (one written before there were finalists: its best)."""
        if "finalists" in meta:
            return cls(size, [Candidate(**f, arrays=a) for f, a in zip(meta["finalists"], meta["finalist_arrays"])])
        if "best" in meta:
            return cls(size, [Candidate(**meta["best"], arrays=meta["best_arrays"])])
        return cls(size)

    @property
    def best(self) -> Candidate | None:
        return self.kept[0] if self.kept else None

    @property
    def table(self) -> Candidate | None:
        """The policy table.bin holds: the confirmed one, else the best on the selection robots."""
        return self.chosen or self.best

    def entry_key(self) -> tuple | None:
        """The key an evaluation must exceed to become a finalist; None while there is room."""
        return self.kept[-1].key() if len(self.kept) == self.size else None

    def offer(self, episode: int, r: "common.EpisodeResult | Judgement", learner) -> None:
        c = Candidate(episode, r.steps, r.distance_m, int(r.crossed), {})
        if len(self.kept) == self.size and c.key() <= self.kept[-1].key():
            return
        c.arrays = {k: np.array(v, copy=True) for k, v in learner.arrays().items()}
        # a tie keeps the earlier policy ahead (as the single best did: only a better one replaced it)
        at = next((i for i, k in enumerate(self.kept) if c.key() > k.key()), len(self.kept))
        self.kept = (self.kept[:at] + [c] + self.kept[at:])[:self.size]
        self.chosen = None


def confirm_finalists(env, learner, cfg: "RunConfig", robots: list, finalists: Finalists,
                      path: Path) -> Candidate:
    """Walk each finalist greedily on `robots` (fresh ones: the family's confirmation stream)
    and choose the best there, by the same order as on the selection robots; ties keep the
    selection's order. Its figures on the selection robots are biased upward by being the best
    of many; on fresh robots each finalist's are not. DIR/finalists.csv lists both."""
    judged = []
    for c in finalists.kept:
        learner.load_arrays(c.arrays)
        r = judge_greedy(env, learner, c.episode, cfg, robots)
        judged.append((c, r))
    chosen = max(judged, key=lambda cr: (cr[1].crossed, cr[1].steps, cr[1].distance_m))[0]
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(FINALIST_FIELDS)
        for c, r in judged:
            w.writerow([c.episode, f"{c.steps:.2f}", f"{c.distance_m:.4f}", int(c.crossed),
                        f"{r.steps:.2f}", f"{r.distance_m:.4f}", int(r.fallen), int(r.crossed), int(c is chosen)])
    finalists.chosen = chosen
    return chosen


@dataclass
class Judgement:
    """A greedy policy judged on several robots: crossed and fallen are counts, steps and
    distance_m means (Finalists compares crossings, then steps, then distance), over the
    `robots` it walked (all of them unless it stopped early)."""
    steps: float
    distance_m: float
    fallen: int
    crossed: int
    robots: int = 1


def judge_greedy(env, learner, episode: int, cfg: RunConfig, robots: list) -> "common.EpisodeResult | Judgement":
    """The greedy policy as the firmware would run it: on the env's robot, or averaged over
    `robots` (every one walked)."""
    if not robots:
        return common.evaluate_greedy(env, learner, episode, cfg.seed, cfg.steps_per_episode)
    return SelectionJudge(robots).judge(env, learner, episode, cfg)


def mean_steps_ceiling(steps_walked: float, walked: int, robots: int, max_steps: int) -> float:
    """The most mean phases a judgement over `robots` can reach once `walked` of them have
    walked `steps_walked` phases in all: every robot left walks the whole episode."""
    return (steps_walked + (robots - walked) * max_steps) / robots


class SelectionJudge:
    """A family run's selection robots, judging each greedy evaluation on them.

    Most evaluations cannot become finalists: late in a run the finalists fall on a robot or
    two of 50, and a policy that has already fallen on more cannot reach them. So once the
    best key the robots left could give (every one walked in full; on the seesaw, crossing)
    is below the last finalist's, the evaluation stops: the finalists, and so table.bin, are
    exactly those of judging every robot. The robots that made earlier policies fall are walked first,
    where a policy that will not make it shows so soonest. Each robot's episode depends only
    on the robot and the episode (common.evaluate_greedy), and the means are taken in the
    robots' own order, so the order changes no figure of a full judgement."""

    def __init__(self, robots: list, falls: list[int] | None = None):
        self.robots = list(robots)
        self.falls = list(falls) if falls is not None else [0] * len(self.robots)  # per robot, so far

    def walking_order(self) -> list[int]:
        return sorted(range(len(self.robots)), key=lambda i: -self.falls[i])      # ties: robot order

    def judge(self, env, learner, episode: int, cfg: RunConfig, to_beat: tuple | None = None) -> Judgement:
        """Walk the greedy policy on the robots, stopping once its key cannot exceed `to_beat`
        (a Candidate.key(); None: walk every one)."""
        n, results = len(self.robots), {}
        crossed = steps_sum = 0
        crossings_left = task.crossing_task(cfg.terrain)      # only the seesaw has an end to cross to
        for i in self.walking_order():
            r = common.evaluate_greedy(env, learner, episode, cfg.seed, cfg.steps_per_episode, robot=self.robots[i])
            results[i] = r
            self.falls[i] += int(r.fallen)
            crossed, steps_sum = crossed + int(r.crossed), steps_sum + r.steps
            left = n - len(results)
            ceiling = (crossed + left * crossings_left,
                       mean_steps_ceiling(steps_sum, len(results), n, cfg.steps_per_episode))
            if left and to_beat is not None and ceiling < tuple(to_beat[:2]):
                break
        rs = [results[i] for i in sorted(results)]
        return Judgement(float(np.mean([r.steps for r in rs])), float(np.mean([r.distance_m for r in rs])),
                         sum(r.fallen for r in rs), sum(r.crossed for r in rs), len(rs))


@dataclass
class TrainSummary:
    out: Path
    episodes_done: int
    interrupted: bool
    wall_s: float
    episodes_run: int


def train(cfg: RunConfig, out: str | Path, resume: bool = False, progress: bool = True,
          env_factory: Callable | None = None, generation: int | None = None,
          greedy_evals: bool = True, learner_factory: Callable | None = None) -> TrainSummary:
    """Run (or resume) cfg into `out`. table.bin's generation defaults to the export time in
    seconds since 1970, so a newer table always has a higher generation (the robot refuses to
    replace its table with an older or equal one); the table's body is the same for the same
    run either way. greedy_evals=False (training on a robot, where each evaluation would be an
    episode on it), and for a learner whose greedy policy is fixed (KTL over one experience:
    every evaluation the same policy): no eval.csv rows, and table.bin holds the last policy.
    learner_factory: RunConfig -> learner, for a variant of a learner (scripts/caq_variants.py);
    default make_learner."""
    cfg.validate()
    out = Path(out)
    ckpt, log_path, table_path = out / "checkpoint.npz", out / "log.csv", out / "table.bin"
    eval_path = out / "eval.csv"
    learner = (learner_factory or make_learner)(cfg)
    # a policy that cannot change (KTL over one experience) is the same at every evaluation
    greedy_evals = greedy_evals and not getattr(learner, "greedy_is_fixed", False)
    done, spent_before = 0, 0.0
    finalists = Finalists(cfg.finalists if cfg.robots else 1)
    selection_falls = None      # per selection robot, the evaluations so far that fell on it
    if resume:
        if not ckpt.exists():
            raise UserError(f"--resume: {out} holds no checkpoint.npz to resume from")
        meta, arrays = read_checkpoint(ckpt)
        saved = RunConfig(**meta["config"])
        if saved.result_fields() != cfg.result_fields():
            diff = [k for k, v in cfg.result_fields().items() if saved.result_fields().get(k) != v]
            raise UserError(f"--resume: {out} was trained with different {', '.join(diff)}; "
                            "resume with the same settings or use a new --out")
        learner.load_arrays(arrays)
        done = int(meta["episodes_done"])
        spent_before = float(meta.get("train_s", 0.0))
        finalists = Finalists.from_checkpoint(finalists.size, meta)
        selection_falls = meta.get("selection_falls")
        _rewrite_log(log_path, _log_rows(log_path)[:done])   # rows past the checkpoint re-run
        _rewrite_log(eval_path, [r for r in _log_rows(eval_path) if int(r["episode"]) <= done],
                     EVAL_FIELDS)
    else:
        if ckpt.exists() or table_path.exists():
            raise UserError(f"{out} already holds a run: pass --resume, or choose a new --out")
        out.mkdir(parents=True, exist_ok=True)
        _rewrite_log(log_path, [])
        _rewrite_log(eval_path, [], EVAL_FIELDS)
        if cfg.init is not None:
            init_learner(learner, cfg.init)

    if env_factory is not None:
        env = env_factory(cfg.terrain, cfg.reward_lambda)
    else:
        env = common.make_env(cfg.terrain, cfg.reward_lambda, robots=cfg.robots, sim=cfg.sim)
    family = common.load_robot_family(cfg.robots) if cfg.robots else None
    judges = SelectionJudge(family.selection(cfg.selection_robots, cfg.seed), selection_falls) if family else None
    T = learner.config.decay_T
    t0, start = time.perf_counter(), done
    interrupted = False
    from tqdm import tqdm
    width = shutil.get_terminal_size((100, 20)).columns
    bar = tqdm(total=cfg.episodes, initial=done, unit="ep", disable=not progress,
               ncols=width if width >= 40 else 100, desc=f"{cfg.algo} {cfg.terrain}")
    falls = 0
    with _StopRequest() as stop, open(log_path, "a", newline="") as log_file, \
            open(eval_path, "a", newline="") as eval_file, bar:
        log = csv.DictWriter(log_file, LOG_FIELDS, lineterminator="\n")
        evals = csv.DictWriter(eval_file, EVAL_FIELDS, lineterminator="\n")

        def evaluate(episode: int) -> None:
            if judges is None:
                r = judge_greedy(env, learner, episode, cfg, [])
            else:
                r = judges.judge(env, learner, episode, cfg, finalists.entry_key())
            robots = r.robots if judges is not None else 1
            evals.writerow({"episode": episode, "steps": r.steps, "distance_m": f"{r.distance_m:.4f}",
                            "fallen": int(r.fallen), "crossed": int(r.crossed), "robots": robots})
            eval_file.flush()
            # The untrained policy is the curves' baseline only, on the nominal robot; over a
            # family it is the gait prior, which a table must beat on fresh robots to replace.
            # An evaluation that stopped early is below the finalists already.
            if (episode > 0 or family is not None) and (judges is None or robots == len(judges.robots)):
                finalists.offer(episode, r, learner)

        def checkpoint() -> None:
            save_checkpoint(ckpt, cfg, learner, done, spent_before + time.perf_counter() - t0, finalists,
                            judges.falls if judges is not None else None)

        if done == 0 and greedy_evals:
            evaluate(0)
        while done < cfg.episodes:
            if stop.requested:
                interrupted = True
                break
            r = common.run_episode(env, learner, done + cfg.episode_offset, cfg.seed, cfg.steps_per_episode)
            log.writerow({"episode": done + 1, "steps": r.steps, "distance_m": f"{r.distance_m:.4f}",
                          "fallen": int(r.fallen), "return": f"{r.return_:.4f}",
                          "random_steps": r.random_steps,
                          "epsilon": f"{common.greedy_probability(done + cfg.episode_offset, T):.6f}",
                          "crossed": int(r.crossed), "robot": r.robot_id, "fallback_steps": r.fallback_steps})
            log_file.flush()
            done += 1
            falls += r.fallen
            if greedy_evals and (done % cfg.eval_every == 0 or done == cfg.episodes):
                evaluate(done)
            bar.update(1)
            bar.set_postfix_str(f"steps {r.steps}, {r.distance_m:.2f} m, falls {falls}, "
                                f"best greedy {finalists.best.steps if finalists.best else '-'}",
                                refresh=False)
            if done % cfg.checkpoint_every == 0 and done < cfg.episodes:
                checkpoint()
        if not interrupted and family is not None and finalists.kept:
            last = {k: np.array(v, copy=True) for k, v in learner.arrays().items()}
            confirm_finalists(env, learner, cfg, family.confirmation(cfg.selection_robots, cfg.seed),
                              finalists, out / "finalists.csv")
            learner.load_arrays(last)
        checkpoint()
    if not interrupted:        # the checkpoint holds the last policy; table.bin the chosen one
        if finalists.table is not None:
            learner.load_arrays(finalists.table.arrays)
        export_table(table_path, learner, generation=generation or int(time.time()))
    return TrainSummary(out, done, interrupted, time.perf_counter() - t0, done - start)
