#!/usr/bin/env python3
"""An open-loop gait with one paradigm action per gait phase, chosen on selection robots of a
family and judged on held-out ones beside the best constant gait
(docs/experiments/one-action-per-phase.md).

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


def judge(actions, env, robots, order, steps, bar_falls=None, terrain="flat", episodes=None):
    """bipedq.robustness.judge_phase_gait (the search's judgement of one per-phase gait)."""
    from bipedq.robustness import judge_phase_gait
    return judge_phase_gait(actions, env, robots, order, steps, bar_falls, terrain, episodes)


def search(env, robots, start: tuple[int, ...], actions, steps: int, passes: int = 1, echo=print,
           progress=lambda xs, desc: xs, terrain: str = "flat", episodes=None, stats=None):
    """bipedq.robustness.phase_gait_search: coordinate descent over the 7 phases' actions from
    `start`: ((actions per phase), (full walks, mean distance m) on `robots`). The library's
    best_phase_gait is this search, one pass from the best constant, as bipedq evaluate runs it."""
    from bipedq.robustness import phase_gait_search
    return phase_gait_search(env, robots, start, actions, steps, passes, echo, progress, terrain, episodes, stats)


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

    from bipedq import envs
    from bipedq_core import profile as P

    from bipedq.robustness import best_family_constant
    family = envs.load_robot_family(args.family)
    env = envs.make_env(args.terrain)
    steps = envs.EPISODE_STEPS[args.terrain]
    if args.start is None:
        args.start = best_family_constant(args.terrain, family, steps)
    name = lambda acts: " ".join(P.ACTIONS_NAMES[a] for a in acts)  # noqa: E731
    selection = family.selection(args.selection)
    t0 = time.time()
    bar = lambda xs, desc: tqdm(xs, desc=desc, leave=False)  # noqa: E731
    stats = {"walks": 0}
    best, best_key = search(env, selection, (args.start,) * 7, args.actions, steps, args.passes,
                            echo=tqdm.write, progress=bar, terrain=args.terrain, stats=stats)
    print(f"chosen on {len(selection)} selection robots ({time.time() - t0:.0f} s, {stats['walks']} walks): {name(best)}, "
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
