"""The training loop: learner + env + episodes, with the logs, the greedy evaluations, the
checkpoints, Ctrl-C, and table.bin at the end (bipedq.training, whose docstring says more)."""
from __future__ import annotations

import csv
import shutil
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from bipedq import runlock
from bipedq.errors import UserError
from bipedq.learners import common
from bipedq import envs
from bipedq.training import episode_loop
from bipedq.training.checkpoint import init_learner, read_checkpoint, save_checkpoint
from bipedq.training.config import RunConfig, make_learner
from bipedq.training.export import export_table
from bipedq.training.logs import eval_fields, log_fields, log_rows, rewrite_log
from bipedq.training.selection import Finalists, SelectionJudge, Walk, confirm_finalists, judge_greedy

LINE_WINDOW = 5    # the episodes a plain progress line sums up (as the summary's "last 5")


def _print_line(cfg: RunConfig, done: int, recent: list, finalists: Finalists) -> None:
    """A progress line for logs (stderr without a terminal), one every log_every episodes."""
    n = len(recent)
    best = finalists.best.steps if finalists.best else "-"
    print(f"{cfg.algo} {cfg.terrain}: episode {done}/{cfg.episodes}; last {n}: "
          f"{sum(r.steps for r in recent) / n:.1f} steps, {sum(r.distance_m for r in recent) / n:.3f} m, "
          f"{sum(int(r.fallen) for r in recent)} fell; best greedy {best}", file=sys.stderr, flush=True)


def _settings_diff(saved: RunConfig, cfg: RunConfig) -> str:
    """The settings two runs differ in, a learner parameter by its own name:
    "decay_T (run: 12.0, now: 24.0)"."""
    a, b = saved.result_fields(), cfg.result_fields()
    hyper_a, hyper_b = a.pop("hyper"), b.pop("hyper")
    def shown(d: dict, k: str) -> str:
        return repr(d[k]) if k in d else "default"
    diffs = [f"{k} (run: {shown(a, k)}, now: {shown(b, k)})" for k in b if a.get(k) != b[k]]
    diffs += [f"{k} (run: {shown(hyper_a, k)}, now: {shown(hyper_b, k)})"
              for k in sorted(set(hyper_a) | set(hyper_b)) if hyper_a.get(k) != hyper_b.get(k)]
    return "different " + ", ".join(diffs)


def check_log_matches(log_path: Path, episodes_done: int, sims: tuple[str, ...] = ("sim2d",)) -> None:
    """A resume continues log.csv from the checkpoint's episode: refuse (UserError) a log that
    is missing, is not a log of ours, or holds fewer rows than the checkpoint's episodes (rows
    past it are the episodes after the checkpoint, which the resume runs again). Its header
    must be the run's (logs.log_fields(sims)): on one simulator without the sim column, as
    every log written before runs over both (so such a log resumes), over both with it."""
    hint = "restore it, or start a new run with a new --out"
    if not log_path.exists():
        raise UserError(f"--resume: {log_path} is missing while the checkpoint is at episode "
                        f"{episodes_done}; {hint}")
    with open(log_path, newline="") as f:
        header = next(csv.reader(f), [])
    fields = log_fields(sims)
    if header != fields:
        raise UserError(f"--resume: {log_path} is not a training log of this run (its header is not "
                        f"{','.join(fields)}); {hint}")
    rows = log_rows(log_path)
    try:
        episodes = [int(r["episode"]) for r in rows[:episodes_done]]
    except (TypeError, ValueError):
        episodes = []
    if episodes != list(range(1, episodes_done + 1)):
        raise UserError(f"--resume: {log_path} holds {len(rows)} rows, not the episodes 1.."
                        f"{episodes_done} the checkpoint was saved after (cut or garbled); {hint}")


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


def _walks(cfg: RunConfig, family, dset, stream: str) -> list[Walk]:
    """The walks a greedy evaluation is judged on (stream "selection") or a finalist confirmed
    on ("confirmation"): the family's robots of that stream (without a family, the env's own
    robot), on each of the run's simulators, each under the disturbance set's draw of the same
    stream for that simulator (robot k with episode k: the same test for every policy judged)."""
    robots = getattr(family, stream)(cfg.selection_robots, cfg.seed) if family is not None else [None]
    walks = []
    for sim in cfg.sims:
        draws = getattr(dset, stream)(len(robots), cfg.seed, sim) if dset is not None else [None] * len(robots)
        walks += [Walk(robot, sim, d) for robot, d in zip(robots, draws)]
    return walks


@dataclass
class TrainSummary:
    out: Path
    episodes_done: int
    interrupted: bool
    wall_s: float
    episodes_run: int


def train(cfg: RunConfig, out: str | Path, resume: bool = False, progress: bool = True,
          env_factory: Callable | None = None, generation: int | None = None,
          greedy_evals: bool = True, learner_factory: Callable | None = None,
          log_every: int | None = None) -> TrainSummary:
    """Run (or resume) cfg into `out`. table.bin's generation defaults to the export time in
    seconds since 1970, so a newer table always has a higher generation (the robot refuses to
    replace its table with an older or equal one); the table's body is the same for the same
    run either way. greedy_evals=False (training on a robot, where each evaluation would be an
    episode on it), and for a learner whose greedy policy is fixed (KTL over one experience:
    every evaluation the same policy): no eval.csv rows, and table.bin holds the last policy.
    env_factory: (terrain, reward_lambda) -> env instead of envs.make_env (over both simulators
    called once for each, with sim= too).
    learner_factory: RunConfig -> learner, for a variant of a learner (scripts/caq_variants.py);
    default make_learner. log_every: without a progress bar (no terminal), a plain line on
    stderr every this many episodes. `out` is locked for the run (bipedq.runlock): a second
    run into it is refused."""
    cfg.validate()
    with runlock.hold(out, runlock.argv_command()) as out:
        return _train_locked(cfg, out, resume, progress, env_factory, generation, greedy_evals,
                             learner_factory, log_every)


def _train_locked(cfg, out: Path, resume, progress, env_factory, generation, greedy_evals,
                  learner_factory, log_every) -> TrainSummary:
    ckpt, log_path, table_path = out / "checkpoint.npz", out / "log.csv", out / "table.bin"
    eval_path = out / "eval.csv"
    sims, eval_cols, log_cols = cfg.sims, eval_fields(cfg.sims), log_fields(cfg.sims)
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
            raise UserError(f"--resume: {out} was trained with {_settings_diff(saved, cfg)}; "
                            "resume with the same settings or use a new --out")
        learner.load_arrays(arrays)
        done = int(meta["episodes_done"])
        check_log_matches(log_path, done, sims)
        spent_before = float(meta.get("train_s", 0.0))
        finalists = Finalists.from_checkpoint(finalists.size, meta)
        selection_falls = meta.get("selection_falls")
        rewrite_log(log_path, log_rows(log_path)[:done], log_cols)   # rows past the checkpoint re-run
        rewrite_log(eval_path, [r for r in log_rows(eval_path) if int(r["episode"]) <= done],
                     eval_cols)
    else:
        if ckpt.exists() or table_path.exists():
            raise UserError(f"{out} already holds a run: pass --resume, or choose a new --out")
        rewrite_log(log_path, [], log_cols)
        rewrite_log(eval_path, [], eval_cols)
        if cfg.init is not None:
            init_learner(learner, cfg.init)

    # one env per simulator (env_factory: (terrain, lambda), and sim= over both), each drawing
    # its episode's robot of the family and its disturbances at reset
    dset = envs.load_disturbances(cfg.disturbances, cfg.terrain) if cfg.disturbances else None
    if env_factory is not None:
        by_sim = {s: env_factory(cfg.terrain, cfg.reward_lambda, **({"sim": s} if len(sims) > 1 else {}))
                  for s in sims}
    else:
        by_sim = {s: envs.make_env(cfg.terrain, cfg.reward_lambda, robots=cfg.robots, sim=s, disturbances=dset)
                  for s in sims}
    env = by_sim[sims[0]]
    family = envs.load_robot_family(cfg.robots) if cfg.robots else None
    judges = None
    if family is not None or len(sims) > 1 or dset is not None:
        judges = SelectionJudge(_walks(cfg, family, dset, "selection"), selection_falls)
    T = learner.config.decay_T
    t0, start = time.perf_counter(), done
    interrupted = False
    from tqdm import tqdm
    width = shutil.get_terminal_size((100, 20)).columns
    bar = tqdm(total=cfg.episodes, initial=done, unit="ep", disable=not progress,
               ncols=width if width >= 40 else 100, desc=f"{cfg.algo} {cfg.terrain}")
    falls, recent = 0, []
    with _StopRequest() as stop, open(log_path, "a", newline="") as log_file, \
            open(eval_path, "a", newline="") as eval_file, bar:
        log = csv.DictWriter(log_file, log_cols, lineterminator="\n")
        evals = csv.DictWriter(eval_file, eval_cols, lineterminator="\n")

        def evaluate(episode: int) -> None:
            if judges is None:
                r = judge_greedy(env, learner, episode, cfg, [])
            else:
                r = judges.judge(by_sim, learner, episode, cfg, finalists.entry_key())
            robots = r.robots if judges is not None else 1
            row = {"episode": episode, "steps": r.steps, "distance_m": f"{r.distance_m:.4f}",
                   "fallen": int(r.fallen), "crossed": int(r.crossed), "robots": robots}
            for s, (walked, fell) in (getattr(r, "by_sim", None) or {}).items():
                row[f"{s}_robots"], row[f"{s}_fallen"] = walked, fell
            evals.writerow(row)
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
            sim = cfg.episode_sim(done + cfg.episode_offset)
            r = episode_loop.run_episode(by_sim[sim], learner, done + cfg.episode_offset, cfg.seed,
                                         cfg.steps_per_episode)
            row = {"episode": done + 1, "steps": r.steps, "distance_m": f"{r.distance_m:.4f}",
                   "fallen": int(r.fallen), "return": f"{r.return_:.4f}",
                   "random_steps": r.random_steps,
                   "epsilon": f"{common.greedy_probability(done + cfg.episode_offset, T):.6f}",
                   "crossed": int(r.crossed), "robot": r.robot_id, "fallback_steps": r.fallback_steps}
            if len(sims) > 1:
                row["sim"] = sim
            log.writerow(row)
            log_file.flush()
            done += 1
            falls += r.fallen
            recent = (recent + [r])[-LINE_WINDOW:]
            if greedy_evals and (done % cfg.eval_every == 0 or done == cfg.episodes):
                evaluate(done)
            bar.update(1)
            bar.set_postfix_str(f"steps {r.steps}, {r.distance_m:.2f} m, falls {falls}, "
                                f"best greedy {finalists.best.steps if finalists.best else '-'}",
                                refresh=False)
            if log_every and (done % log_every == 0 or done == cfg.episodes):
                _print_line(cfg, done, recent, finalists)
            if done % cfg.checkpoint_every == 0 and done < cfg.episodes:
                checkpoint()
        if not interrupted and family is not None and finalists.kept:
            last = {k: np.array(v, copy=True) for k, v in learner.arrays().items()}
            confirm_finalists(by_sim, learner, cfg, _walks(cfg, family, dset, "confirmation"),
                              finalists, out / "finalists.csv")
            learner.load_arrays(last)
        checkpoint()
    if not interrupted:        # the checkpoint holds the last policy; table.bin the chosen one
        if finalists.table is not None:
            learner.load_arrays(finalists.table.arrays)
        export_table(table_path, learner, generation=generation or int(time.time()))
    return TrainSummary(out, done, interrupted, time.perf_counter() - t0, done - start)
