#!/usr/bin/env python3
"""Which held-out robots a table or a constant gait loses on flat ground, and which of the
family's ranges those robots lean on (docs/experiments/which-robots-the-tables-lose.md,
docs/experiments/bias-prior-blend.md).

Every policy walks the same held-out robots. Then, for each policy:
- how many robots it walks the whole episode;
- z of every family range among the robots it loses: (losers' mean - all robots' mean) /
  (sd / sqrt(losers)), listed where |z| > 2.

It also lists the robots that no constant walks, and, with --blend A B, action A held
constant with a bias moving it each share of the way toward action B's element angles.

    .venv/bin/python scripts/which_robots_fall.py --count 200 --constants 0 2 3 5 12 13 14 \\
        --tables runs/r9/flat_caq/seed0 runs/r9/flat_daq/seed0 --blend 14 12
"""
from __future__ import annotations

import argparse

import numpy as np


def range_value(robot, path: str) -> float:
    """A family range's value on one robot (sim2d.RobotParams.get): the mean where it is one
    value per servo or per sensor."""
    v = robot.get(path)
    return float(np.mean(v)) if isinstance(v, (list, tuple)) else float(v)


def leanings(robots, lost: np.ndarray, paths: list[str]) -> list[tuple[str, float, float, float]]:
    """(range, z, losers' mean, all robots' mean) for each range with |z| > 2, largest first."""
    out = []
    for path in paths:
        v = np.array([range_value(r, path) for r in robots])
        if v.std() == 0 or not lost.any():
            continue
        z = (v[lost].mean() - v.mean()) / (v.std() / np.sqrt(lost.sum()))
        if abs(z) > 2:
            out.append((path, float(z), float(v[lost].mean()), float(v.mean())))
    return sorted(out, key=lambda row: -abs(row[1]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=200, help="held-out robots (the family's held-out stream)")
    ap.add_argument("--family", default="bioloid")
    ap.add_argument("--tables", nargs="*", default=[], metavar="DIR", help="run directories or table.bin files")
    ap.add_argument("--constants", nargs="*", type=int, default=[12, 14], metavar="ACTION")
    ap.add_argument("--blend", nargs=2, type=int, metavar=("A", "B"),
                    help="also A held constant, biased 0.25, 0.5 and 0.75 of the way toward B")
    args = ap.parse_args()

    from tqdm import tqdm

    from bipedq.evaluate import constant_policy, load_table, table_policy, walk
    from bipedq import envs
    from bipedq.training.priors import BLEND_SHARES, blend_bias
    from bipedq_core import profile as P
    from bipedq_core.task import EPISODE_STEPS
    family = envs.load_robot_family(args.family)
    robots = family.held_out(args.count)
    env = envs.make_env("flat")
    steps = EPISODE_STEPS["flat"]
    policies = {d: table_policy(load_table(d)) for d in args.tables}
    policies.update({f"constant {P.ACTIONS_NAMES[a]}": constant_policy(a) for a in args.constants})
    if args.blend:
        a, b = args.blend
        for share in BLEND_SHARES:
            bias = blend_bias(a, b, share)
            policies[f"{P.ACTIONS_NAMES[a]} {share:g} toward {P.ACTIONS_NAMES[b]} {bias}"] = constant_policy(a, bias)

    walked = {name: [] for name in policies}       # per policy: (full, distance m) per robot
    for robot in tqdm(robots, unit="robot", desc="held-out robots"):
        for name, policy in policies.items():
            r = walk(policy, env, "flat", 0, steps, robot=robot)
            walked[name].append((r.steps >= steps, r.distance_m))

    paths = [r.path for r in family.ranges]
    for name, rows in walked.items():
        full = np.array([f for f, _ in rows])
        print(f"{name}: {full.sum()}/{len(robots)} full, mean {np.mean([d for _, d in rows]):.3f} m")
        for path, z, lost_mean, mean in leanings(robots, ~full, paths):
            print(f"    lost robots lean on {path}: z = {z:+.1f} (losers {lost_mean:.4g}, all {mean:.4g})")
    constants = [n for n in walked if n.startswith("constant ")]
    if constants:
        none = [k for k in range(len(robots)) if not any(walked[n][k][0] for n in constants)]
        print(f"robots no constant of {', '.join(c.split()[1] for c in constants)} walks: {none or 'none'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
