"""Judging a table on held-out robots: seconds to walk one table and the constant-gait baseline on 50 robots of the bioloid family (target <= 10 s)."""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

TARGET_S = 10.0
ROBOTS = 50


def run(args) -> int:
    from bipedq import robustness
    from bipedq.evaluate import load_table, table_policy
    from bipedq.envs import load_robot_family
    from bipedq.training import RunConfig, train
    count = 10 if args.quick else ROBOTS
    with tempfile.TemporaryDirectory() as tmp:
        # a briefly trained table: most of its walks end early, some go the whole 300 phases
        train(RunConfig("daq", "flat", 100, 0, robots="bioloid", hyper={"decay_T": 12.0}),
              Path(tmp), progress=False, generation=1)
        table = load_table(tmp)
        robots = load_robot_family("bioloid").held_out(count)
        t0 = time.perf_counter()
        walks = robustness.walk_robots(table_policy(table), "table", "flat", robots, 300)
        wall = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = robustness.held_out(table, "flat", "bioloid", count)
        wall_all = time.perf_counter() - t0
    phases = sum(walks.steps)
    print(f"  one table on {count} held-out robots: {wall:.2f} s ({phases} phases walked, "
          f"{wall / max(phases, 1) * 1e3:.3f} ms per phase)")
    print(f"  with both constant-gait baselines and their searches (16 actions on the nominal "
          f"robot and on 10 selection robots): {wall_all:.2f} s")
    for line in result.lines()[1:]:
        print("  " + line)
    if count == ROBOTS:
        print(f"  target <= {TARGET_S:.0f} s for one table on {ROBOTS} robots: "
              f"{'met' if wall <= TARGET_S else 'NOT met'}")
    return 0
