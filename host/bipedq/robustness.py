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
  nominal robot, for the table and the baseline.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from bipedq.evaluate import constant_policy, phase_gait_policy, table_policy, walk
from bipedq_core import profile as P
from bipedq_core import task
from bipedq.learners import common
from bipedq.learners.caq import CAQConfig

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

    def line(self) -> str:
        s = self.distance_summary()
        did = "crossed the board" if self.crossing else "full episode"
        return (f"{self.name:<22} {did} {self.full:>3}/{self.count} ({100 * self.full_share:5.1f}%), "
                f"distance mean {s['mean']:.2f} m (p10 {s['p10']:.2f}, median {s['median']:.2f}, "
                f"p90 {s['p90']:.2f})")


def walk_robots(policy, name: str, terrain: str, robots: list, max_steps: int, env=None,
                sim: str = "sim2d") -> Walks:
    env = env or common.make_env(terrain, sim=sim)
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
    max_steps = max_steps or common.EPISODE_STEPS[terrain]
    key = (terrain, max_steps, sim)
    if key not in _CONSTANT_WALKS:
        env = common.make_env(terrain, sim=sim)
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
    env = common.make_env(terrain, sim=sim)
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
    env = common.make_env(terrain, sim=sim)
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


BLEND_SHARES = (0.25, 0.5, 0.75)    # how far toward another action a blend goes
BLEND_TOWARD = 3                     # toward each of the next best actions held constant
# Selection robots a blend is judged on. On 50, flat ground's pick walks 189 of 200 held-out
# robots; on 200, 197 (docs/learners.md, "Which robots the tables lose, and a bias prior").
BLEND_ROBOTS = 200


def blend_bias(action: int, toward: int, share: float) -> tuple[int, ...]:
    """The bias (cdeg, whole) that moves `action`'s element angles `share` of the way toward
    `toward`'s."""
    step = np.subtract(P.ACTIONS_DELTA_CDEG[toward], P.ACTIONS_DELTA_CDEG[action])
    return tuple(int(round(v)) for v in share * step)


@functools.lru_cache(maxsize=16)
def best_family_blend(terrain: str, family, max_steps: int, count: int = BLEND_ROBOTS,
                      sim: str = "sim2d") -> tuple[int, tuple[int, ...]]:
    """(action, bias_cdeg): the family's constant gait (best_family_constant), with the bias that
    moves its element angles a share (BLEND_SHARES) of the way toward one of the BLEND_TOWARD
    next best actions', if one such blend held constant walks better on `count` selection
    robots (full walks, then mean distance; no bias on a tie). The bias is what a CAQ bias mean
    holds (Eq. 4 with B = Bm): an open-loop gait between two paradigm actions, which no
    paradigm action is (docs/learners.md, "Which robots the tables lose")."""
    best = best_family_constant(terrain, family, max_steps, sim=sim)
    scores = family_constant_scores(terrain, family, max_steps, count, sim)
    others = sorted((a for a in range(len(scores)) if a != best), key=lambda a: (*scores[a], -a), reverse=True)
    env = common.make_env(terrain, sim=sim)
    robots = family.selection(count)
    chosen, chosen_score = (0,) * common.ELEMENTS, scores[best]
    for toward in others[:BLEND_TOWARD]:
        for share in BLEND_SHARES:
            bias = blend_bias(best, toward, share)
            if max(abs(b) for b in bias) > CAQConfig.bm_limit_cdeg:
                continue            # more than a CAQ bias may hold
            w = walk_robots(constant_policy(best, bias), "", terrain, robots, max_steps, env)
            score = (w.full, float(np.mean(w.distance_m)))
            if score > chosen_score:
                chosen, chosen_score = bias, score
    return best, chosen


# How a learner trains over a family (docs/learners.md, "Learning over a robot family"): alpha
# 0.1 instead of Table 1's 0.9, Q starting from the family's best constant gait, and that gait
# kept where no other action beats it by FAMILY_PRIOR_MARGIN (DAQConfig.prior_margin; 0.3 from
# scripts/training_decay.py: 0.1 does nothing).
FAMILY_ALPHA = 0.1
FAMILY_PRIOR_MARGIN = 0.3


def family_settings(algo: str, terrain: str, family) -> dict:
    """Learner parameters for training `algo` on `terrain` over `family`: alpha FAMILY_ALPHA and,
    for DAQ and CAQ, the gait prior best_family_constant() picks on the selection robots. For
    the bioloid family these are configs/*_family.toml's values."""
    hyper = {"alpha": FAMILY_ALPHA}
    if algo in ("daq", "caq"):
        family = common.load_robot_family(family)
        hyper["prior_action"] = best_family_constant(terrain, family, common.EPISODE_STEPS[terrain])
        hyper["prior_margin"] = FAMILY_PRIOR_MARGIN
    return hyper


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
    family = common.load_robot_family(family)
    max_steps = max_steps or common.EPISODE_STEPS[terrain]
    env = common.make_env(terrain, sim=sim)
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
    family = common.load_robot_family(family)
    max_steps = max_steps or common.EPISODE_STEPS[terrain]
    env = common.make_env(terrain, sim=sim)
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
    family = common.load_robot_family(family)
    max_steps = max_steps or common.EPISODE_STEPS[terrain]
    env = common.make_env(terrain, sim=sim)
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
