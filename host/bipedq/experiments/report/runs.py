"""The report's runs: plan the training jobs and the held-out evaluations, run them on the sweep
executor (bipedq.experiments.sweep.executor: local processes, or Ray with `bipedq report --ray`; each job as
soon as what it needs is done), and load everything the report is drawn from into a RunData (the
only part of the report that trains or walks the simulator).

Runs live under runs/report-{full,quick}[-FAMILY]/<experiment>/seed<k>/; a finished run found
there is reused, an unfinished one resumed, so a report can be re-drawn without retraining. A
table's held-out evaluation is kept beside it (robustness-FAMILY.json) and redone only when the
table, the family file or the evaluation's settings change. The constant gaits it is judged
beside do not depend on the table: they are walked once per terrain, for every table of it
(baselines-FAMILY/TERRAIN.json).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bipedq.training import RunConfig, read_checkpoint, read_eval_log, read_log, train
from bipedq_core import task

PAPER_EPISODES = task.PAPER_EPISODES
KTL_EPISODES = 100
# The held-out evaluation: ROBUSTNESS_ROBOTS robots of the family (ROBUSTNESS_FAMILY unless the
# runs were trained over another), drawn from its held-out stream with ROBUSTNESS_SEED.
ROBUSTNESS_ROBOTS = 50
ROBUSTNESS_FAMILY = "bioloid"
ROBUSTNESS_SEED = 0
ROBUSTNESS_VERSION = 4      # bump when what robustness-FAMILY.json holds changes (4: the seesaw's
                            # family constant chosen by crossings, one_at_a_time's crossings kept)


@dataclass(frozen=True)
class Schedule:
    name: str
    flat_episodes: int
    slope_episodes: int
    seesaw_episodes: int
    seeds: int
    robots: str | None = None     # a robot family the CAQ/DAQ runs train over (None: nominal)

    @property
    def decay_T(self) -> float:
        """Exploration decay scaled with the schedule (300 at the paper's 2500 episodes)."""
        return task.decay_T_for(self.flat_episodes)

    @property
    def judged_on(self) -> str:
        """The family whose held-out robots judge the tables."""
        return self.robots or ROBUSTNESS_FAMILY

    def runs_name(self) -> str:
        """runs/<this>: report-quick, report-full, report-quick-bioloid, ..."""
        return f"report-{self.name}" + (f"-{Path(self.robots).stem}" if self.robots else "")


FULL = Schedule("full", PAPER_EPISODES, PAPER_EPISODES, KTL_EPISODES, seeds=3)
QUICK = Schedule("quick", 300, 300, 50, seeds=2)

CAQ_EXPERIMENTS = {"flat_caq": ("caq", "flat"), "flat_daq": ("daq", "flat"),
                   "uphill_caq": ("caq", "uphill"), "downhill_caq": ("caq", "downhill")}
EXPERIENCES = ("flat_caq", "uphill_caq", "downhill_caq")   # KTL's experience order
SEESAW_RUNS = ("seesaw_ktl", "seesaw_only_flat", "seesaw_only_uphill", "seesaw_only_downhill")
# The runs whose table the report judges on held-out robots, and their terrain.
TABLE_RUNS = {**{n: t for n, (_, t) in CAQ_EXPERIMENTS.items()}, "seesaw_ktl": "seesaw"}


def run_dir(runs: Path, name: str, seed: int) -> Path:
    return runs / name / f"seed{seed}"


def untrained(schedule: Schedule, runs: Path) -> tuple[list[str], int]:
    """(the runs the report is drawn from that have no table.bin in `runs` yet, as
    NAME/seedK; how many runs it is drawn from): what `--no-train` cannot do without."""
    names = [run_dir(Path(), n, s).as_posix() for s in range(schedule.seeds)
             for n in list(CAQ_EXPERIMENTS) + list(SEESAW_RUNS)]
    return [n for n in names if not (Path(runs) / n / "table.bin").is_file()], len(names)


def plan(schedule: Schedule, runs: Path) -> tuple[list, list]:
    """(stage-1 jobs: the CAQ/DAQ runs; stage-2 jobs: KTL and each experience alone on the
    seesaw), each (RunConfig as a dict, out dir). With schedule.robots every run trains over
    that family with priors.family_settings (alpha 0.1, the family's constant gait as the
    prior); else on the nominal robot with the paper's settings."""
    first, second = [], []
    settings = {}
    if schedule.robots:
        from bipedq.training import priors
        settings = {(algo, terrain): priors.family_settings(algo, terrain, schedule.robots)
                    for algo, terrain in list(CAQ_EXPERIMENTS.values()) + [("ktl", "seesaw")]}
    for seed in range(schedule.seeds):
        for name, (algo, terrain) in CAQ_EXPERIMENTS.items():
            episodes = schedule.flat_episodes if terrain == "flat" else schedule.slope_episodes
            hyper = {"decay_T": schedule.decay_T, **settings.get((algo, terrain), {})}
            cfg = RunConfig(algo, terrain, episodes, seed, hyper=hyper, robots=schedule.robots)
            first.append((dataclasses.asdict(cfg), str(run_dir(runs, name, seed))))
        exp_dirs = [str(run_dir(runs, e, seed)) for e in EXPERIENCES]
        for name, dirs in [("seesaw_ktl", exp_dirs)] + [
                (f"seesaw_only_{e.split('_')[0]}", [d]) for e, d in zip(EXPERIENCES, exp_dirs)]:
            cfg = RunConfig("ktl", "seesaw", schedule.seesaw_episodes, seed, experiences=dirs,
                            hyper=dict(settings.get(("ktl", "seesaw"), {})), robots=schedule.robots)
            second.append((dataclasses.asdict(cfg), str(run_dir(runs, name, seed))))
    return first, second


def robustness_plan(schedule: Schedule, runs: Path) -> list[tuple]:
    """One held-out evaluation job per table: (run dir, terrain, family, count, seed, its
    terrain's baselines file)."""
    return [(str(run_dir(runs, name, seed)), terrain, schedule.judged_on, ROBUSTNESS_ROBOTS, ROBUSTNESS_SEED,
             str(baselines_file(runs, schedule.judged_on, terrain)))
            for seed in range(schedule.seeds) for name, terrain in TABLE_RUNS.items()]


def baselines_plan(schedule: Schedule, runs: Path) -> list[tuple]:
    """One baselines job per terrain the tables are judged on: (file, terrain, family, count, seed)."""
    return [(str(baselines_file(runs, schedule.judged_on, terrain)), terrain, schedule.judged_on,
             ROBUSTNESS_ROBOTS, ROBUSTNESS_SEED) for terrain in dict.fromkeys(TABLE_RUNS.values())]


def _episodes_done(out: Path) -> int:
    ckpt = Path(out) / "checkpoint.npz"
    return int(read_checkpoint(ckpt)[0]["episodes_done"]) if ckpt.exists() else 0


def _job(args: tuple[dict, str], progress=None) -> tuple[str, float]:
    """One training run in a worker: reuse, resume or start it. Returns (dir, wall s)."""
    cfg_dict, out = args
    cfg = RunConfig(**cfg_dict)
    out_path = Path(out)
    t0 = time.perf_counter()
    if _episodes_done(out_path) >= cfg.episodes and (out_path / "table.bin").exists():
        return out, 0.0
    resume = (out_path / "checkpoint.npz").exists()
    if progress is None:
        s = train(cfg, out_path, resume=resume, progress=False)
    else:
        from bipedq.experiments.sweep.jobs import watch_run
        from bipedq.experiments.sweep.executor import Interrupted
        with watch_run(out_path, progress):
            s = train(cfg, out_path, resume=resume, progress=False)
        if s.interrupted:
            raise Interrupted(f"checkpoint saved at episode {s.episodes_done}")
    if cfg.algo != "ktl" and not s.interrupted:
        last_policy_steps(out_path)         # the report's frozen last policy, walked here in the pool
    return out, time.perf_counter() - t0


# ---- held-out robots ----------------------------------------------------------------------------

def robustness_file(out: Path, family: str) -> Path:
    return Path(out) / f"robustness-{Path(family).stem}.json"


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _robustness_key(out: Path, terrain: str, family: str, count: int, seed: int) -> dict:
    return {"version": ROBUSTNESS_VERSION, "table_sha256": _sha256(Path(out) / "table.bin"),
            **_baselines_key(terrain, family, count, seed)}


def _walk_dict(r) -> dict:
    return {"steps": int(r.steps), "distance_m": float(r.distance_m), "fallen": bool(r.fallen),
            "crossed": bool(r.crossed)}


def _walks_dict(w) -> dict:
    return {"name": w.name, "max_steps": w.max_steps, "steps": list(map(int, w.steps)),
            "distance_m": list(map(float, w.distance_m)), "crossed": list(map(bool, w.crossed))}


def baselines_file(runs: Path, family: str, terrain: str) -> Path:
    return Path(runs) / f"baselines-{Path(family).stem}" / f"{terrain}.json"


def _baselines_key(terrain: str, family: str, count: int, seed: int) -> dict:
    from bipedq import envs
    fam = envs.load_robot_family(family)
    return {"version": ROBUSTNESS_VERSION, "family": fam.name, "family_sha256": _sha256(fam.source),
            "terrain": terrain, "count": count, "seed": seed}


def _baselines_job(args: tuple, progress=None) -> tuple[str, float]:
    """The constant gaits every table on a terrain is judged beside, walked once for all the
    terrain's tables into runs/baselines-FAMILY/TERRAIN.json (_baselines_data). Returns (file,
    wall s; 0 if the file was current)."""
    t0 = time.perf_counter()
    _, walked = _baselines_data(*args)
    return str(args[0]), (time.perf_counter() - t0) if walked else 0.0


def _baselines_data(path, terrain: str, family: str, count: int, seed: int) -> tuple[dict, bool]:
    """(the baselines file's contents, whether they were walked now): bipedq.robustness.baselines
    and the nominal robot's best constant on the nominal robot, read from `path` where it is
    current, else walked and written there."""
    from bipedq import robustness
    from bipedq.evaluate import constant_policy, walk
    from bipedq import envs
    path = Path(path)
    key = _baselines_key(terrain, family, count, seed)
    kept = _read_keyed(path, key)
    if kept is not None:
        return kept, False
    b = robustness.baselines(terrain, family, count, seed)
    nominal = walk(constant_policy(b.constant_action), envs.make_env(terrain), terrain, 0)
    data = {"key": key, "constant_action": b.constant_action, "family_action": b.family_action,
            "nominal": _walk_dict(nominal), "held_out": _walks_dict(b.held_out),
            "family_held_out": _walks_dict(b.family_held_out), "extremes": b.extremes}
    _write_json(path, data)
    return data, True


def _read_keyed(path: Path, key: dict) -> dict | None:
    """A report file's contents if it exists and was written for `key`, else None."""
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    return data if data.get("key") == key else None


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)


def _load_baselines(path: Path, terrain: str, family: str, count: int, seed: int):
    """(bipedq.robustness.Baselines, the constant's nominal walk as a dict) from a
    _baselines_job file, walking it first where it is missing or out of date."""
    from bipedq import robustness
    d, _ = _baselines_data(path, terrain, family, count, seed)
    crossing = task.crossing_task(terrain)
    walks = {k: robustness.Walks(**d[k], crossing=crossing) for k in ("held_out", "family_held_out")}
    b = robustness.Baselines(terrain, d["key"]["family"], count, seed, walks["held_out"].max_steps,
                             d["constant_action"], d["family_action"], walks["held_out"],
                             walks["family_held_out"], [tuple(e) for e in d["extremes"]])
    return b, d["nominal"]


def _robustness_job(args: tuple, progress=None) -> tuple[str, float]:
    """One table on the held-out robots and one parameter at a time, beside the constant gait
    (bipedq.robustness; the constant gaits' walks from the terrain's baselines file), kept in
    DIR/robustness-FAMILY.json. Returns (file, wall s; 0 if the file was current)."""
    from bipedq import robustness
    from bipedq.evaluate import evaluate_table, load_table
    out, terrain, family, count, seed, baselines_path = args
    path = robustness_file(out, family)
    key = _robustness_key(out, terrain, family, count, seed)
    if _read_keyed(path, key) is not None:
        return str(path), 0.0
    t0 = time.perf_counter()
    table = load_table(out)
    given, base_nominal = _load_baselines(Path(baselines_path), terrain, family, count, seed)
    held = robustness.held_out(table, terrain, family, count, seed, given=given)
    action, sweep = robustness.one_at_a_time(table, terrain, family, given=given)
    data = {"key": key, "constant_action": int(action), "family_action": int(held.family_action),
            "nominal": {"table": _walk_dict(evaluate_table(table, terrain, seed=0)),
                        "baseline": base_nominal},
            "held_out": {"table": _walks_dict(held.table), "baseline": _walks_dict(held.baseline),
                         "family_baseline": _walks_dict(held.family_baseline)},
            "one_at_a_time": [dataclasses.asdict(r) for r in sweep]}
    _write_json(path, data)
    return str(path), time.perf_counter() - t0


@dataclass
class NominalWalk:
    steps: int
    distance_m: float
    fallen: bool
    crossed: bool


@dataclass
class TableRobustness:
    """One table judged beside the constant gait: on the nominal robot, on the held-out robots
    (bipedq.robustness.Robustness) and one parameter at a time (bipedq.robustness.OneAtATime)."""
    nominal_table: NominalWalk
    nominal_baseline: NominalWalk
    held: "object"              # bipedq.robustness.Robustness
    sweep: list                 # [bipedq.robustness.OneAtATime]

    @property
    def constant_action(self) -> int:
        return self.held.constant_action


def load_robustness(path: Path) -> TableRobustness:
    from bipedq import robustness
    d = json.loads(Path(path).read_text())
    key = d["key"]
    crossing = task.crossing_task(key["terrain"])
    walks = {k: robustness.Walks(**v, crossing=crossing) for k, v in d["held_out"].items()}
    held = robustness.Robustness(key["terrain"], key["family"], key["seed"], d["constant_action"],
                                 walks["table"], walks["baseline"], d["family_action"],
                                 walks["family_baseline"])
    sweep = [robustness.OneAtATime(**{**r, "value": tuple(r["value"]) if isinstance(r["value"], list)
                                      else r["value"]}) for r in d["one_at_a_time"]]
    return TableRobustness(NominalWalk(**d["nominal"]["table"]), NominalWalk(**d["nominal"]["baseline"]),
                           held, sweep)


# ---- running ------------------------------------------------------------------------------------

def jobs_of(schedule: Schedule, runs: Path, train_runs: bool = True) -> list:
    """The report's work as executor jobs, in paths relative to `runs` (the jobs' working
    directory, on this machine or a Ray worker): the training runs (a KTL run after its seed's
    experiences; finished ones skipped, begun ones resumed) and each table's held-out
    evaluation (after its run)."""
    from bipedq.experiments.sweep.executor import Job
    runs = Path(runs)
    rel = lambda p: Path(os.path.relpath(p, runs)).as_posix()    # noqa: E731
    out = []
    if train_runs:
        first, second = plan(schedule, runs)
        for cfg, run in first + second:
            cfg = {**cfg, "experiences": [rel(d) for d in cfg["experiences"]]}
            done = _episodes_done(runs / rel(run))
            complete = done >= cfg["episodes"] and (runs / rel(run) / "table.bin").exists()
            out.append(Job(rel(run), _job, (cfg, rel(run)), deps=tuple(cfg["experiences"]),
                           reads=tuple(f"{d}/table.bin" for d in cfg["experiences"]), writes=rel(run),
                           work=cfg["episodes"], work_done=min(done, cfg["episodes"]), complete=complete))
    for args in baselines_plan(schedule, runs):
        file = rel(args[0])
        out.append(Job("baselines:" + args[1], _baselines_job, (file, *args[1:]),
                       writes=Path(file).parent.as_posix()))
    for args in robustness_plan(schedule, runs):
        run, file = rel(args[0]), rel(args[-1])
        deps = ((run,) if train_runs else ()) + ("baselines:" + args[1],)
        out.append(Job("robustness:" + run, _robustness_job, (run, *args[1:-1], file),
                       deps=deps, reads=(file,), writes=run))
    return out


def run_all(schedule: Schedule, runs: Path, jobs: int, echo=print, train_runs: bool = True,
            runner=None, view=None) -> float:
    """Train everything the report needs and judge every table on held-out robots, on `runner`
    (default: `jobs` local processes; bipedq.experiments.sweep.executor.RayRunner for a Ray cluster): a KTL
    run starts once its seed's experiences are trained, a table's held-out evaluation once its
    run is. train_runs=False: only the held-out evaluations (of runs that are there). Returns
    the wall time in seconds; a UserError if any job failed."""
    from bipedq.errors import UserError
    from bipedq.experiments.sweep import executor
    from bipedq.experiments.sweep.view import PlainView
    t0 = time.perf_counter()
    runs = Path(runs)
    runs.mkdir(parents=True, exist_ok=True)
    if view is None:
        class _Echo(PlainView):
            def _print(self, line: str) -> None:
                echo(line)
                self._last = time.monotonic()
        view = _Echo(every_s=60.0)
    outcome = executor.run(jobs_of(schedule, runs, train_runs), runs,
                           runner or executor.LocalRunner(jobs), view=view, title="report")
    if outcome.interrupted:
        raise KeyboardInterrupt
    if outcome.failed:
        raise UserError(f"{len(outcome.failed)} report job(s) failed: "
                        + "; ".join(f"{k}: {v}" for k, v in outcome.failed.items()))
    return time.perf_counter() - t0


# ---- what the report is drawn from ---------------------------------------------------------------

LAST_POLICY_EPISODES = 10


@dataclass
class RunData:
    """Everything the report's numbers come from, read or walked from the runs."""
    schedule: Schedule
    logs: dict[str, list[dict]]                  # run name -> per seed read_log() columns
    eval_logs: dict[str, list[dict]]             # CAQ/DAQ run name -> per seed read_eval_log()
    train_seconds: dict[str, list[float]]        # CAQ/DAQ runs and seesaw_ktl, per seed
    greedy: dict[str, list]                      # run name -> per seed greedy EvalResult of table.bin
    last_policy: dict[str, list[tuple[float, float]]]   # CAQ/DAQ run -> per seed (greedy, exploring)
    switches: list[list[tuple[int, ...]]]        # per seed: the fixed switches that cross
    robustness: dict[str, list[TableRobustness]] = field(default_factory=dict)   # TABLE_RUNS, per seed

    @property
    def seeds(self) -> int:
        return self.schedule.seeds


def _train_seconds(runs: Path, seeds: int) -> dict[str, list[float]]:
    """Wall time each run spent training (from its checkpoint), per experiment."""
    names = list(CAQ_EXPERIMENTS) + ["seesaw_ktl"]
    return {n: [float(read_checkpoint(run_dir(runs, n, s) / "checkpoint.npz")[0].get("train_s", 0.0))
                for s in range(seeds)] for n in names}


def _greedy_eval(runs: Path, name: str, seeds: int, terrain: str) -> list:
    from bipedq.evaluate import evaluate_table, load_table
    return [evaluate_table(load_table(run_dir(runs, name, s)), terrain, seed=0) for s in range(seeds)]


def last_policy_steps(out: Path) -> tuple[float, float]:
    """Mean steps of a run's last learner (its checkpoint, not table.bin), frozen, over
    LAST_POLICY_EPISODES fresh episodes: (greedy as the firmware runs it, exploring as in
    training at the run's last epsilon with CAQ's sampled bias). Separates what the policy
    knows from what its exploration costs. Walked once per checkpoint (the training job walks
    it, in the pool), kept in DIR/last_policy.json."""
    from bipedq import envs
    from bipedq.training import episode_loop
    from bipedq import training
    out = Path(out)
    ckpt = out / "checkpoint.npz"
    key = {"checkpoint_sha256": _sha256(ckpt), "episodes": LAST_POLICY_EPISODES}
    kept = _read_keyed(out / "last_policy.json", key)
    if kept is not None:
        return kept["greedy_steps"], kept["exploring_steps"]
    meta, arrays = training.read_checkpoint(ckpt)
    cfg = training.RunConfig(**meta["config"])
    learner = training.make_learner(cfg)
    learner.load_arrays(arrays)
    env, after = envs.make_env(cfg.terrain, cfg.reward_lambda), int(meta["episodes_done"])
    episodes = range(after, after + LAST_POLICY_EPISODES)
    greedy = [episode_loop.evaluate_greedy(env, learner, e, cfg.seed, cfg.steps_per_episode).steps for e in episodes]
    trained = [episode_loop.run_episode(env, learner, e, cfg.seed, cfg.steps_per_episode, learn=False).steps
               for e in episodes]
    steps = float(np.mean(greedy)), float(np.mean(trained))
    _write_json(out / "last_policy.json", {"key": key, "greedy_steps": steps[0], "exploring_steps": steps[1]})
    return steps


def fixed_switches(runs: Path, seed: int) -> list[tuple[int, ...]]:
    """Every fixed stage -> experience assignment (3^3 of them) over one seed's flat, uphill and
    downhill CAQ tables, each walked on the seesaw as the firmware would: those that cross the
    board. What a KTL table over these experiences can do, whatever KTL learns."""
    import itertools

    from bipedq.evaluate import walk
    from bipedq.learners import common
    from bipedq import envs
    from bipedq.learners.ktl import fixed_switch, load_experience
    exps = [load_experience(run_dir(runs, f"{e}_caq", seed)) for e in ("flat", "uphill", "downhill")]
    env = envs.make_env("seesaw")
    return [assign for assign in itertools.product(range(len(exps)), repeat=common.STAGES)
            if walk(fixed_switch(exps, assign), env, "seesaw", 0).crossed]


def load(schedule: Schedule, runs: Path) -> RunData:
    """Read the runs' logs and walk their tables (greedy, frozen, fixed switches); the held-out
    evaluations come from robustness-FAMILY.json (computed here, in this process, for a table
    whose file is missing or out of date: run_all does it in the pool)."""
    seeds = schedule.seeds
    logs = {n: [read_log(run_dir(runs, n, s) / "log.csv") for s in range(seeds)]
            for n in list(CAQ_EXPERIMENTS) + list(SEESAW_RUNS)}
    eval_logs = {n: [read_eval_log(run_dir(runs, n, s) / "eval.csv") for s in range(seeds)]
                 for n in CAQ_EXPERIMENTS}
    greedy = {n: _greedy_eval(runs, n, seeds, t) for n, (_, t) in CAQ_EXPERIMENTS.items()}
    for n in SEESAW_RUNS:
        greedy[n] = _greedy_eval(runs, n, seeds, "seesaw")
    last = {n: [last_policy_steps(run_dir(runs, n, s)) for s in range(seeds)] for n in CAQ_EXPERIMENTS}
    rob: dict[str, list[TableRobustness]] = {n: [] for n in TABLE_RUNS}
    for args in robustness_plan(schedule, runs):
        path, _ = _robustness_job(args)
        rob[Path(args[0]).parent.name].append(load_robustness(Path(path)))
    return RunData(schedule, logs, eval_logs, _train_seconds(runs, seeds), greedy, last,
                   [fixed_switches(runs, s) for s in range(seeds)], rob)
