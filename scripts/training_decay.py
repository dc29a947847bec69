"""Why DAQ's greedy table gets worse the longer it trains over the bioloid family, and what a
prior margin does about it (configs/flat_daq_family.toml: alpha 0.1, a gait prior at -2.6; the
prior is --prior, default 14 = SE_short, the config's; the run's margin is --margin alone,
whatever the config's prior_margin (0.3), so step 1 is the paper's argmax: DAQConfig.prior_margin).
Its figures (seed 0, prior 14, robot-seed 1) are in docs/experiments/prior-margin.md.

What it measures, for one seed (default 0), on --robots (default 50) robots of the family's
held-out stream with robot-seed 1 (a diagnosis set: `bipedq evaluate`'s held-out set is
robot-seed 0, left for judging fixes; training never draws from either):

1. DAQ trained exactly as `bipedq train --config configs/flat_daq_family.toml` trains it (the
   same env seeds and random streams; decay_T 300 whatever --episodes, so the first N episodes
   of the 2500-episode schedule), keeping the Q table every --snap-every (100) episodes;
2. the greedy policy of some of those tables walked on those robots, beside SE_short held
   constant (the prior), and how many visited (phase, state) rows' greedy action left the prior;
3. each of the most visited changed rows added alone to the prior policy ("does this change
   hurt?"), with the Monte Carlo discounted return-to-go G_t (gamma 0.9, Eq. 9 reward with
   lambda 0.1: what Q-learning maximises) of the prior, the learned table and each single
   change: the learned changes lower G_t, so the reward and gamma prefer the prior and the
   learner misjudges;
4. the Q values of the most visited changed row over the run: its greedy action wanders among
   near-tied actions 0.1-0.3 above a prior entry that is no longer updated;
5. with --margin M (default 0.3) the same run where the greedy action (while training, in the
   bootstrap of Eq. 5, and in the table) stays the prior unless another action's Q exceeds the
   prior's by more than M; its greedy policy walked on the same robots.

    .venv/bin/python scripts/training_decay.py [--episodes 800] [--seed 0] [--prior 14]
        [--margin 0.3] [--skip-margin] [--rows 4] [--robots 50] [--snap-every 100]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from bipedq.learners import common
from bipedq.training import episode_loop
from bipedq import envs
from bipedq.learners.daq import DAQ, with_prior_margin
from bipedq.training import HYPER_CLASSES, RunConfig, load_config_file
from bipedq_core.task import EPISODE_STEPS

CONFIG = "configs/flat_daq_family.toml"      # in the checkout, wherever the script is run from
CHECKOUT = Path(__file__).resolve().parents[1]
GAMMA_MC, LAMBDA_MC = 0.9, 0.1


class CountingDAQ(DAQ):
    """DAQ as bipedq train runs it (bit-identical), counting each entry's updates in `visits`."""

    def __init__(self, config):
        super().__init__(config)
        self.visits = np.zeros(self.q.shape, np.int64)

    def learn(self, obs, decision, reward, next_obs, terminal):
        self.visits[int(obs["phase"]) - 1, int(obs["state"]), decision.choice] += 1
        super().learn(obs, decision, reward, next_obs, terminal)


def train(episodes: int, seed: int, margin: float, prior_action: int, snap_every: int = 100):
    """{episode: greedy table [7, 82] of actions}, {episode: Q}, {episode: visits}."""
    data = load_config_file(CHECKOUT / CONFIG)
    hyper = dict(data.pop("hyper", {}))
    data.update(episodes=episodes, seed=seed)
    hyper["prior_action"] = prior_action
    hyper["prior_margin"] = margin      # 0: the paper's argmax (the config says 0.3)
    cfg = RunConfig(**data, hyper=hyper).validate()
    config = HYPER_CLASSES[cfg.algo](**cfg.hyper)
    learner = CountingDAQ(config)
    prior = int(config.prior_action)
    visits = learner.visits
    env = envs.make_env(cfg.terrain, cfg.reward_lambda, robots=cfg.robots)
    tables, qs, vs, steps = {}, {}, {}, []
    t0 = time.time()
    for e in range(episodes):
        steps.append(episode_loop.run_episode(env, learner, e, cfg.seed, cfg.steps_per_episode).steps)
        if (e + 1) % snap_every == 0:
            q = with_prior_margin(learner.q, config)
            tables[e + 1], qs[e + 1], vs[e + 1] = q.argmax(-1), learner.q.copy(), visits.copy()
            print(f"  episode {e + 1}: training episodes' mean phases (last {snap_every}) "
                  f"{np.mean(steps[-snap_every:]):.0f}  ({time.time() - t0:.0f} s)", flush=True)
    return prior, tables, qs, vs


def walks(table, robots, env, max_steps: int = EPISODE_STEPS["flat"]):
    """(full, mean steps, mean distance, falls, mean non-fall reward, mean G_t) of a table
    [7, 82] of actions walked greedily on `robots`, max_steps phases (the flat episode)."""
    zero = np.zeros(common.ELEMENTS)
    full, steps, dist, falls, rew, G_all = 0, [], [], 0, [], []
    for robot in robots:
        obs, _ = envs.reset(env, 0, robot)
        rs, fallen = [], False
        for _ in range(max_steps):
            a = int(table[int(obs["phase"]) - 1, int(obs["state"])])
            obs, r, term, _, info = env.step({"action": a, "bias_cdeg": zero})
            rs.append(r)
            if term:
                fallen = bool(info["fallen"])
                break
        steps.append(len(rs))
        dist.append(info["distance_m"])
        full += len(rs) >= max_steps
        falls += fallen
        rew.extend(rs[:-1] if fallen else rs)
        acc, G = 0.0, []
        for r in reversed(rs):
            acc = r + GAMMA_MC * acc
            G.append(acc)
        G_all.extend(G)
    return full, np.mean(steps), np.mean(dist), falls, np.mean(rew), np.mean(G_all)


def line(name, w, n):
    return (f"  {name:<34} full {w[0]:2d}/{n}  phases {w[1]:5.1f}  distance {w[2]:.2f} m  "
            f"falls {w[3]:2d}  mean non-fall reward {w[4]:.3f}  mean G_t {w[5]:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=800)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--prior", type=int, default=14, help="the gait prior (paradigm action)")
    ap.add_argument("--margin", type=float, default=0.3)
    ap.add_argument("--skip-margin", action="store_true")
    ap.add_argument("--rows", type=int, default=4, help="changed rows to add one at a time")
    ap.add_argument("--robots", type=int, default=50, help="diagnosis robots (held-out stream, robot-seed 1)")
    ap.add_argument("--snap-every", type=int, default=100, metavar="N",
                    help="keep the Q table every N episodes (at most --episodes)")
    args = ap.parse_args()
    if not 1 <= args.snap_every <= args.episodes:
        ap.error(f"--snap-every must be within 1..--episodes ({args.episodes}), got {args.snap_every}")
    family = envs.load_robot_family("bioloid")
    robots = family.held_out(args.robots, 1)
    env = envs.make_env("flat", LAMBDA_MC)
    n = len(robots)

    print(f"1. DAQ, {CONFIG} with prior_action {args.prior}, seed {args.seed}, {args.episodes} "
          "episodes (decay_T 300)")
    prior, tables, qs, vs = train(args.episodes, args.seed, 0.0, args.prior, args.snap_every)
    base = np.full((common.PHASES, common.STATES), prior)
    print(f"2. greedy tables on {n} held-out robots (robot-seed 1), beside the prior held constant")
    print(line(f"constant {prior} (the prior)", walks(base, robots, env), n))
    last = max(tables)
    mid = min(tables, key=lambda k: abs(k - last / 2))
    for e in sorted({mid, last}):
        t, v = tables[e], vs[e].sum(-1)
        changed = int(((t != prior) & (v > 0)).sum())
        print(line(f"learned, episode {e} ({changed} rows changed)", walks(t, robots, env), n))

    print(f"3. the {args.rows} most visited rows whose greedy action left the prior at episode "
          f"{last}, each alone on top of the prior")
    q, v = qs[last], vs[last]
    rows = [tuple(x) for x in np.argwhere((tables[last] != prior) & (v.sum(-1) > 0))]
    rows.sort(key=lambda r: -v[r].sum())
    for r in rows[:args.rows]:
        t = base.copy()
        t[r] = tables[last][r]
        print(line(f"phase {r[0] + 1} state {r[1]}: {prior} -> {t[r]}", walks(t, robots, env), n))
        print(f"      Q there: {q[r][t[r]]:.2f} (visits {v[r][t[r]]}) against the prior's "
              f"{q[r][prior]:.2f} (visits {v[r][prior]})")

    if rows:
        r = rows[0]
        print(f"4. Q of phase {r[0] + 1} state {r[1]} over the run (top 3 actions, the prior)")
        for e in sorted(qs):
            qe, ve = qs[e][r], vs[e][r]
            top = np.argsort(-qe)[:3]
            print(f"  episode {e:5d}: " + "  ".join(f"a{a} {qe[a]:.2f} (n {ve[a]})" for a in top)
                  + f"   prior {qe[prior]:.2f} (n {ve[prior]})")

    if not args.skip_margin:
        print(f"5. the same run with a prior margin of {args.margin}")
        _, mt, _, mv = train(args.episodes, args.seed, args.margin, args.prior, args.snap_every)
        for e in sorted({mid, last}):
            changed = int(((mt[e] != prior) & (mv[e].sum(-1) > 0)).sum())
            print(line(f"margin {args.margin}, episode {e} ({changed} changed)", walks(mt[e], robots, env), n))


if __name__ == "__main__":
    main()
