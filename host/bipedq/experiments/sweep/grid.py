"""A sweep file (configs/sweeps/*.toml) expanded into runs, each a `bipedq train` command.

    description = "..."
    [run]                      # bipedq train's options every run shares (a grid may override)
    episodes = 300
    eval_every = 25            # episodes between greedy evaluations (eval.csv)
    generation = 1             # table.bin's generation (default: the export time)

    [[grid]]                   # a cross product of its axes; any number of grids
    algo = ["caq", "daq"]
    terrain = ["flat"]
    seeds = [0, 1, 2]          # or seeds = 3 for 0, 1, 2
    robots = ["nominal", "bioloid"]    # configs/robots/NAME.toml; "nominal" (or "none"): the model
    sim = ["sim2d"]
    set = { decay_T = 300.0, alpha = [0.9, 0.1] }   # learner parameters, as train's --set:
                               # a number sets every run, an array is an axis

    [[grid]]
    algo = ["ktl"]
    terrain = ["seesaw"]
    episodes = 100
    experiences = ["flat_caq", "uphill_caq", "downhill_caq"]

A run is named BASE[-FAMILY][-SIM][-PARAMVALUE...]-seedK, BASE being the grid's `name` or
TERRAIN_ALGO; FAMILY when not nominal, SIM when not sim2d, one PARAMVALUE per array (axis) in the
grid's `set`. A KTL grid's `experiences` name the BASE of runs of this sweep; each KTL run
switches between the ones with its own seed, robot family and simulator, and starts once they
are trained. Every mistake is one UserError naming the key.
"""
from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from bipedq.errors import UserError
from bipedq.experiments.sweep.jobs import TrainRun, parse_train_args

# [run] keys -> (bipedq train option, type)
RUN_KEYS = {"episodes": ("--episodes", int), "eval_every": ("--eval-every", int),
            "max_steps": ("--max-steps", int), "reward_lambda": ("--reward-lambda", float),
            "selection_robots": ("--selection-robots", int), "finalists": ("--finalists", int),
            "generation": ("--generation", int)}
AXES = ("algo", "terrain", "seeds", "robots", "sim", "set")
GRID_KEYS = set(AXES) | {"name", "experiences"} | set(RUN_KEYS)
TOP_KEYS = {"description", "run", "grid"}
NOMINAL = ("nominal", "none")
SIMULATORS = ("sim2d", "sim3d")


@dataclass
class Sweep:
    path: Path
    description: str
    runs: list[TrainRun] = field(default_factory=list)

    def run(self, name: str) -> TrainRun:
        return next(r for r in self.runs if r.name == name)


def _type_name(t) -> str:
    return {int: "an integer", float: "a number", str: "a string"}[t]


def _is(value, t) -> bool:
    if isinstance(value, bool):
        return False
    return isinstance(value, (int, float)) if t is float else isinstance(value, t)


def _fmt(v) -> str:
    """A parameter value in a run name: 300.0 -> 300, 0.1 -> 0.1."""
    return f"{v:g}"


def simulators_of_train() -> tuple[str, ...]:
    """The simulators bipedq train accepts: its --sim choices, or sim2d alone without --sim."""
    from bipedq import cli
    parser = cli.build_parser()
    found = []
    for sim in SIMULATORS:
        try:
            import contextlib
            import io
            with contextlib.redirect_stderr(io.StringIO()):
                _, rest = parser.parse_known_args(["train", "--sim", sim, "--out", "x"])
        except SystemExit:
            continue
        if "--sim" not in rest:
            found.append(sim)
    return tuple(found) or ("sim2d",)


class _Reader:
    def __init__(self, path: Path):
        self.path = path

    def fail(self, where: str, message: str):
        raise UserError(f"sweep {self.path}: {where}: {message}")

    def scalar(self, where: str, value, t):
        if not _is(value, t):
            self.fail(where, f"expected {_type_name(t)}, got {type(value).__name__} {value!r}")
        return float(value) if t is float else value

    def axis(self, where: str, value, t) -> list:
        if not isinstance(value, list):
            self.fail(where, f"expected an array of {_type_name(t).split(' ', 1)[1]}s, "
                      f"got {type(value).__name__} {value!r}")
        if not value:
            self.fail(where, "is empty: give at least one value")
        for v in value:
            self.scalar(where, v, t)
        if len(set(map(str, value))) != len(value):
            self.fail(where, f"names a value twice: {value}")
        return list(value)


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file, and expand it into its runs (in dependency order). A bare
    name is the package's configs/sweeps/NAME.toml, a path is read from the current folder
    (bipedq.datafiles)."""
    from bipedq import datafiles
    from bipedq.training import ALGO_TERRAINS, HYPER_CLASSES
    path = datafiles.sweep_file(path)
    r = _Reader(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"sweep {path}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"sweep {path}: not valid TOML ({e})") from None
    for key in data:
        if key not in TOP_KEYS:
            r.fail(f"key {key!r}", f"unknown key (known: {', '.join(sorted(TOP_KEYS))})")
    description = data.get("description", "")
    if not isinstance(description, str):
        r.fail("description", "expected a string")
    run = data.get("run", {})
    if not isinstance(run, dict):
        r.fail("run", "expected a table [run]")
    for key, value in run.items():
        if key not in RUN_KEYS:
            r.fail(f"run.{key}", f"unknown key (known: {', '.join(sorted(RUN_KEYS))})")
        r.scalar(f"run.{key}", value, RUN_KEYS[key][1])
    grids = data.get("grid")
    if grids is None:
        r.fail("grid", "no [[grid]]: a sweep needs at least one")
    if not isinstance(grids, list) or not all(isinstance(g, dict) for g in grids):
        r.fail("grid", "expected [[grid]] tables")
    if not grids:
        r.fail("grid", "is empty: give at least one [[grid]]")
    sims = simulators_of_train()

    planned: list[dict] = []          # one per run: name, base, seed, robots, sim, options, episodes, refs
    names: dict[str, str] = {}
    for gi, g in enumerate(grids, start=1):
        label = f"grid {gi}" + (f" ({g['name']!r})" if isinstance(g.get("name"), str) else "")
        for key in g:
            if key not in GRID_KEYS:
                r.fail(f"{label}.{key}", f"unknown key (known: {', '.join(sorted(GRID_KEYS))})")
        for key in ("algo", "terrain", "seeds"):
            if key not in g:
                r.fail(f"{label}.{key}", "missing: every grid names its " + key)
        algos = r.axis(f"{label}.algo", g["algo"], str)
        for a in algos:
            if a not in ALGO_TERRAINS:
                r.fail(f"{label}.algo", f"unknown algorithm {a!r}: choose daq, caq or ktl")
        terrains = r.axis(f"{label}.terrain", g["terrain"], str)
        for a in algos:
            for t in terrains:
                if t not in ALGO_TERRAINS[a]:
                    r.fail(f"{label}.terrain", f"{a} does not train on {t!r} (it trains on "
                           f"{', '.join(ALGO_TERRAINS[a])}): put it in a grid of its own")
        seeds = g["seeds"]
        if _is(seeds, int):
            if seeds < 1:
                r.fail(f"{label}.seeds", f"is {seeds}: give a count of at least 1, or an array of seeds")
            seeds = list(range(seeds))
        else:
            seeds = r.axis(f"{label}.seeds", seeds, int)
        robots = r.axis(f"{label}.robots", g.get("robots", ["nominal"]), str)
        for fam in robots:
            if fam not in NOMINAL:
                from bipedq import envs
                try:
                    envs.load_robot_family(fam)
                except UserError as e:
                    r.fail(f"{label}.robots", str(e))
        sim_axis = r.axis(f"{label}.sim", g.get("sim", ["sim2d"]), str)
        for s in sim_axis:
            if s not in SIMULATORS:
                r.fail(f"{label}.sim", f"unknown simulator {s!r}: choose {' or '.join(SIMULATORS)}")
            if s not in sims:
                r.fail(f"{label}.sim", f"{s} is not available yet (bipedq train has no --sim {s}): "
                       "use sim2d")
        sets = g.get("set", {})
        if not isinstance(sets, dict):
            r.fail(f"{label}.set", "expected a table of learner parameters, e.g. set = { decay_T = [300.0] }")
        params: dict[str, list[float]] = {}       # an array is an axis (in the run names)
        fixed: dict[str, float] = {}              # a number is one setting of every run
        for pname, values in sets.items():
            where = f"{label}.set.{pname}"
            if not isinstance(values, list):
                fixed[pname] = r.scalar(where, values, float)
            values = r.axis(where, values if isinstance(values, list) else [values], float)
            for a in algos:
                known = {f.name for f in dataclasses.fields(HYPER_CLASSES[a])}
                if pname not in known:
                    r.fail(where, f"unknown {a} parameter (known: {', '.join(sorted(known))})")
            if pname not in fixed:
                params[pname] = [float(v) for v in values]
        settings = dict(run)
        for key in RUN_KEYS:
            if key in g:
                settings[key] = r.scalar(f"{label}.{key}", g[key], RUN_KEYS[key][1])
        if "episodes" not in settings:
            r.fail(f"{label}.episodes", "missing: give episodes in [run] or in the grid")
        name = g.get("name")
        if name is not None:
            r.scalar(f"{label}.name", name, str)
            if len(algos) > 1 or len(terrains) > 1:
                r.fail(f"{label}.name", "a named grid has one algorithm and one terrain")
            if not name or any(c in name for c in "/\\ ") or name.startswith("."):
                r.fail(f"{label}.name", f"{name!r} is not a folder name")
        refs = g.get("experiences")
        if "ktl" in algos:
            if refs is None:
                r.fail(f"{label}.experiences", "missing: a ktl grid needs the experience runs it switches "
                       'between, e.g. experiences = ["flat_caq", "uphill_caq", "downhill_caq"]')
            refs = r.axis(f"{label}.experiences", refs, str)
        elif refs is not None:
            r.fail(f"{label}.experiences", "only a ktl grid has experiences")

        for a in algos:
            for t in terrains:
                for fam in robots:
                    for s in sim_axis:
                        for combo in _product(params):
                            for seed in seeds:
                                base = name or f"{t}_{a}"
                                parts = [base] + ([Path(fam).stem if fam not in NOMINAL else ""]) + \
                                        [s if s != "sim2d" else ""] + \
                                        [f"{k}{_fmt(v)}" for k, v in sorted(combo.items())] + [f"seed{seed}"]
                                run_name = "-".join(p for p in parts if p)
                                if run_name in names:
                                    r.fail(label, f"makes run {run_name!r}, which {names[run_name]} makes too: "
                                           "give one of them a name")
                                names[run_name] = label
                                opts = ["--algo", a, "--terrain", t, "--episodes", str(settings["episodes"]),
                                        "--seed", str(seed)]
                                for key, value in settings.items():
                                    if key != "episodes":
                                        opts += [RUN_KEYS[key][0], str(value)]
                                if fam not in NOMINAL:
                                    opts += ["--robots", fam]
                                if s != "sim2d":
                                    opts += ["--sim", s]
                                for k, v in {**fixed, **combo}.items():
                                    opts += ["--set", f"{k}={v!r}"]
                                planned.append({"name": run_name, "base": base, "algo": a, "seed": seed,
                                                "robots": fam if fam not in NOMINAL else None, "sim": s,
                                                "options": opts, "episodes": settings["episodes"],
                                                "refs": refs if a == "ktl" else None, "label": label})

    # KTL's experiences: the run of that BASE with the KTL run's seed, robots and simulator.
    runs: list[TrainRun] = []
    for p in sorted(planned, key=lambda p: p["algo"] == "ktl"):     # experiences first
        deps: list[str] = []
        for ref in p["refs"] or ():
            match = [q for q in planned if q["base"] == ref and q["seed"] == p["seed"]
                     and q["robots"] == p["robots"] and q["sim"] == p["sim"]]
            where = f"{p['label']}.experiences"
            if not match:
                known = sorted({q["base"] for q in planned if q["algo"] != "ktl"})
                r.fail(where, f"no run {ref!r} with seed {p['seed']}, robots {p['robots'] or 'nominal'}, "
                       f"{p['sim']} in this sweep (runs are named {', '.join(known) or 'nothing'})")
            if len(match) > 1:
                r.fail(where, f"{ref!r} matches {len(match)} runs ({', '.join(q['name'] for q in match)}): "
                       "an experience grid has one run per seed, robot family and simulator")
            if match[0]["algo"] == "ktl":
                r.fail(where, f"{ref!r} is a ktl run: an experience is a daq or caq table")
            deps.append(match[0]["name"])
        options = list(p["options"])
        for d in deps:
            options += ["--experience", d]
        run_ = TrainRun(p["name"], tuple(options), int(p["episodes"]), tuple(deps))
        try:    # bipedq train's own checks, on its own parser and RunConfig
            build_config(run_).validate()
        except UserError as e:
            r.fail(f"{p['label']} run {run_.name}", str(e))
        runs.append(run_)
    return Sweep(path, description, runs)


def _product(params: dict[str, list[float]]):
    combos = [{}]
    for k, values in params.items():
        combos = [{**c, k: v} for c in combos for v in values]
    return combos


def build_config(run: TrainRun):
    """The RunConfig bipedq train makes of this run's options."""
    from bipedq.commands import train as train_command
    args = parse_train_args(run.argv())
    if args.generation is not None and not 0 < args.generation < 2 ** 32:
        raise UserError(f"generation must be in 1..{2 ** 32 - 1}, not {args.generation}")
    return train_command.build_config(args)


def run_state(out: Path, run: TrainRun) -> tuple[bool, int, str | None]:
    """(complete, episodes done, problem) of a run in the sweep's --out: complete when its
    checkpoint has all its episodes and table.bin is there; a problem when the folder holds a
    run trained with other settings, or is a file (it is neither skipped nor touched)."""
    from bipedq.training import RunConfig, read_checkpoint
    folder = Path(out) / run.name
    if folder.exists() and not folder.is_dir():
        return False, 0, f"{folder} is a file, not a run folder: move it away or sweep into another --out"
    ckpt = folder / "checkpoint.npz"
    if not ckpt.exists():
        return False, 0, None
    try:
        meta = read_checkpoint(ckpt)[0]
    except UserError as e:
        return False, 0, str(e)
    cfg = build_config(run)
    saved = RunConfig(**meta["config"]).result_fields()
    diff = [k for k, v in cfg.result_fields().items() if saved.get(k) != v]
    if diff:
        return False, 0, (f"{folder} holds a run trained with different {', '.join(diff)}: "
                          "remove it or sweep into another --out")
    done = int(meta["episodes_done"])
    return done >= cfg.episodes and (folder / "table.bin").exists(), min(done, cfg.episodes), None


def jobs(sweep: Sweep, out: str | Path) -> list:
    """The sweep's runs as executor jobs over --out: complete ones marked so (skipped), begun
    ones resumed from their checkpoints, each KTL run after its experiences."""
    from bipedq.experiments.sweep.executor import Job
    from bipedq.experiments.sweep.jobs import train_job
    result = []
    for run in sweep.runs:
        complete, done, problem = run_state(Path(out), run)
        result.append(Job(run.name, train_job, run, deps=run.deps,
                          reads=tuple(f"{d}/table.bin" for d in run.deps), writes=run.name,
                          work=run.episodes, work_done=done, complete=complete, problem=problem))
    return result


def write_commands(sweep: Sweep, out: str | Path) -> Path:
    """OUT/commands.sh: each run's bipedq train command, in dependency order, to repeat one by hand."""
    path = Path(out) / "commands.sh"
    lines = ["#!/bin/sh", f"# The runs of {sweep.path} as bipedq train commands (bipedq sweep writes this).",
             "# Each makes exactly that run's folder; run them from this folder.", 'cd "$(dirname "$0")"']
    lines += [r.command() for r in sweep.runs]
    path.write_text("\n".join(lines) + "\n")
    return path
