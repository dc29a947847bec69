#!/usr/bin/env python3
"""How a flat table's greedy walk answers a trim: one bias added to every bias mean Bm of the
table (clipped to CAQ's +-bm_limit_cdeg), the shift that moves one paradigm action a share of
the way toward another's element angles (bipedq.training.priors.blend_bias), walked once on sim3d's
nominal robot or a held-out sim2d family robot (docs/experiments/fine-tuning-on-sim3d.md).

It asks whether a bias that walks the robot lies within what CAQ's bias may hold, and how
smoothly the walk changes with it: what on-robot fine-tuning of the bias has to climb.

    .venv/bin/python scripts/bias_landscape.py --run runs/r9/flat_caq/seed1 --sim3d
    .venv/bin/python scripts/bias_landscape.py --constant 14 --sim3d --shares 0.25 0.5 0.75 1
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from bipedq.training import priors
from bipedq.evaluate import constant_policy, walk
from bipedq.learners import common
from bipedq import envs
from bipedq.training import episode_loop
from bipedq import training
from bipedq.learners.caq import CAQConfig
from bipedq_core import profile as P


def run_learner(run: Path):
    """The run's policy, as --init loads it: a CAQ learner."""
    meta, _ = training.read_checkpoint(run / "checkpoint.npz")
    learner = training.make_learner(training.RunConfig(**meta["config"]))
    training.init_learner(learner, run)
    if not hasattr(learner, "bias_mean_cdeg"):
        raise SystemExit(f"{run}: not a CAQ run; a trim is a bias mean")
    return learner


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--run", type=Path, help="a CAQ run directory (its checkpoint.npz)")
    what.add_argument("--constant", type=int, metavar="A", help="paradigm action A held constant instead")
    ap.add_argument("--sim3d", action="store_true", help="sim3d's nominal robot (default: held-out sim2d robot --robot)")
    ap.add_argument("--robot", type=int, default=0, help="with sim2d: held-out family robot K (default 0)")
    ap.add_argument("--from-action", type=int, default=14, metavar="A",
                    help="the action the trims start from (default 14, SE_short: the family's prior)")
    ap.add_argument("--shares", type=float, nargs="+", default=[0.25, 0.5, 1.0])
    ap.add_argument("--phases", type=int, default=300)
    args = ap.parse_args()
    sim = "sim3d" if args.sim3d else "sim2d"
    robot = None if args.sim3d else envs.load_robot_family("bioloid").held_out(args.robot + 1, 0)[args.robot]
    env = envs.make_env("flat", sim=sim)
    learner = run_learner(args.run) if args.run else None
    limit = learner.config.bm_limit_cdeg if learner else CAQConfig.bm_limit_cdeg
    untrimmed = learner.bias_mean_cdeg.copy() if learner else None

    def walked(trim):
        """One greedy walk with `trim` added to every bias mean (clipped, as CAQ's Bm is)."""
        if learner is None:
            r = walk(constant_policy(args.constant, np.clip(trim, -limit, limit)), env, "flat", 0,
                     args.phases, robot=robot)
        else:
            np.clip(untrimmed + trim, -limit, limit, out=learner.bias_mean_cdeg)
            r = episode_loop.evaluate_greedy(env, learner, 0, 0, args.phases, robot=robot)
        return f"{r.steps:3d} phases {r.distance_m:6.2f} m"

    print(f"{args.run or P.ACTIONS_NAMES[args.constant]} on {'sim3d' if args.sim3d else f'held-out robot {args.robot}'}")
    print(f"  no trim: {walked(np.zeros(common.ELEMENTS))}", flush=True)
    for toward in range(common.ACTIONS):
        if toward == args.from_action:
            continue
        for share in args.shares:
            trim = np.clip(priors.blend_bias(args.from_action, toward, share), -limit, limit)
            print(f"  toward {P.ACTIONS_NAMES[toward]:9s} {share:4.2f}  trim {trim.astype(int).tolist()}: "
                  f"{walked(trim)}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
