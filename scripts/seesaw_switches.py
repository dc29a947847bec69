#!/usr/bin/env python3
"""What a KTL table could do over a robot family: every fixed seesaw stage -> policy switch
(a KTL table's greedy choice is one of them) over a seed's flat, uphill and downhill CAQ tables
and two constant gaits (SE_short, S_short), walked on that seed's selection robots and on the
held-out robots; prints each switch's crossings (docs/experiments/seesaw-counted-by-crossings.md).
The family version of bipedq.experiments.report.runs.fixed_switches, which walks the nominal
robot.

    .venv/bin/python scripts/seesaw_switches.py --runs runs/report-full-bioloid --seed 0 --count 50
"""
from __future__ import annotations

import argparse
import itertools
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="a report's runs (NAME/seedS/table.bin)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--count", type=int, default=50, help="selection and held-out robots each")
    ap.add_argument("--max-steps", type=int, default=None,
                    help="phases per walk (default: the seesaw episode's)")
    args = ap.parse_args()
    from bipedq.evaluate import walk
    from bipedq.learners import common
    from bipedq import envs
    from bipedq.learners.ktl import Experience, fixed_switch, load_experience
    from bipedq_core import profile as P
    names = ["flat", "uphill", "downhill", "SE_short", "S_short"]
    policies = [load_experience(args.runs / f"{e}_caq" / f"seed{args.seed}") for e in names[:3]]
    policies += [Experience.constant(P.ACTIONS_NAMES.index(a)) for a in names[3:]]
    family = envs.load_robot_family("bioloid")
    robots = {"selection": family.selection(args.count, args.seed), "held-out": family.held_out(args.count, 0)}
    env = envs.make_env("seesaw")
    print(f"rising / level / falling: crossings of {args.count} selection, {args.count} held-out robots")
    for switch in itertools.product(range(len(policies)), repeat=common.STAGES):
        policy = fixed_switch(policies, switch)
        crossings = [sum(walk(policy, env, "seesaw", 0, args.max_steps, robot=r).crossed for r in rs) for rs in robots.values()]
        print(f"{'/'.join(names[i] for i in switch):32s} {crossings[0]:3d} {crossings[1]:3d}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
