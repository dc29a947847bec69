"""A short bipedq training under the learnability tool's trial levers (docs/sim2d.md, "Learnability").

  .venv/bin/python scripts/learnability_train.py --train daq|caq [--episodes 300 --seed 0
      --reward-lambda 0.1] [the levers of python -m sim2d.learnability: --lean-deg --damping ...]

prints one JSON line: the mean phases walked over the run's first and last 50 episodes and
their ratio. T is scaled as `bipedq report` does (300 per 2500 episodes). The run walks
sim2d.learnability.make_env(levers): the levers' RobotParams and GaitTable, passed to the env
(nothing is patched). Here rather than in sim2d, which never imports the learners.
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from bipedq.training import RunConfig, read_log, train
from bipedq_core.task import decay_T_for
from sim2d import learnability as LB


def train_figures(levers: LB.Levers, algo: str, episodes: int, seed: int,
                  reward_lambda: float) -> dict:
    """Mean phases walked over the first and last 50 episodes of a flat run under `levers`."""
    def env_factory(terrain, lam):
        return LB.make_env(levers, terrain, reward_lambda=lam)

    with tempfile.TemporaryDirectory() as tmp:
        cfg = RunConfig(algo=algo, terrain="flat", episodes=episodes, seed=seed,
                        reward_lambda=reward_lambda, hyper={"decay_T": decay_T_for(episodes)})
        train(cfg, Path(tmp), progress=False, env_factory=env_factory)
        steps = read_log(Path(tmp) / "log.csv")["steps"]
    first, last = float(steps[:50].mean()), float(steps[-50:].mean())
    return {"algo": algo, "seed": seed, "first50": first, "last50": last,
            "ratio": round(last / first, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    LB.add_lever_arguments(ap)
    ap.add_argument("--train", choices=("daq", "caq"), required=True, help="the learner")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reward-lambda", type=float, default=0.1)
    args = ap.parse_args(argv)
    print(json.dumps(train_figures(LB.levers_of(args), args.train, args.episodes, args.seed,
                                   args.reward_lambda)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
