"""`python -m bipedq.experiments.push_reaction`: how much can feedback at the paper's granularity
(one paradigm action per gait phase) save after a push? An upper bound, by search.

Take the held-out pushed walks of a disturbance set (robot k of the family's held-out stream,
pushed by the set's held-out draw k) that an open-loop gait falls in. For each, try every
reaction the table could hold, with hindsight: one paradigm action held for the phases
push+d .. push+d+W-1 (d = 1: the first phase whose state can show the push; d = 0: the push's
own phase, whose action is chosen before the push, so no feedback can pick it), and every pair
of actions for the two phases after the push; the open-loop gait before and after. A walk is
saved when it then walks all its phases. No table can save a walk that no reaction saves, so
the share saved bounds what ZMP feedback with these actions can add (docs/experiments/
feedback-after-a-push.md).
"""
from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from bipedq import envs

WINDOWS = ((0, 1), (0, 4), (1, 1), (1, 2), (1, 4))    # (d, W): phases push+d .. push+d+W-1


def walk(env, gait: list[int], robot, episode, react=None, steps: int = 300) -> int:
    """Phases walked (negative: fell after that many) by `gait` (an action per gait phase) on
    `robot` pushed by `episode`, with react(step) -> an action or None (the gait's) overriding."""
    obs, info = env.reset(seed=0, options={"robot": robot, "disturbances": episode})
    if info["fallen"]:
        return 0
    zero = np.zeros(7)
    for k in range(steps):
        a = react(k) if react is not None else None
        obs, _, terminated, _, info = env.step({"action": gait[int(obs["phase"]) - 1] if a is None else a,
                                                "bias_cdeg": zero})
        if terminated:
            return k + 1 if info["crossed"] else -(k + 1)
    return steps


def saved_by(env, gait, robot, episode, reactions, steps: int) -> bool:
    return any(walk(env, gait, robot, episode, r, steps) >= steps for r in reactions)


def bound(gait: list[int], disturbances: str = "pushes", family: str = "bioloid", count: int = 50,
          scale: float = 1.0, sim: str = "sim2d", steps: int = 300, pairs: bool = True) -> dict:
    """{"walks", "fell", and per reaction kind the falls it saves}: the search above."""
    from sim2d.disturbances import load_disturbances
    env = envs.make_env("flat", sim=sim)
    fam = envs.load_robot_family(family)
    robots = fam.held_out(count, 0)
    draws = load_disturbances(disturbances).held_out(count, 0, sim)
    if scale != 1.0:
        draws = [d.at_impulse(d.pushes[0].impulse_Ns * scale) if d.pushes else d for d in draws]
    falls = [(r, d) for r, d in zip(robots, draws) if d.pushes and walk(env, gait, r, d, None, steps) < steps]
    out = {"walks": count, "fell": len(falls)}
    for d0, w in WINDOWS:
        out[f"one action, phases push+{d0}..push+{d0 + w - 1}"] = sum(
            saved_by(env, gait, r, d, [lambda k, a=a, p=d.pushes[0].step: a if p + d0 <= k < p + d0 + w else None
                                       for a in range(16)], steps) for r, d in falls)
    if pairs:
        out["any two actions, phases push+1 and push+2"] = sum(
            saved_by(env, gait, r, d, [lambda k, a=a, b=b, p=d.pushes[0].step: a if k == p + 1 else (b if k == p + 2 else None)
                                       for a, b in itertools.product(range(16), repeat=2)], steps) for r, d in falls)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bipedq.experiments.push_reaction",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--gait", default="1,13,0,14,14,14,14",
                    help="the open-loop gait, one action per phase (default: flat_caq_family_phases' prior)")
    ap.add_argument("--disturbances", default="pushes")
    ap.add_argument("--count", type=int, default=50, help="held-out robots, each with its pushed draw")
    ap.add_argument("--scale", type=float, default=1.0, help="every push's impulse times this")
    ap.add_argument("--sim", choices=envs.SIMS, default="sim2d")
    ap.add_argument("--steps", type=int, default=300, help="phases a walk must walk")
    ap.add_argument("--no-pairs", action="store_true", help="skip the 256 pairs per fall")
    args = ap.parse_args(argv)
    gait = [int(a) for a in args.gait.split(",")]
    if len(gait) == 1:
        gait *= 7
    t0 = time.perf_counter()
    out = bound(gait, args.disturbances, count=args.count, scale=args.scale, sim=args.sim, steps=args.steps,
                pairs=not args.no_pairs)
    print(f"{args.sim}, gait {','.join(map(str, gait))}, pushes x{args.scale:g}: the gait fell on "
          f"{out['fell']} of {out['walks']} pushed walks")
    for name, saved in out.items():
        if name not in ("walks", "fell"):
            print(f"  {name}: saves {saved} of {out['fell']} "
                  f"(at best {out['walks'] - out['fell'] + saved} of {out['walks']} survive)")
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
