"""A run's settings: RunConfig (everything a run's result depends on, checked before the first
episode), the configs/*.toml experiment files it is read from, and the learner it makes."""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Callable

from bipedq.errors import UserError
from bipedq import envs
from bipedq.learners.caq import CAQ, CAQConfig
from bipedq.learners.daq import DAQ, DAQConfig
from bipedq.learners.ktl import KTL, KTLConfig, load_experience
from bipedq.training import checks
from bipedq_core import task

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
                                          # the held-out judgement (docs/experiments/prior-margin.md;
                                          # 20 can all be walked by the prior itself)
    finalists: int = 5                    # with robots: the best greedy evaluations kept, the
                                          # untrained policy (the prior) among them, and walked
                                          # again on as many fresh confirmation robots at the
                                          # end; the best there becomes table.bin (finalists.csv)
    eval_every: int = 25                  # episodes between greedy evaluations (eval.csv)
    sim: str = "sim2d"                    # the simulator trained on: sim2d or sim3d, or both,
                                          # "sim2d,sim3d": one learner, each episode on one of
                                          # them (episode_sim), each with a robot of the family;
                                          # the greedy evaluations walk every robot on each
                                          # (a config file may give ["sim2d", "sim3d"])
    sim3d_share: float | None = None      # with sim = "sim2d,sim3d": the share of the episodes
                                          # walked on sim3d, in [0, 1] (None: half)
    disturbances: str | None = None       # a disturbance set (configs/disturbances/NAME.toml or
                                          # a path): each training episode walks a draw of it,
                                          # each greedy evaluation its selection stream
                                          # (finalists: its confirmation stream)
    init: str | None = None               # a trained run (DIR: its checkpoint.npz, else its
                                          # table.bin) the learner starts from (fine-tuning)
    episode_offset: int = 0               # exploration (and the random streams) continue from
                                          # this many episodes: with init, the init run's
    checkpoint_every: int = 50            # episodes between checkpoints (not part of the result)

    def validate(self, where: Callable[[str], str] | None = None) -> "RunConfig":
        """Check every field before anything runs: its declared type, its range (training.checks),
        and how the fields go together. `where(name)` says where a value came from, for the
        message ("config F.toml", "--seed", "--set alpha=-3"); a learner field's name is
        "hyper.NAME"."""
        where = where or (lambda name: "the run's settings")
        checks.check_fields({f.name: getattr(self, f.name) for f in dataclasses.fields(self)},
                            RunConfig, checks.RUN_RANGES, where)
        if self.algo not in ALGO_TERRAINS:
            raise UserError(f"{where('algo')}: unknown algorithm {self.algo!r}: choose daq, caq or ktl")
        if self.terrain not in ALGO_TERRAINS[self.algo]:
            envs.check_terrain(self.terrain)
            other = "--algo ktl" if self.algo != "ktl" else "--algo caq or daq"
            raise UserError(f"{where('terrain')}: --algo {self.algo} trains on "
                            f"{' or '.join(ALGO_TERRAINS[self.algo])}, not {self.terrain!r} "
                            f"({other} trains there)")
        if self.algo == "ktl" and not self.experiences:
            raise UserError("--algo ktl needs --experience DIR (one per CAQ experience)")
        if self.algo != "ktl" and self.experiences:
            raise UserError(f"{where('experiences')}: --experience is only for --algo ktl")
        fields = hyper_fields(self.algo)
        unknown = sorted(set(self.hyper) - fields)
        if unknown:
            raise UserError(f"{where('hyper.' + unknown[0])}: unknown {self.algo} parameter(s) "
                            f"{', '.join(unknown)}: known are {', '.join(sorted(fields))}")
        hyper_where = lambda name: where(f"hyper.{name}")  # noqa: E731
        checks.check_fields(self.hyper, HYPER_CLASSES[self.algo], checks.HYPER_RANGES, hyper_where)
        checks.check_q_bound(HYPER_CLASSES[self.algo](**self.hyper), hyper_where)
        if self.robots is not None:
            envs.load_robot_family(self.robots)
        try:
            sims = envs.run_sims(self.sim)
        except UserError as e:
            raise UserError(f"{where('sim')}: {e}") from None
        if self.sim3d_share is not None and len(sims) < 2:
            raise UserError(f"{where('sim3d_share')}: sim3d_share = {self.sim3d_share!r}: the share of "
                            f"sim3d's episodes is for a run over both simulators (sim = \"sim2d,sim3d\", "
                            f"--sim sim2d,sim3d), not sim = {self.sim!r}")
        if self.disturbances is not None:
            try:
                envs.load_disturbances(self.disturbances, self.terrain)
            except UserError as e:
                raise UserError(f"{where('disturbances')}: {e}") from None
        return self

    @property
    def sims(self) -> tuple[str, ...]:
        """The simulators the run trains and judges on (sim2d first): one, or both."""
        return tuple(s for s in envs.SIMS if s in [n.strip() for n in self.sim.split(",")])

    def episode_sim(self, episode: int) -> str:
        """The simulator training episode `episode` (0-based, the episode offset included: what
        run_episode is given) walks: a function of the episode alone, so a resumed run walks
        each episode where the uninterrupted one did. Over both simulators, episode k is sim3d's
        when floor((k + 1) s) > floor(k s) for s = sim3d_share (as the nearest fraction of
        denominator <= 10^6, so 1/3 is a third): of the first n episodes floor(n s) are sim3d's,
        the share to within one episode from the start (s = 0.5 alternates sim2d, sim3d, ...),
        not only on average as a random draw's would be."""
        sims = self.sims
        if len(sims) == 1:
            return sims[0]
        share = Fraction(0.5 if self.sim3d_share is None else float(self.sim3d_share)).limit_denominator(10 ** 6)
        return "sim3d" if math.floor((episode + 1) * share) > math.floor(episode * share) else "sim2d"

    @property
    def steps_per_episode(self) -> int:
        return self.max_steps or task.EPISODE_STEPS[self.terrain]

    def result_fields(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("checkpoint_every")
        d.pop("episodes")     # a run may be extended on resume
        return d


def load_config_file(path: str | Path) -> dict:
    """A configs/*.toml experiment (a name: the package's configs/NAME.toml; else a path):
    top-level RunConfig fields, [hyper] for the learner. Every value it holds is checked
    against its field's type and range here, so a problem names this file and the key."""
    from bipedq import datafiles
    path = datafiles.config_file(path)
    if path.is_dir():
        raise UserError(f"config {path}: is a folder; give an experiment file (configs/*.toml)")
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"config {path}: not a valid TOML experiment file ({e})") from None
    known = {f.name for f in dataclasses.fields(RunConfig)} | {"description"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise UserError(f"config {path}: unknown key(s) {', '.join(unknown)}")
    data.pop("description", None)
    sim = data.get("sim")
    if isinstance(sim, list) and sim and all(isinstance(s, str) for s in sim):
        data["sim"] = ",".join(sim)      # sim = ["sim2d", "sim3d"]: the run's "sim2d,sim3d"
    here = lambda name: f"config {path}"   # noqa: E731
    checks.check_fields(data, RunConfig, checks.RUN_RANGES, here)
    algo = data.get("algo")
    if algo in HYPER_CLASSES:
        checks.check_fields(data.get("hyper", {}), HYPER_CLASSES[algo], checks.HYPER_RANGES,
                            lambda name: f"config {path} [hyper]")
    return data


def make_learner(cfg: RunConfig):
    hyper = HYPER_CLASSES[cfg.algo](**cfg.hyper)
    if cfg.algo == "daq":
        return DAQ(hyper)
    if cfg.algo == "caq":
        return CAQ(hyper)
    return KTL([load_experience(d) for d in cfg.experiences], hyper)
