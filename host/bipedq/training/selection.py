"""Which greedy policy table.bin holds: the finalists (the best greedy evaluations), judged on a
family's selection robots (SelectionJudge) and confirmed on fresh ones (finalists.csv); over
both simulators each robot is walked on each, under a disturbance set each walk under its
stream's draw (Walk)."""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bipedq.training import episode_loop
from bipedq.training.config import RunConfig
from bipedq_core import task

# finalists.csv (a family run): each finalist's figures on the selection robots, then on the
# confirmation robots, and which one table.bin holds.
FINALIST_FIELDS = ["episode", "selection_steps", "selection_distance_m", "selection_crossed",
                   "confirm_steps", "confirm_distance_m", "confirm_fallen", "confirm_crossed", "chosen"]


@dataclass(frozen=True)
class Walk:
    """One walk of a judgement: `robot` (a sim2d.RobotParams; None: the env's own) on simulator
    `sim` (the judge's envs[sim]; None: the one env it is given), under `disturbances` (a
    sim2d.disturbances.EpisodeDisturbances of the set's selection or confirmation stream; None:
    none, as without a set)."""
    robot: object = None
    sim: str | None = None
    disturbances: object = None


def _env_of(env, walk: Walk):
    """The env a walk walks on: env itself, or env[walk.sim] for a dict of envs by simulator."""
    return env[walk.sim] if isinstance(env, dict) else env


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

    def offer(self, episode: int, r: "episode_loop.EpisodeResult | Judgement", learner) -> None:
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
    sims = list(judged[0][1].by_sim) if judged and judged[0][1].by_sim else []
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        # over both simulators, each one's falls on the confirmation robots after the rest
        w.writerow(FINALIST_FIELDS + [f"confirm_{s}_fallen" for s in sims])
        for c, r in judged:
            w.writerow([c.episode, f"{c.steps:.2f}", f"{c.distance_m:.4f}", int(c.crossed),
                        f"{r.steps:.2f}", f"{r.distance_m:.4f}", int(r.fallen), int(r.crossed), int(c is chosen)]
                       + [r.by_sim[s][1] for s in sims])
    finalists.chosen = chosen
    return chosen


@dataclass
class Judgement:
    """A greedy policy judged on several robots: crossed and fallen are counts, steps and
    distance_m means (Finalists compares crossings, then steps, then distance), over the
    `robots` it walked (all of them unless it stopped early): walks, over both simulators
    (each robot once on each), and then by_sim holds each simulator's (walks, falls)."""
    steps: float
    distance_m: float
    fallen: int
    crossed: int
    robots: int = 1
    by_sim: dict | None = None


def judge_greedy(env, learner, episode: int, cfg: RunConfig, robots: list) -> "episode_loop.EpisodeResult | Judgement":
    """The greedy policy as the firmware would run it: on the env's robot, or averaged over
    `robots` (every one walked: sim2d.RobotParams on `env`, or Walks on env, or on env[sim] for
    a dict of envs by simulator)."""
    if not robots:
        return episode_loop.evaluate_greedy(env, learner, episode, cfg.seed, cfg.steps_per_episode)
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
    on the robot and the episode (episode_loop.evaluate_greedy), and the means are taken in the
    robots' own order, so the order changes no figure of a full judgement.

    `robots` are sim2d.RobotParams, or Walks: over both simulators, each selection robot once
    on each (under a disturbance set, each with its draw of the set's stream). The key is then
    the mean over all the walks, both simulators' together (every walk counting alike, as a sum
    over the simulators would), not the lesser simulator's figures: a sim2d gait prior walks
    most robots there and few on sim3d (flat_caq_family_phases.toml's, 20 and 5 of 20 selection
    robots), so a key of the lesser share would be sim3d's alone, blind to anything a policy
    lost on sim2d until sim2d fell to sim3d's level, and under pushes the lesser share flips
    between the simulators from one evaluation to the next; the sum counts every robot walked
    on either, as the held-out judgement does per simulator. It keeps the early stop exact (the
    ceiling of a mean), and the untrained prior is judged as every later policy is, so it
    competes among the finalists as on one simulator."""

    def __init__(self, robots: list, falls: list[int] | None = None):
        self.robots = [r if isinstance(r, Walk) else Walk(r) for r in robots]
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
            w = self.robots[i]
            r = episode_loop.evaluate_greedy(_env_of(env, w), learner, episode, cfg.seed, cfg.steps_per_episode,
                                             robot=w.robot, disturbances=w.disturbances)
            results[i] = r
            self.falls[i] += int(r.fallen)
            crossed, steps_sum = crossed + int(r.crossed), steps_sum + r.steps
            left = n - len(results)
            ceiling = (crossed + left * crossings_left,
                       mean_steps_ceiling(steps_sum, len(results), n, cfg.steps_per_episode))
            if left and to_beat is not None and ceiling < tuple(to_beat[:2]):
                break
        rs = [results[i] for i in sorted(results)]
        sims = list(dict.fromkeys(w.sim for w in self.robots))
        by_sim = None
        if len(sims) > 1:
            by_sim = {s: (sum(1 for i in results if self.robots[i].sim == s),
                          sum(int(results[i].fallen) for i in results if self.robots[i].sim == s)) for s in sims}
        return Judgement(float(np.mean([r.steps for r in rs])), float(np.mean([r.distance_m for r in rs])),
                         sum(r.fallen for r in rs), sum(r.crossed for r in rs), len(rs), by_sim)
