#!/usr/bin/env python3
"""An open-loop gait with one paradigm action per gait phase, chosen on selection robots of a
family and judged on held-out ones beside the best constant gait (docs/learners.md, "One
action per phase: a gait prior for DAQ").

A DAQ table can only hold paradigm actions: the best gait it can start from is a choice of
one action per (phase, state). This searches the simplest such gait, one action per phase
whatever the state, by coordinate descent from a constant action on `--selection` robots of
the family's selection stream (never the held-out ones): for each phase in turn, every
candidate action replaces that phase's, and the best by (robots walked in full, mean distance)
is kept. A candidate stops being walked once it has fallen on more robots than the best so
far (it can no longer beat it); the robots that made earlier candidates fall are walked first.

    .venv/bin/python scripts/phase_gait.py --selection 100 --held-out 200 [--terrain downhill]
"""
from __future__ import annotations

import argparse
import time


def judge(actions, env, robots, order, steps, bar_falls=None, terrain="flat"):
    """(full, mean distance m, robots walked, the robots it did not do the task on) of the
    per-phase gait on `robots` in `order` (full as bipedq.robustness.Walks counts it: the whole
    episode, on the seesaw the board crossed); stops once it has failed more than bar_falls
    times (then the figures are of the robots walked)."""
    import numpy as np

    from bipedq.evaluate import phase_gait_policy, walk
    from bipedq.robustness import Walks
    from bipedq_core import task
    policy = phase_gait_policy(actions)
    walks, failed = Walks("", steps, crossing=task.crossing_task(terrain)), []
    for k in order:
        full = walks.full
        walks.add(walk(policy, env, terrain, 0, steps, robot=robots[k]))
        if walks.full == full:
            failed.append(k)
            if bar_falls is not None and len(failed) > bar_falls:
                break
    return walks.full, float(np.mean(walks.distance_m)), walks.count, failed


def search(env, robots, start: tuple[int, ...], actions, steps: int, passes: int = 1, echo=print,
           progress=lambda xs, desc: xs, terrain: str = "flat"):
    """Coordinate descent over the 7 phases' actions from `start`: ((actions per phase),
    (full walks, mean distance m) on `robots`)."""
    order = list(range(len(robots)))
    best = tuple(start)
    full, mean_m, _, falls = judge(best, env, robots, order, steps, terrain=terrain)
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
                f, m, walked, cfalls = judge(cand, env, robots, first, steps, bar_falls=len(falls),
                                             terrain=terrain)
                if walked == len(robots) and (f, m) > best_key:
                    best, best_key, falls, changed = cand, (f, m), cfalls, True
                    echo(f"  phase {phase + 1} -> action {a}: {f}/{len(robots)} full, {m:.3f} m")
        if not changed:
            break
    return best, best_key


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="bioloid")
    ap.add_argument("--terrain", default="flat", choices=["flat", "uphill", "downhill", "seesaw"])
    ap.add_argument("--selection", type=int, default=100, help="selection robots the search walks")
    ap.add_argument("--held-out", type=int, default=200, help="held-out robots the result is judged on")
    ap.add_argument("--start", type=int, default=None,
                    help="the constant action the search starts from (default: the family's best "
                         "constant gait on its selection robots, bipedq.robustness.best_family_constant)")
    ap.add_argument("--actions", type=int, nargs="*", default=list(range(16)), help="candidate actions")
    ap.add_argument("--passes", type=int, default=1, help="coordinate-descent passes over the 7 phases")
    args = ap.parse_args()

    from tqdm import tqdm

    from bipedq.learners import common
    from bipedq_core import profile as P

    from bipedq.robustness import best_family_constant
    family = common.load_robot_family(args.family)
    env = common.make_env(args.terrain)
    steps = common.EPISODE_STEPS[args.terrain]
    if args.start is None:
        args.start = best_family_constant(args.terrain, family, steps)
    name = lambda acts: " ".join(P.ACTIONS_NAMES[a] for a in acts)  # noqa: E731
    selection = family.selection(args.selection)
    t0 = time.time()
    bar = lambda xs, desc: tqdm(xs, desc=desc, leave=False)  # noqa: E731
    best, best_key = search(env, selection, (args.start,) * 7, args.actions, steps, args.passes,
                            echo=tqdm.write, progress=bar, terrain=args.terrain)
    print(f"chosen on {len(selection)} selection robots ({time.time() - t0:.0f} s): {name(best)}, "
          f"{best_key[0]} full, {best_key[1]:.3f} m; as actions: {','.join(map(str, best))}")

    from bipedq.evaluate import phase_gait_policy
    from bipedq.robustness import walk_robots
    held = family.held_out(args.held_out)
    for label, acts in ((f"constant {P.ACTIONS_NAMES[args.start]}", (args.start,) * 7), ("per phase", best)):
        walks = walk_robots(phase_gait_policy(acts), f"held-out, {label}", args.terrain, held, steps, env)
        print(walks.line(), f"({name(acts)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
