#!/usr/bin/env python3
"""The fine-tuning of scripts/learn_on_robot.py in the simulator alone, over more held-out
robots: the host-driven walk through the firmware is sim2d's episode step for step
(hil_tests/test_hil_learn_on_robot.py), so this measures the same learning, faster. With
--sim3d the robot is sim3d's nominal one instead (the firmware's run of it gave the same
log.csv and learned arrays, docs/experiments/fine-tuning-on-sim3d.md). table.bin is the last policy, as on a
robot, where no greedy evaluation comes free.

    .venv/bin/python scripts/learn_on_robot_sim.py --robots 10 --episodes 50 --out /tmp/lor_sim
    .venv/bin/python scripts/learn_on_robot_sim.py --sim3d --algos caq --init-runs runs/r11/blend/seed0 \
        --set beta_p=0.1 --set beta_n=-0.1 --out /tmp/lor_sim3d
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import learn_on_robot as lor


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10, help="the first N held-out family robots")
    ap.add_argument("--sim3d", action="store_true", help="sim3d's nominal robot instead")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--init-runs", default="runs/flat_{algo}")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--algos", nargs="+", default=["daq", "caq"], choices=["daq", "caq"])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    from bipedq.evaluate import evaluate_table
    from bipedq import envs
    from bipedq import training
    from bipedq.robot_train import init_settings
    from bipedq.tablefile import read_table_file
    robots = [None] if args.sim3d else envs.load_robot_family("bioloid").held_out(args.robots, 0)
    sim = "sim3d" if args.sim3d else "sim2d"
    overrides = {k: float(v) for k, v in (item.split("=", 1) for item in args.set)}
    results = []
    for algo in args.algos:
        init = lor.prepare_init(Path(args.init_runs.format(algo=algo)), args.out / f"init_{algo}")
        hyper, episodes = init_settings(init, algo)
        for i, robot in enumerate(robots):
            cfg = training.RunConfig(algo=algo, terrain="flat", episodes=args.episodes, seed=0,
                                    max_steps=lor.MAX_STEPS, hyper={**hyper, **overrides},
                                    init=str(init), episode_offset=episodes)
            out = args.out / f"{algo}_{i}"
            training.train(cfg, out, progress=False, generation=2, greedy_evals=False,
                          env_factory=lambda terrain, lam, r=robot: _one_robot_env(terrain, lam, r, sim))
            log = training.read_log(out / "log.csv")
            steps = [int(s) for s in log["steps"]]
            before = evaluate_table(read_table_file(init / "table.bin"), "flat", 0, lor.MAX_STEPS, robot=robot, sim=sim)
            after = evaluate_table(read_table_file(out / "table.bin"), "flat", 0, lor.MAX_STEPS, robot=robot, sim=sim)
            results.append({"algo": algo, "robot": "sim3d nominal" if args.sim3d else i, "steps": steps,
                            "full": sum(s >= lor.MAX_STEPS for s in steps), "steady_from": lor.steady_from(steps),
                            "before_m": round(before.distance_m, 4), "after_m": round(after.distance_m, 4),
                            "before_steps": before.steps, "after_steps": after.steps,
                            "last5_m": round(float(np.mean(log["distance_m"][-5:])), 4)})
            print(json.dumps({k: v for k, v in results[-1].items() if k != "steps"}), flush=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=1))
    for algo in args.algos:
        rs = [r for r in results if r["algo"] == algo]
        print(f"{algo}: greedy distance before {np.mean([r['before_m'] for r in rs]):.3f} m, after "
              f"{np.mean([r['after_m'] for r in rs]):.3f} m, last-5 {np.mean([r['last5_m'] for r in rs]):.3f} m, "
              f"steady full-length walks on {sum(r['steady_from'] is not None for r in rs)}/{len(rs)} robots")
    return 0


def _one_robot_env(terrain, reward_lambda, robot, sim="sim2d"):
    if sim == "sim3d":
        from bipedq import envs
        return envs.make_env(terrain, reward_lambda, sim="sim3d")
    import sim2d
    return sim2d.BioloidEnv(terrain=terrain, reward_lambda=reward_lambda, robot=robot)


if __name__ == "__main__":
    raise SystemExit(main())
