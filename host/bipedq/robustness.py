"""Is a table worth uploading? Judge it on robots it was not trained on, beside the open-loop gait.

- held_out(): the table walks greedily, as the firmware runs it, on N robots of a family drawn
  from the family's held-out stream (sim2d.family.HELD_OUT_TAG: no training run draws from it);
- the constant-gait baseline: the best of the 16 paradigm actions held constant with zero bias
  on the nominal robot (crossing first, then phases walked, then distance), walked on the same
  robots. A learned table must beat it: without it, a robustness figure says nothing;
- a second, stronger baseline: the constant action that does best on the family's selection
  robots (the ones training judges on, not the held-out ones): the open-loop gait a builder
  would pick after trying all 16 on a few robots;
- one_at_a_time(): each of the family's ranges at its low and its high end, on an otherwise
  nominal robot, for the table and the baseline;
- balance(): the table on one simulator's held-out robots, each pushed (a disturbance set's
  held-out draw k on robot k) or not, beside its state-blind ablation (bipedq.evaluate.
  state_blind: each phase's state frozen at its modal state over the table's own unpushed
  walks on these robots) and three open-loop rivals on the same robots and pushes: the family's
  best constant, the run's own prior, and the best per-phase gait (best_phase_gait: a
  coordinate search on the selection robots). One rule, beats(), says who beats whom.
"""
from __future__ import annotations

import functools
import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bipedq.evaluate import (constant_policy, modal_states, phase_gait_policy, state_blind, table_policy,
                             walk)
from bipedq_core import task
from bipedq.learners import common
from bipedq import envs

HELD_OUT_SEED = 0


@dataclass
class Walks:
    """One policy on a list of robots. crossing: the seesaw, whose task is to cross the board:
    a robot still on it after max_steps phases has not done it."""
    name: str
    max_steps: int
    steps: list[int] = field(default_factory=list)
    distance_m: list[float] = field(default_factory=list)
    crossed: list[bool] = field(default_factory=list)
    crossing: bool = False
    pushes: list[tuple] = field(default_factory=list)   # each walk's pushes as drawn (() unpushed)

    @property
    def count(self) -> int:
        return len(self.steps)

    @property
    def full(self) -> int:
        """Robots that did the task: walked the whole episode, or on the seesaw crossed it."""
        if self.crossing:
            return sum(self.crossed)
        return sum(1 for s in self.steps if s >= self.max_steps)

    @property
    def full_share(self) -> float:
        return self.full / self.count if self.count else 0.0

    def distance_summary(self) -> dict:
        d = np.asarray(self.distance_m, dtype=float)
        if not len(d):
            return {}
        return {"mean": float(d.mean()), "p10": float(np.percentile(d, 10)),
                "median": float(np.median(d)), "p90": float(np.percentile(d, 90))}

    def add(self, result) -> None:
        """One robot's walk (a bipedq.evaluate.EvalResult)."""
        self.steps.append(result.steps)
        self.distance_m.append(result.distance_m)
        self.crossed.append(result.crossed)
        self.pushes.append(tuple(getattr(result, "pushes", ())))

    @property
    def mean_m(self) -> float:
        return float(np.mean(self.distance_m)) if self.distance_m else 0.0

    def beats(self, other: "Walks") -> bool:
        """beats() of these walks against `other`'s, on the same robots."""
        return beats(self.full, other.full, self.mean_m, other.mean_m)

    def line(self) -> str:
        s = self.distance_summary()
        did = "crossed the board" if self.crossing else "full episode"
        return (f"{self.name:<22} {did} {self.full:>3}/{self.count} ({100 * self.full_share:5.1f}%), "
                f"distance mean {s['mean']:.2f} m (p10 {s['p10']:.2f}, median {s['median']:.2f}, "
                f"p90 {s['p90']:.2f})")


def walk_robots(policy, name: str, terrain: str, robots: list, max_steps: int, env=None,
                sim: str = "sim2d") -> Walks:
    env = env or envs.make_env(terrain, sim=sim)
    out = Walks(name, max_steps, crossing=task.crossing_task(terrain))
    for robot in robots:
        out.add(walk(policy, env, terrain, seed=0, max_steps=max_steps, robot=robot))
    return out


_CONSTANT_WALKS: dict[tuple[str, int, str], tuple] = {}   # the same for every table judged on a terrain


def constant_walks(terrain: str, max_steps: int | None = None, sim: str = "sim2d",
                   progress=None) -> tuple:
    """The walks (bipedq.evaluate.EvalResult, by action) of the 16 paradigm actions, each held
    constant with zero bias on the nominal robot, env seed 0, max_steps phases (default the
    terrain's episode), in `sim`. Walked once per process; progress(actions) wraps the actions
    when they are walked (a progress bar)."""
    max_steps = max_steps or envs.EPISODE_STEPS[terrain]
    key = (terrain, max_steps, sim)
    if key not in _CONSTANT_WALKS:
        env = envs.make_env(terrain, sim=sim)
        actions = range(common.ACTIONS) if progress is None else progress(range(common.ACTIONS))
        _CONSTANT_WALKS[key] = tuple(walk(constant_policy(a), env, terrain, 0, max_steps) for a in actions)
    return _CONSTANT_WALKS[key]


def best_constant(walks) -> int:
    """The best of constant_walks(): crossing first, then phases walked, then distance (the
    lower action on a tie)."""
    return max(range(len(walks)), key=lambda a: (walks[a].crossed, walks[a].steps, walks[a].distance_m, -a))


def best_constant_action(terrain: str, max_steps: int | None = None,
                         sim: str = "sim2d") -> tuple[int, "object"]:
    """(action, its walk) of the best paradigm action held constant on the nominal robot."""
    walks = constant_walks(terrain, max_steps, sim)
    action = best_constant(walks)
    return action, walks[action]


BEST_FAMILY_CONSTANT_ROBOTS = 30    # selection robots the family's constant gait is chosen on


@functools.lru_cache(maxsize=16)      # a family is a frozen dataclass: hashable
def family_constant_scores(terrain: str, family, max_steps: int, count: int = BEST_FAMILY_CONSTANT_ROBOTS,
                           sim: str = "sim2d") -> tuple[tuple[int, float], ...]:
    """(full walks, mean distance m) of each paradigm action held constant on `count` selection
    robots of the family (robots that training judges on too, never the held-out ones)."""
    env = envs.make_env(terrain, sim=sim)
    robots = family.selection(count)
    scores = []
    for a in range(common.ACTIONS):
        w = walk_robots(constant_policy(a), "", terrain, robots, max_steps, env)
        scores.append((w.full, float(np.mean(w.distance_m))))
    return tuple(scores)


@functools.lru_cache(maxsize=16)
def best_family_constant(terrain: str, family, max_steps: int, count: int = BEST_FAMILY_CONSTANT_ROBOTS,
                         sim: str = "sim2d") -> int:
    """The paradigm action that, held constant, walks best on `count` selection robots of the
    family (the lower action on a tie), the order of family_constant_scores(). 30, not 10: on
    bioloid's flat ground 10 robots pick E_short, 30 pick SE_short, which walks 47 of the 50
    held-out robots to E_short's 41 (the slopes pick the same with 10, 20 or 30). An action
    stops being walked once it has failed on more robots than the best so far, when it can no
    longer pass it: the same choice as walking every robot, in about half the walks."""
    env = envs.make_env(terrain, sim=sim)
    robots = family.selection(count)
    best, best_key = 0, None
    for a in range(common.ACTIONS):
        w = Walks("", max_steps, crossing=task.crossing_task(terrain))
        for robot in robots:
            w.add(walk(constant_policy(a), env, terrain, 0, max_steps, robot=robot))
            if best_key is not None and w.count - w.full > count - best_key[0]:
                break
        if w.count == count:
            key = (w.full, float(np.mean(w.distance_m)))
            if best_key is None or key > best_key:      # a tie keeps the lower action
                best, best_key = a, key
    return best


# ---- the best per-phase open-loop gait: one paradigm action per gait phase ----
BEST_PHASE_GAIT_ROBOTS = 30     # selection robots the per-phase gait is searched on
BASELINES_VERSION = 1           # bump when what a kept baselines file holds, or how, changes


def judge_phase_gait(actions, env, robots, order, steps, bar_falls=None, terrain="flat", episodes=None):
    """(full, mean distance m, robots walked, the robots it did not do the task on) of the
    per-phase gait `actions` (one paradigm action per phase, zero bias) on `robots` in `order`
    (full as Walks counts it: the whole episode, on the seesaw the board crossed), robot k
    pushed by episodes[k] (sim2d.disturbances.EpisodeDisturbances) when given; stops once it
    has failed more than bar_falls times (then the figures are of the robots walked)."""
    policy = phase_gait_policy(actions)
    walks, failed = Walks("", steps, crossing=task.crossing_task(terrain)), []
    for k in order:
        full = walks.full
        walks.add(walk(policy, env, terrain, 0, steps, robot=robots[k],
                       disturbances=None if episodes is None else episodes[k]))
        if walks.full == full:
            failed.append(k)
            if bar_falls is not None and len(failed) > bar_falls:
                break
    return walks.full, float(np.mean(walks.distance_m)), walks.count, failed


def phase_gait_search(env, robots, start, actions, steps: int, passes: int = 1, echo=print,
                      progress=lambda xs, desc: xs, terrain: str = "flat", episodes=None,
                      stats: dict | None = None):
    """Coordinate descent over the 7 phases' actions from `start` (7 actions): for each phase in
    turn, every candidate action in `actions` replaces that phase's, and the best by (robots
    walked in full, mean distance) is kept; `passes` rounds over the phases, fewer if a round
    changes nothing. A candidate stops being walked once it has failed on more robots than the
    best so far (it can no longer beat it); the robots that made the best fail are walked first.
    Returns ((actions per phase), (full walks, mean distance m) on `robots`); stats["walks"]
    counts the walks made: at most len(robots) * (1 + 7 * len(actions) * passes) (a phase whose
    best changes before its start action comes up walks that start again)."""
    order = list(range(len(robots)))
    best = tuple(start)
    full, mean_m, walked, falls = judge_phase_gait(best, env, robots, order, steps, terrain=terrain,
                                                   episodes=episodes)
    total = walked
    echo(f"start {best}: {full}/{len(robots)} robots full, {mean_m:.3f} m")
    best_key = (full, mean_m)
    for p in range(passes):
        changed = False
        for phase in range(7):
            for a in progress(actions, f"pass {p + 1} phase {phase + 1}"):
                if a == best[phase]:
                    continue
                cand = best[:phase] + (a,) + best[phase + 1:]
                # walk first the robots that made the best fall, then the rest
                first = falls + [k for k in order if k not in falls]
                f, m, walked, cfalls = judge_phase_gait(cand, env, robots, first, steps, bar_falls=len(falls),
                                                        terrain=terrain, episodes=episodes)
                total += walked
                if walked == len(robots) and (f, m) > best_key:
                    best, best_key, falls, changed = cand, (f, m), cfalls, True
                    echo(f"  phase {phase + 1} -> action {a}: {f}/{len(robots)} full, {m:.3f} m")
        if not changed:
            break
    if stats is not None:
        stats["walks"] = stats.get("walks", 0) + total
    return best, best_key


@dataclass(frozen=True)
class PhaseGait:
    """best_phase_gait()'s gait, its score on the selection robots and what finding it took."""
    actions: tuple[int, ...]     # phase 1 first
    start: int                   # the constant it was searched from (best_family_constant)
    full: int                    # selection robots it did the task on
    mean_m: float
    count: int                   # selection robots
    walks: int                   # walks the search made (the start's judgement included)
    seconds: float               # the search's wall time when it was made
    kept: bool = False           # read from a kept baselines file, not searched now


def _fingerprint(obj) -> str:
    """A short digest of a frozen family's or disturbance set's repr: its ranges, whys and source."""
    return hashlib.sha256(repr(obj).encode()).hexdigest()[:16]


def _kept_path(folder, name: str, key: dict) -> Path:
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]
    return Path(folder) / f"{name}-{digest}.json"


def _read_kept(folder, name: str, key: dict):
    """(the JSON value kept in folder/NAME-<key digest>.json for `key`, True), else (None, False)."""
    try:
        data = json.loads(_kept_path(folder, name, key).read_text())
    except (OSError, ValueError):
        return None, False
    return (data["value"], True) if isinstance(data, dict) and data.get("key") == key and "value" in data \
        else (None, False)


def _write_kept(folder, name: str, key: dict, value) -> None:
    path = _kept_path(folder, name, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"key": key, "value": value}, indent=1))
    tmp.replace(path)


def _kept(folder, name: str, key: dict, make):
    """(value, kept): make()'s JSON value, read from folder/NAME-<key digest>.json when that file
    was written for `key`, else made and (with a folder) written there. No folder: made."""
    if folder is None:
        return make(), False
    value, hit = _read_kept(folder, name, key)
    if hit:
        return value, True
    value = make()
    _write_kept(folder, name, key, value)
    return value, False


def _base_key(kind: str, terrain: str, family, max_steps: int, sim: str, dset) -> dict:
    return {"version": BASELINES_VERSION, "kind": kind, "terrain": terrain, "sim": sim, "max_steps": max_steps,
            "family": family.name, "family_digest": _fingerprint(family),
            "disturbances": None if dset is None else dset.name,
            "disturbances_digest": None if dset is None else _fingerprint(dset)}


def _load_set(disturbances, terrain: str | None = None):
    """A sim2d DisturbanceSet from a set, a name or a path (envs.load_disturbances), or None."""
    return None if disturbances is None else envs.load_disturbances(disturbances, terrain)


def family_constant(terrain: str, family, max_steps: int, sim: str = "sim2d", keep=None) -> tuple[int, bool]:
    """(best_family_constant(), kept): read from the folder `keep` where it was chosen before."""
    family = envs.load_robot_family(family)
    key = {**_base_key("family-constant", terrain, family, max_steps, sim, None),
           "count": BEST_FAMILY_CONSTANT_ROBOTS}
    action, kept = _kept(keep, f"family-constant-{sim}-{terrain}", key,
                         lambda: best_family_constant(terrain, family, max_steps, sim=sim))
    return int(action), kept


def best_phase_gait(terrain: str, family, max_steps: int | None = None, sim: str = "sim2d",
                    count: int = BEST_PHASE_GAIT_ROBOTS, disturbances=None, keep=None) -> PhaseGait:
    """The strongest open-loop rival: one paradigm action per gait phase, zero bias, found by
    phase_gait_search (one pass of coordinate descent over the 7 phases, all 16 actions) from the
    family's best constant on `count` selection robots of the family (never held-out ones), in
    `sim`; each pushed by the disturbance set's selection draw k (never its held-out draws) when
    `disturbances` (a set, a name or a path) is given. At most count * (1 + 7 * 16) walks (30
    robots: 3,390), fewer when candidates fall (a candidate stops at one failure more than the
    best's). Searched once per process per (terrain, family, max_steps, sim, count,
    disturbances); with `keep` (a folder) also kept there across runs, keyed by those and by the
    family's and the set's contents."""
    family = envs.load_robot_family(family)
    max_steps = max_steps or envs.EPISODE_STEPS[terrain]
    return _best_phase_gait(terrain, family, max_steps, envs.check_sim(sim), int(count),
                            _load_set(disturbances, terrain), None if keep is None else str(Path(keep).resolve()))


@functools.lru_cache(maxsize=16)
def _best_phase_gait(terrain: str, family, max_steps: int, sim: str, count: int, dset, keep) -> PhaseGait:
    key = {**_base_key("phase-gait", terrain, family, max_steps, sim, dset), "count": count}

    def search() -> dict:
        start, _ = family_constant(terrain, family, max_steps, sim, keep)
        t0 = time.perf_counter()
        env = envs.make_env(terrain, sim=sim)
        episodes = None if dset is None else dset.selection(count, 0, sim)
        stats = {"walks": 0}
        best, (full, mean_m) = phase_gait_search(env, family.selection(count), (start,) * common.PHASES,
                                                 list(range(common.ACTIONS)), max_steps, 1, echo=lambda *_: None,
                                                 terrain=terrain, episodes=episodes, stats=stats)
        return {"actions": list(best), "start": start, "full": full, "mean_m": mean_m, "count": count,
                "walks": stats["walks"], "seconds": round(time.perf_counter() - t0, 2)}
    d, kept = _kept(keep, f"phase-gait-{sim}-{terrain}", key, search)
    return PhaseGait(tuple(d["actions"]), d["start"], d["full"], d["mean_m"], d["count"], d["walks"],
                     d["seconds"], kept)


# ---- balance: the table, its ablation and the open-loop rivals, on one simulator ----
@dataclass
class Rival:
    role: str            # "best constant" | "prior" | "best per-phase"
    note: str            # what it is, printed after its line
    walks: Walks
    kept: bool = False   # its walks read from a kept baselines file


@dataclass
class Balance:
    """balance()'s judgement on one simulator: the table, its state-blind ablation and the
    open-loop rivals, each walked on the same held-out robots with the same pushes."""
    sim: str
    terrain: str
    family: str
    count: int
    seed: int
    max_steps: int
    disturbances: str | None       # the set's name, or None: unpushed
    table: Walks
    ablation: Walks
    modal: tuple[int, ...]         # the ablation's state of each phase (phase 1 first)
    rivals: list[Rival]
    unpushed: Walks | None         # with disturbances: the table's unpushed walks (the modal states' source)
    search: PhaseGait
    seconds: float = 0.0
    ablation_is: str | None = None   # the rival whose gait the ablation is, if any (walked once)

    def lines(self) -> list[str]:
        pushed = f", each pushed by its held-out draw of {self.disturbances!r} (draw k on robot k)" \
            if self.disturbances else ", unpushed"
        out = [f"{self.sim}: {self.count} held-out robots of family {self.family!r} (seed {self.seed}), "
               f"{self.terrain}, {self.max_steps} phases{pushed}:",
               "  " + self.table.line()]
        if self.unpushed is not None:
            out.append("  " + self.unpushed.line() + "  <- the walks the ablation's modal states are counted on")
        out.append("  " + self.ablation.line() + "  <- the table with each phase's ZMP state frozen at its "
                   "modal state (" + ",".join(map(str, self.modal)) + ")"
                   + (f": the {self.ablation_is}'s gait" if self.ablation_is else ""))
        for r in self.rivals:
            out.append("  " + r.walks.line() + "  <- " + r.note)
        if self.disturbances:
            survived = [("table", self.table), ("ablation", self.ablation)] + \
                       [(r.role, r.walks) for r in self.rivals]
            out.append(f"  pushes survived (of {self.count}): "
                       + " | ".join(f"{name} {w.full}" for name, w in survived))
        out.append("  beats (as many robots doing the task, and farther on average): table | ablation")
        for r in self.rivals:
            yes = lambda w: "yes" if w.beats(r.walks) else "no"  # noqa: E731
            out.append(f"    {r.role + ' (' + r.walks.name + ')':<44} {yes(self.table):>3} | {yes(self.ablation)}")
        out.append(f"    {'its state-blind ablation':<44} {'yes' if self.table.beats(self.ablation) else 'no':>3} |"
                   f"  (what the state is worth)")
        for r in self.rivals:
            if self.table.beats(r.walks) and self.ablation.beats(r.walks):
                out.append(f"  the table's gain over the {r.role} ({r.walks.name}) is not feedback: its "
                           f"state-blind ablation beats it too")
        return out


_WALK_JOB: tuple | None = None      # walk_all's walks, for the processes it forks to read
_WORKER_ENVS: dict = {}             # a forked worker's envs, by (terrain, sim)


def walk_all(policies, terrain: str, sim: str, max_steps: int, robots, episodes, jobs: int = 1,
             progress=None, desc: str = "", env=None) -> list[list]:
    """[[EvalResult per robot] per policy]: every policy on robot k with disturbances episodes[k]
    (None: unpushed), each robot's policies before the next robot's. jobs > 1: the robots in
    chunks over that many forked processes (POSIX), each walk the same as here (a walk depends
    only on its reset: seed 0, the robot, the draw); progress(robots, desc) only when serial."""
    global _WALK_JOB
    import multiprocessing
    n = len(robots)
    if jobs > 1 and n >= 2 and "fork" in multiprocessing.get_all_start_methods():
        from concurrent.futures import ProcessPoolExecutor
        jobs = min(jobs, n)
        edges = np.linspace(0, n, min(n, 4 * jobs) + 1).astype(int)
        _WALK_JOB = (list(policies), terrain, sim, max_steps, list(robots), list(episodes))
        try:
            with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork")) as pool:
                rows = [row for chunk in pool.map(_walk_chunk, zip(edges[:-1], edges[1:])) for row in chunk]
        finally:
            _WALK_JOB = None
    else:
        env = env or envs.make_env(terrain, sim=sim)
        wrap = progress or (lambda xs, desc: xs)
        rows = [[walk(p, env, terrain, 0, max_steps, robot=robot, disturbances=episode) for p in policies]
                for robot, episode in zip(wrap(robots, desc), episodes)]
    return [[row[i] for row in rows] for i in range(len(policies))]


def _walk_chunk(bounds) -> list[list]:
    """In a process walk_all forked: robots lo..hi-1, each with every policy."""
    policies, terrain, sim, max_steps, robots, episodes = _WALK_JOB
    env = _WORKER_ENVS.get((terrain, sim))
    if env is None:
        env = _WORKER_ENVS[terrain, sim] = envs.make_env(terrain, sim=sim)
    lo, hi = bounds
    return [[walk(p, env, terrain, 0, max_steps, robot=robots[k], disturbances=episodes[k]) for p in policies]
            for k in range(int(lo), int(hi))]


def _gait_key(policy) -> tuple | None:
    """A state-blind, stage-blind FixedPolicy's gait as data, (action, bias) per phase: two with
    the same key walk alike, so one walk serves both. None where a choice reads the stage (KTL)."""
    try:
        rows = [[policy.choose(p, 0, stage) for stage in (0, 1, 2)] for p in range(1, common.PHASES + 1)]
    except Exception:  # noqa: BLE001 - a policy that cannot be asked out of a walk: no key
        return None
    key = []
    for choices in rows:
        gaits = {(int(c[1]["action"]), tuple(np.round(np.asarray(c[1]["bias_cdeg"], float), 6).tolist()))
                 for c in choices}
        if len(gaits) != 1:
            return None
        key.append(gaits.pop())
    return tuple(key)


def _gait_label(actions, bias) -> str:
    label = f"action {actions[0]}" if len(set(actions)) == 1 else "actions " + ",".join(map(str, actions))
    return label + (" + bias" if bias is not None and any(bias) else "")


def balance(table, terrain: str, family, count: int, seed: int = HELD_OUT_SEED, max_steps: int | None = None,
            sim: str = "sim2d", disturbances=None, prior=None, search_robots: int = BEST_PHASE_GAIT_ROBOTS,
            keep=None, progress=None, jobs: int = 1) -> Balance:
    """The table on `count` held-out robots of `family` in `sim`, robot k pushed by the
    disturbance set's held-out draw k (sim's magnitudes) when `disturbances` is given, beside:
    - its state-blind ablation: bipedq.evaluate.state_blind(table, modal), modal the most
      visited state of each gait phase over the table's own unpushed walks on these same robots
      in `sim` (evaluate.modal_states): the table's own open-loop gait;
    - the best constant: best_family_constant (30 selection robots, unpushed, in `sim`);
    - prior ((actions per phase, bias_cdeg or None), the run's prior_action and prior_bias_cdeg):
      that gait held open-loop; absent when None;
    - the best per-phase gait: best_phase_gait on `search_robots` selection robots (pushed by the
      set's selection draws when given).
    Every one walks the same robots with the same draws. Gaits that are the same walk once;
    keep: a folder where the rivals' choices and walks are kept across runs (their files name
    the simulator, terrain, family, robots and set, by contents). progress(robots, desc) wraps
    the robots as they are walked (a progress bar); jobs > 1: the held-out walks in that many
    processes (walk_all: the same walks)."""
    t0 = time.perf_counter()
    family = envs.load_robot_family(family)
    dset = _load_set(disturbances, terrain)
    max_steps = max_steps or envs.EPISODE_STEPS[terrain]
    crossing = task.crossing_task(terrain)
    env = envs.make_env(terrain, sim=sim)
    robots = family.held_out(count, seed)
    episodes = dset.held_out(count, seed, sim) if dset is not None else [None] * count
    wrap = progress or (lambda xs, desc: xs)

    family_action, _ = family_constant(terrain, family, max_steps, sim, keep)
    search = best_phase_gait(terrain, family, max_steps, sim, search_robots, dset, keep)

    # the table unpushed on these robots: its modal states (and, unpushed, its judgement)
    (own,) = walk_all([table_policy(table)], terrain, sim, max_steps, robots, [None] * count, jobs,
                      wrap, f"{sim}: table" + (", unpushed" if dset else ""), env)
    modal = modal_states(own)

    def walks_of(name: str, results) -> Walks:
        w = Walks(name, max_steps, crossing=crossing)
        for r in results:
            w.add(r)
        return w
    # the rivals' gaits: (role, note, label, policy, key)
    gaits = [("best constant", f"best constant gait on {BEST_FAMILY_CONSTANT_ROBOTS} selection robots",
              f"constant action {family_action}", constant_policy(family_action))]
    if prior is not None:
        actions, bias = prior
        gaits.append(("prior", "the gait the run started from (its prior), held open-loop",
                      _gait_label(actions, bias), phase_gait_policy(actions, bias)))
    pushed = f", pushed by its selection draws of {dset.name!r}" if dset else ""
    how = ("kept" if search.kept else f"{search.seconds:.0f} s") + f", {search.walks} walks"
    gaits.append(("best per-phase", f"best per-phase gait on {search.count} selection robots{pushed} "
                  f"(coordinate search from constant action {search.start}: {how})",
                  "actions " + ",".join(map(str, search.actions)), phase_gait_policy(search.actions)))
    ablation_policy = state_blind(table, modal)
    base = {**_base_key("held-out", terrain, family, max_steps, sim, dset), "count": count, "seed": seed}
    kept_name = f"held-out-{sim}-{terrain}"

    def file_key(k) -> dict:
        return {**base, "gait": [[a, list(b)] for a, b in k]}

    # each distinct gait walked once (a kept rival's not at all), then the table pushed and the
    # ablation where it is none of them; every policy on a robot before the next robot
    walked: dict = {}          # gait key -> [EvalResult], or a kept file's value
    todo: list = []            # (key, policy)
    for _, _, _, policy in gaits:
        k = _gait_key(policy)
        if k in walked or any(k == t for t, _ in todo):
            continue
        value, hit = _read_kept(keep, kept_name, file_key(k)) if keep is not None else (None, False)
        if hit:
            walked[k] = value
        else:
            todo.append((k, policy))
    rival_todo = [k for k, _ in todo]
    ab_key = _gait_key(ablation_policy)
    if ab_key is None or not (ab_key in walked or ab_key in rival_todo):
        ab_key = ("ablation",)
        todo.append((ab_key, ablation_policy))
    if dset is not None:
        todo.insert(0, (("table",), table_policy(table)))
    results = walk_all([policy for _, policy in todo], terrain, sim, max_steps, robots, episodes, jobs, wrap,
                       f"{sim}: " + ("pushed" if dset else "ablation and rivals"), env)
    walked.update({k: r for (k, _), r in zip(todo, results)})
    for k in rival_todo if keep is not None else ():
        w = walks_of("", walked[k])
        _write_kept(keep, kept_name, file_key(k), {"steps": list(map(int, w.steps)),
                                                    "distance_m": list(map(float, w.distance_m)),
                                                    "crossed": list(map(bool, w.crossed))})

    def walks_for(k, name: str) -> Walks:
        w = walked[k]
        if isinstance(w, dict):          # kept: the same robots and draws, so the draws' pushes
            return Walks(name, max_steps, list(w["steps"]), list(w["distance_m"]), list(w["crossed"]), crossing,
                         [tuple(e.pushes) if e is not None else () for e in episodes])
        return walks_of(name, w)
    table_walks = walks_for(("table",), "table") if dset is not None else walks_of("table", own)
    rivals = [Rival(role, note, walks_for(_gait_key(policy), label), isinstance(walked[_gait_key(policy)], dict))
              for role, note, label, policy in gaits]
    return Balance(sim, terrain, family.name, count, seed, max_steps, dset.name if dset else None, table_walks,
                   walks_for(ab_key, "state-blind ablation"), modal, rivals,
                   walks_of("table, unpushed", own) if dset is not None else None, search,
                   time.perf_counter() - t0,
                   next((role for role, _, _, policy in gaits if _gait_key(policy) == ab_key), None))


@dataclass
class Robustness:
    terrain: str
    family: str
    seed: int
    constant_action: int
    table: Walks
    baseline: Walks
    family_action: int | None = None
    family_baseline: Walks | None = None
    start_baseline: Walks | None = None      # the run's own open-loop start: prior action + prior bias

    def lines(self) -> list[str]:
        out = [f"{self.table.count} held-out robots of family {self.family!r} (seed {self.seed}), "
               f"{self.terrain}, {self.table.max_steps} phases:",
               "  " + self.table.line(),
               "  " + self.baseline.line() + "  <- best constant gait of the nominal robot"]
        if self.family_baseline is not None:
            out.append("  " + self.family_baseline.line() + "  <- best constant gait on the family's selection robots")
        if self.start_baseline is not None:
            out.append("  " + self.start_baseline.line() + "  <- the gait the run started from (its prior)")
        return out

    def beats(self, baseline: "Walks | None" = None) -> bool:
        """beats() of the table against a baseline (default the nominal robot's constant gait)."""
        b = baseline or self.baseline
        return beats(self.table.full, b.full, float(np.mean(self.table.distance_m)), float(np.mean(b.distance_m)))


def beats(table_full: int, baseline_full: int, table_mean_m: float, baseline_mean_m: float) -> bool:
    """The bar a table must clear to be worth uploading (issue 11): the whole episode on at
    least as many robots as the constant gait, and farther on average."""
    return table_full >= baseline_full and table_mean_m > baseline_mean_m


@dataclass
class Baselines:
    """The open-loop gaits every table on a terrain is judged beside, walked once for all of them
    (they do not depend on the table): the nominal robot's best constant action and the
    family's, each on the `count` held-out robots (seed), and the nominal robot's best constant
    at each end of each of the family's ranges (one_at_a_time's rows, in family.extremes()'s
    order: (steps, crossed))."""
    terrain: str
    family: str
    count: int
    seed: int
    max_steps: int
    constant_action: int
    family_action: int
    held_out: Walks
    family_held_out: Walks
    extremes: list[tuple[int, bool]]


def baselines(terrain: str, family, count: int, seed: int = HELD_OUT_SEED, max_steps: int | None = None,
              sim: str = "sim2d") -> Baselines:
    """The constant gaits held_out() and one_at_a_time() judge a table beside, on `terrain`."""
    family = envs.load_robot_family(family)
    max_steps = max_steps or envs.EPISODE_STEPS[terrain]
    env = envs.make_env(terrain, sim=sim)
    action, _ = best_constant_action(terrain, max_steps, sim)
    family_action = best_family_constant(terrain, family, max_steps, sim=sim)
    robots = family.held_out(count, seed)
    held = walk_robots(constant_policy(action), f"constant action {action}", terrain, robots, max_steps, env)
    fam = walk_robots(constant_policy(family_action), f"constant action {family_action}", terrain, robots,
                      max_steps, env)
    rows = _on_extremes(constant_policy(action), env, terrain, max_steps, family.extremes())
    return Baselines(terrain, family.name, count, seed, max_steps, action, family_action, held, fam, rows)


def _on_extremes(policy, env, terrain: str, max_steps: int, extremes) -> list[tuple[int, bool]]:
    """(phases walked, crossed) of `policy` on each robot of family.extremes()."""
    walks = [walk(policy, env, terrain, 0, max_steps, robot=robot) for _, _, robot in extremes]
    return [(w.steps, w.crossed) for w in walks]


def held_out(table, terrain: str, family, count: int, seed: int = HELD_OUT_SEED,
             max_steps: int | None = None, progress=None, sim: str = "sim2d",
             start_gait: tuple[tuple, tuple] | None = None,
             given: Baselines | None = None) -> Robustness:
    """The table and the constant-gait baseline on `count` held-out robots of `family`, in
    `sim` (the baselines are that simulator's own best constant gaits); start_gait (an action
    per gait phase, bias_cdeg): also that open-loop gait, the one a run with a prior bias or a
    prior action per phase started from. given: the baselines() of these robots, walked
    already (only the table, and the start gait, are walked then)."""
    family = envs.load_robot_family(family)
    max_steps = max_steps or envs.EPISODE_STEPS[terrain]
    env = envs.make_env(terrain, sim=sim)
    if given is None:
        action, _ = best_constant_action(terrain, max_steps, sim)
        family_action = best_family_constant(terrain, family, max_steps, sim=sim)
    else:
        _check_given(given, terrain, family, count, seed, max_steps)
        action, family_action = given.constant_action, given.family_action
    robots = family.held_out(count, seed)
    if progress is not None:
        robots = progress(robots)
    crossing = task.crossing_task(terrain)
    table_walks = Walks("table", max_steps, crossing=crossing)
    policies = [(table_policy(table), table_walks)]
    if given is None:
        base_walks = Walks(f"constant action {action}", max_steps, crossing=crossing)
        family_walks = Walks(f"constant action {family_action}", max_steps, crossing=crossing)
        policies += [(constant_policy(action), base_walks), (constant_policy(family_action), family_walks)]
    else:
        base_walks, family_walks = given.held_out, given.family_held_out
    start_walks = None
    if start_gait is not None:
        actions, bias = start_gait
        label = f"action {actions[0]}" if len(set(actions)) == 1 else "actions " + ",".join(map(str, actions))
        start_walks = Walks(label + (" + bias" if any(bias) else ""), max_steps, crossing=crossing)
        policies.append((phase_gait_policy(actions, bias), start_walks))
    for robot in robots:        # one robot at a time, every policy: a progress bar means robots
        for policy, out in policies:
            out.add(walk(policy, env, terrain, 0, max_steps, robot=robot))
    return Robustness(terrain, family.name, seed, action, table_walks, base_walks,
                      family_action, family_walks, start_walks)


def _check_given(given: Baselines, terrain: str, family, count: int, seed: int, max_steps: int) -> None:
    """Baselines walked for other robots than a judgement's would be compared with nothing."""
    mine = (terrain, family.name, count, seed, max_steps)
    theirs = (given.terrain, given.family, given.count, given.seed, given.max_steps)
    if mine != theirs:
        raise ValueError(f"baselines for (terrain, family, count, seed, max_steps) {theirs}, "
                         f"not {mine}")


@dataclass
class OneAtATime:
    path: str
    end: str             # low | high
    value: object
    table_steps: int
    baseline_steps: int
    table_crossed: bool = False      # the seesaw's task: crossing ends the episode early
    baseline_crossed: bool = False


def one_at_a_time(table, terrain: str, family, max_steps: int | None = None,
                  sim: str = "sim2d", given: Baselines | None = None) -> tuple[int, list[OneAtATime]]:
    """(baseline action, rows): each range of the family at each end on the nominal robot.
    given: baselines() of this terrain and family, whose baseline rows are walked already."""
    family = envs.load_robot_family(family)
    max_steps = max_steps or envs.EPISODE_STEPS[terrain]
    env = envs.make_env(terrain, sim=sim)
    extremes = family.extremes()
    if given is None:
        action, _ = best_constant_action(terrain, max_steps, sim)
        base = _on_extremes(constant_policy(action), env, terrain, max_steps, extremes)
    else:
        _check_given(given, terrain, family, given.count, given.seed, max_steps)
        action, base = given.constant_action, given.extremes
        if len(base) != len(extremes):
            raise ValueError(f"baselines hold {len(base)} one-at-a-time rows, family "
                             f"{family.name!r} has {len(extremes)}")
    table_rows = _on_extremes(table_policy(table), env, terrain, max_steps, extremes)
    rows = [OneAtATime(r.path, end, robot.get(r.path), t_steps, b_steps, t_crossed, b_crossed)
            for (r, end, robot), (t_steps, t_crossed), (b_steps, b_crossed) in zip(extremes, table_rows, base)]
    return action, rows
