"""The CAQ experiments of docs/experiments/where-caq-loses-to-daq.md, reproducible.

  .venv/bin/python scripts/caq_variants.py train VARIANT --seed S --episodes N --out DIR
  .venv/bin/python scripts/caq_variants.py bias-sweep DIR        # a trained flat table.bin

`train` runs `bipedq train --algo caq --terrain flat` with one change to the bias layer (or
none: `printed`), T scaled to the run as `bipedq report` does, and prints the mean steps of the
first and the last tenth. `bias-sweep` holds a table and walks it with a constant bias on one
element, then with Gaussian noise on all seven: what the bias can change on sim2d.

These variants are experiments, not learners: bipedq.learners.caq is the paper's CAQ. A run's
checkpoint does not record its variant (it reads as a CAQ run): keep variant runs in their own
directories, away from `bipedq report`'s.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from bipedq_core import profile as P
from bipedq_core import task
from bipedq.learners import caq
from bipedq import envs
from bipedq import training
from bipedq.learners.common import ELEMENTS, Decision, choose

DIRECTIONS = np.array(P.ACTIONS_DELTA_CDEG, dtype=float)
DIRECTIONS /= np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)


class AlongActionCAQ(caq.CAQ):
    """B = Bm + b*u_a, b ~ N(0, Bv): the bias varies along the action's own direction (Fig. 6's
    "bounds of one direction"), one Gaussian per step instead of seven. A B past the bias limit
    is scaled back along its line (not clipped per element, which would take it off the line:
    with sim2d's both-planes foot boards, 101 of 1361 steps of a 5-episode run went past it)."""

    def act(self, obs, episode, rng, greedy_only=False):
        if greedy_only:
            return super().act(obs, episode, rng, True)
        phase, state = int(obs["phase"]), int(obs["state"])
        a, explored = choose(self.q[phase - 1, state], episode, self.config.decay_T, rng)
        spread_cdeg = 100.0 * math.sqrt(self.bias_var_deg2[phase - 1, a, 0])   # Bv is deg^2
        bias = self.bias_mean_cdeg[phase - 1, a] + rng.normal_elements()[0] * spread_cdeg * DIRECTIONS[a]
        largest_cdeg = np.abs(bias).max()
        if largest_cdeg > self.config.bm_limit_cdeg:
            bias *= self.config.bm_limit_cdeg / largest_cdeg
        return Decision({"action": a, "bias_cdeg": bias}, explored, a, bias)


class QuieterCAQ(caq.CAQ):
    """Per element as printed, with the spread divided by sqrt(7): AlongActionCAQ's noise power."""

    def act(self, obs, episode, rng, greedy_only=False):
        d = super().act(obs, episode, rng, greedy_only)
        if not greedy_only:
            bm = self.bias_mean_cdeg[int(obs["phase"]) - 1, d.choice]
            d.bias_cdeg[:] = bm + (d.bias_cdeg - bm) / math.sqrt(ELEMENTS)
        return d


class FixedMeanCAQ(caq.CAQ):
    """Eq. 6 off: Bm stays 0; Q (Eq. 1) and Bv (Eq. 8) as printed."""

    def learn(self, obs, decision, reward, next_obs, terminal):
        keep = self.bias_mean_cdeg[int(obs["phase"]) - 1, decision.choice].copy()
        super().learn(obs, decision, reward, next_obs, terminal)
        self.bias_mean_cdeg[int(obs["phase"]) - 1, decision.choice] = keep


class NoFallMeanCAQ(caq.CAQ):
    """Eq. 6 skipped on the step that falls: that dQ judges the state, not the sampled bias."""

    def learn(self, obs, decision, reward, next_obs, terminal):
        keep = self.bias_mean_cdeg[int(obs["phase"]) - 1, decision.choice].copy()
        super().learn(obs, decision, reward, next_obs, terminal)
        if int(next_obs["state"]) == P.STATE_FALLEN_STATE:
            self.bias_mean_cdeg[int(obs["phase"]) - 1, decision.choice] = keep


VARIANTS = {"printed": caq.CAQ, "along-action": AlongActionCAQ, "quieter": QuieterCAQ,
            "fixed-mean": FixedMeanCAQ, "no-fall-mean": NoFallMeanCAQ}


def train_variant(variant: str, seed: int, episodes: int, out: Path) -> tuple[float, float]:
    """(first tenth, last tenth) mean steps of a flat CAQ run with the variant's learner."""
    cfg = training.RunConfig(algo="caq", terrain="flat", episodes=episodes, seed=seed,
                            hyper={"decay_T": task.decay_T_for(episodes)})
    training.train(cfg, out, progress=False,
                  learner_factory=lambda c: VARIANTS[variant](training.HYPER_CLASSES["caq"](**c.hyper)))
    steps = training.read_log(out / "log.csv")["steps"]
    tenth = max(1, episodes // 10)
    return float(steps[:tenth].mean()), float(steps[-tenth:].mean())


def walk_with_bias(table, env, extra_bias, noise_cdeg: float, episodes: int,
                   max_steps: int = task.EPISODE_STEPS["flat"]) -> tuple[float, float, float]:
    """Mean (steps, distance m, reward per phase) of the table's greedy walk (up to max_steps
    phases) with a constant extra bias and Gaussian noise (cdeg, per element) on top of its
    bias mean."""
    from bipedq.evaluate import greedy_env_action
    out = []
    for k in range(episodes):
        rng = np.random.default_rng(k)
        obs, info = env.reset(seed=1000 + k)
        steps, total = 0, 0.0
        while steps < max_steps:
            _, action = greedy_env_action(table, obs)
            bias = action["bias_cdeg"] + extra_bias + noise_cdeg * rng.standard_normal(ELEMENTS)
            action["bias_cdeg"] = np.clip(bias, -300, 300)
            obs, reward, terminated, _, info = env.step(action)
            steps, total = steps + 1, total + reward
            if terminated:
                break
        out.append((steps, info["distance_m"], total / steps))
    return tuple(np.mean(out, axis=0))


def bias_sweep(directory: Path, max_steps: int = task.EPISODE_STEPS["flat"]) -> None:
    from bipedq.evaluate import load_table
    table, env = load_table(directory), envs.make_env("flat")
    print("constant bias on one element (3 episodes each): steps, distance m, reward per phase")
    for e, name in enumerate(P.ELEMENTS_NAMES):
        for cdeg in (-200, -100, 100, 200):
            extra = np.zeros(ELEMENTS)
            extra[e] = cdeg
            print(f"  {name:10} {cdeg:+5d} cdeg: %4.0f  %.2f  %.3f" % walk_with_bias(table, env, extra, 0.0, 3, max_steps))
    print("Gaussian noise on all seven elements (6 episodes each)")
    for noise in (0, 10, 20, 30, 50, 70, 100, 150):
        print(f"  spread {noise:3d} cdeg: %4.0f  %.2f  %.3f" % walk_with_bias(table, env, np.zeros(ELEMENTS), noise, 6,
                                                                           max_steps))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train flat CAQ with one bias-layer variant")
    t.add_argument("variant", choices=sorted(VARIANTS))
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--episodes", type=int, default=2500)
    t.add_argument("--out", type=Path, required=True)
    s = sub.add_parser("bias-sweep", help="walk a trained flat table with constant biases and noise")
    s.add_argument("dir", type=Path)
    s.add_argument("--max-steps", type=int, default=task.EPISODE_STEPS["flat"],
                   help="phases per walk (default: the flat episode's)")
    args = ap.parse_args(argv)
    if args.cmd == "train":
        first, last = train_variant(args.variant, args.seed, args.episodes, args.out)
        print(f"{args.variant} seed {args.seed}, {args.episodes} episodes: mean steps, first tenth "
              f"{first:.0f}, last tenth {last:.0f}")
    else:
        bias_sweep(args.dir, args.max_steps)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
