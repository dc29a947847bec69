"""The gap between the model and a robot that is not the model: sim2d against sim3d on the same
inputs (`bipedq transfer`, docs/sim3d.md).

Every table is trained on sim2d. sim3d is an independent MuJoCo robot that was never fitted to
sim2d or to the tables, so walking the tables on it measures transfer instead of assuming it:

- constants(): the 16 paradigm actions held constant, on each simulator;
- zmp_trace(): the ZMP under the support foot over a gait cycle, per control cycle;
- transfer(): each sim2d table walked on sim3d by the real firmware (HIL, QEMU or native), with
  the Python evaluation on both simulators and the best constant gait of each beside it;
- robustness(): a family-trained table on held-out robots of the family, on each simulator;
- train_on_sim3d(): DAQ and CAQ trained on sim3d from scratch with the paper's schedule, the
  reference curve for what sim2d's speed buys.

The sim2d tables are the configs/*.toml experiments, trained into RUNS/<config name>/ when they
are not there yet (the same run `bipedq train --config configs/NAME.toml --out RUNS/NAME` makes).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from bipedq import paths
from bipedq.evaluate import EvalResult, evaluate_table, load_table
from bipedq import envs
from bipedq.robustness import constant_walks
from bipedq_core import chain
from bipedq_core import profile as P
from bipedq_core import task

SIMS = ("sim2d", "sim3d")
# (config name, label): the sim2d tables walked on sim3d. KTL's experiences are the CAQ runs
# before it in this list (configs/seesaw_ktl*.toml name them).
TABLES = [
    ("flat_daq", "DAQ flat"), ("flat_caq", "CAQ flat"), ("uphill_caq", "CAQ uphill"),
    ("downhill_caq", "CAQ downhill"), ("seesaw_ktl", "KTL seesaw"),
    ("flat_daq_family", "DAQ flat, family-trained"), ("flat_caq_family", "CAQ flat, family-trained"),
    ("uphill_caq_family", "CAQ uphill, family-trained"),
    ("downhill_caq_family", "CAQ downhill, family-trained"),
    ("seesaw_ktl_family", "KTL seesaw, family-trained"),
]
ROBUSTNESS_TABLES = ("flat_daq_family", "flat_caq_family")
ROBUSTNESS_FAMILY = "bioloid"
ROBUSTNESS_ROBOTS = 50


def _shown(path: Path) -> str:
    """A path as a command typed in the checkout names it: relative to its root when inside."""
    try:
        return str(Path(path).resolve().relative_to(paths.ROOT))
    except ValueError:
        return str(path)


# ---- the sim2d tables ---------------------------------------------------------------------

def run_config(name: str, runs: Path, **overrides):
    """configs/NAME.toml as a RunConfig, its KTL experiences looked for in `runs`."""
    from bipedq import datafiles
    from bipedq.training import RunConfig, load_config_file
    data = load_config_file(datafiles.config_file(name))
    if data.get("experiences"):
        data["experiences"] = [str(runs / Path(e).name) for e in data["experiences"]]
    data.pop("description", None)
    data.update(overrides)
    return RunConfig(**data)


def train_tables(runs: Path, names: list[str], echo=print) -> None:
    """Train every configs/NAME.toml whose RUNS/NAME/table.bin is missing (resuming a started
    one); re-export a table built from an older protocol schema or profile from its checkpoint."""
    from bipedq.errors import UserError
    from bipedq.training import reexport_table, train
    for name in names:
        out = runs / name
        if (out / "table.bin").exists():
            try:
                load_table(out)
            except UserError:      # hashes of another schema or profile: the policy still holds
                reexport_table(out)
                echo(f"re-exported {out / 'table.bin'} for this protocol schema and profile")
            continue
        t0 = time.perf_counter()
        train(run_config(name, runs), out, resume=(out / "checkpoint.npz").exists(), progress=True)
        echo(f"trained {name} on sim2d in {time.perf_counter() - t0:.0f} s -> {out}")


# ---- the same inputs on both simulators ---------------------------------------------------

def constants(terrain: str, sim: str, progress=None) -> list[EvalResult]:
    """The 16 paradigm actions, each held constant with zero bias, nominal robot, env seed 0:
    the walks bipedq.robustness judges tables beside (walked once per process)."""
    return list(constant_walks(terrain, sim=sim, progress=progress))


@dataclass
class ZmpTrace:
    """Per control cycle of the gait: phase, support foot (0 right, 1 left), ZMP (mm) under it."""
    phase: list[int] = field(default_factory=list)
    support_foot: list[int] = field(default_factory=list)
    x_mm: list[float] = field(default_factory=list)
    y_mm: list[float] = field(default_factory=list)
    fallen: bool = False


def zmp_trace(sim: str, action: int, cycles_of_gait: int = 2) -> ZmpTrace:
    """Phase 1 and `cycles_of_gait` gait cycles (phases 2..7) of the constant `action` on flat
    ground, the ZMP as the firmware computes it (chain.perceive) after every control cycle."""
    env = envs.make_env("flat", sim=sim)
    env.reset(seed=0)
    model = env.model
    trace = ZmpTrace()
    theta = chain.element_angles_cdeg(action, [0] * len(P.ELEMENTS_NAMES))
    phases = [1] + list(range(2, 8)) * cycles_of_gait
    from sim2d.model import control_cycle
    for phase in phases:
        goals = chain.goal_positions(P.GAIT_KEYFRAMES[phase - 1], theta)
        for _ in range(P.GAIT_PHASE_CYCLES[phase - 1]):
            p = chain.perceive(*control_cycle(model, goals))
            if p.fallen:
                trace.fallen = True
                return trace
            trace.phase.append(phase)
            trace.support_foot.append(p.support_foot)
            trace.x_mm.append(p.zmp_x_dmm / 10.0)
            trace.y_mm.append(p.zmp_y_dmm / 10.0)
    return trace


@dataclass
class TransferRow:
    name: str
    label: str
    terrain: str
    sim2d: EvalResult                 # the Python evaluation on the model it was trained on
    sim3d: EvalResult                 # the Python evaluation on sim3d
    hil: object | None                # bipedq.hil.WalkResult of the firmware on sim3d (or None)
    actions_agree: str = ""           # "k/n" HIL against the Python evaluation on sim3d
    hil_s: float = 0.0
    command: str = ""

    @property
    def hil_crossed(self) -> bool:
        """The HIL walk stops where the Python one crossed the board: then it crossed too."""
        h = self.hil
        return h is not None and self.sim3d.crossed and h.steps == self.sim3d.steps and not h.fallen


def transfer(runs: Path, names: list[str], firmware: str | None, progress=None) -> list[TransferRow]:
    """Each table on sim2d and sim3d in Python, and walked on sim3d by the firmware (HIL)."""
    from bipedq.hil import run_hil
    rows = []
    items = names if progress is None else progress(names)
    labels = dict(TABLES)
    for name in items:
        path = runs / name / "table.bin"
        table = load_table(path)
        terrain = run_config(name, runs).terrain
        steps = task.EPISODE_STEPS[terrain]
        on2 = evaluate_table(table, terrain, sim="sim2d")
        hil, agree, hil_s, on3 = None, "", 0.0, None
        shown = _shown(path.parent)
        command = f"bipedq hil --robot sim3d --firmware {firmware} --table {shown} --terrain {terrain} --steps {steps}"
        if firmware:
            t0 = time.perf_counter()
            cmp, _ = run_hil(firmware, path, terrain, steps, seed=0, sim="sim3d")
            hil_s = time.perf_counter() - t0
            hil, on3 = cmp.hil, cmp.python
            agree = f"{cmp.matching_actions}/{cmp.compared_phases}"
        else:
            on3 = evaluate_table(table, terrain, sim="sim3d")
            command = f"bipedq evaluate {shown} --sim sim3d"
        rows.append(TransferRow(name, labels.get(name, name), terrain, on2, on3, hil, agree, hil_s, command))
    return rows


def robustness(runs: Path, names=ROBUSTNESS_TABLES, family: str = ROBUSTNESS_FAMILY,
               count: int = ROBUSTNESS_ROBOTS, progress=None) -> dict:
    """{(table name, sim): bipedq.robustness.Robustness} on `count` held-out robots;
    progress(robots, label) wraps each list of robots walked (a progress bar)."""
    from bipedq import robustness as R
    out = {}
    for name in names:
        table = load_table(runs / name / "table.bin")
        terrain = run_config(name, runs).terrain
        for sim in SIMS:
            bar = None if progress is None else (lambda xs, label=f"{name} on {sim}": progress(xs, label))
            out[name, sim] = R.held_out(table, terrain, family, count, sim=sim, progress=bar)
    return out


def train_on_sim3d(runs: Path, episodes: int = task.PAPER_EPISODES, seed: int = 0,
                   echo=print) -> dict[str, Path]:
    """DAQ and CAQ on flat ground trained on sim3d from scratch, with the paper's settings
    (configs/flat_daq.toml and flat_caq.toml, sim = "sim3d"): {name: run directory}."""
    from bipedq.training import train
    out = {}
    for name in ("flat_daq", "flat_caq"):
        d = runs / "sim3d" / name
        out[name] = d
        if (d / "table.bin").exists():
            continue
        cfg = run_config(name, runs, sim="sim3d", episodes=episodes, seed=seed)
        t0 = time.perf_counter()
        train(cfg, d, resume=(d / "checkpoint.npz").exists(), progress=True)
        echo(f"trained {name} on sim3d in {time.perf_counter() - t0:.0f} s -> {d}")
    return out
