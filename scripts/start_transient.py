"""Does a gentler gait start make the robot family walk? (issue 11, sim2d only)

On the bioloid family the open-loop gait falls in its start transient: a robot either falls
in the second gait cycle (phases 8-9) or walks all 300 phases. This walks the 16 paradigm
actions, each held constant, on the held-out robots (seed 0) under start variants a real gait
engine uses, each a sim2d.gait.GaitTable (its `start` cycles and `extra_settle_cycles`, which
only sim2d has; the firmware's gait is the default, `base`):

- settle: 2x and 4x the profile's settle_cycles in the stand pose before phase 1;
- ramp: the first one to three gait cycles with a shorter step and/or smaller lean
  (sim2d.gait.keyframes(GaitParams(...)) for those cycles' frames), then the gait's;
- start lean: phase 1's lean (GaitParams.start_lean_deg) smaller or larger;
- slow: more control cycles for phase 1 and/or the phases of the first gait cycle.

For each variant it prints the best constant action (most robots walking 300 phases, then mean
distance), its robots and mean distance, the same for SE_short, E_short and N_long, and how
many of the 16 constants walk the nominal robot (the learnability bar: a start that lets every
action walk makes the task no learning problem) and how many held-out robots some constant walks
(the bound for a policy that knew the robot), and the best constant's median fall phase.

Two checks of what a 'fall' there is: --sensitivity A (do robots' fates survive nudges no builder
could measure?) and --after-fall A (action A with the fall rule ignored: does the robot stay
upright?); --debounce K makes a fall need the rule on K control cycles in a row (or the torso
past 35 deg), an experiment on the firmware's rule, which sim2d shares.

    nice .venv/bin/python scripts/start_transient.py                 # all variants, ~45 min here
    nice .venv/bin/python scripts/start_transient.py --only base "ramp_step_1/3,2/3"
    nice .venv/bin/python scripts/start_transient.py --sensitivity 14  # do robots' fates hold?
    nice .venv/bin/python scripts/start_transient.py --after-fall 14   # is the fall a fall?
    nice .venv/bin/python scripts/start_transient.py --debounce 2 --only base
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import time

import numpy as np

from bipedq_core import profile as P
from bipedq_core import task
from sim2d import gait as G
from sim2d.env import BioloidEnv
from sim2d.family import load_family

BASE = G.GaitParams()
WATCH = {"SE_short": 14, "E_short": 0, "N_long": 5}


def frames(**changes) -> tuple[tuple[int, ...], ...]:
    """The 7 keyframes of the default gait parameters with `changes` (GaitParams fields)."""
    f, _ = G.keyframes(G.GaitParams(**{**BASE.__dict__, **changes}))
    return tuple(tuple(r) for r in f)


def ramp(steps=(), leans=()) -> tuple[G.StartCycle, ...]:
    """Start cycles with step length and lean scaled (fractions of the gait's) cycle by cycle."""
    n = max(len(steps), len(leans))
    steps = tuple(steps) + (1.0,) * (n - len(steps))
    leans = tuple(leans) + (1.0,) * (n - len(leans))
    return tuple(G.StartCycle(keyframes=frames(step_m=BASE.step_m * s, lean_deg=BASE.lean_deg * l,
                                               double_lean_deg=None))
                 for s, l in zip(steps, leans))


def slow(phase1: int, first: int | None = None) -> tuple[G.StartCycle, ...]:
    cycles = list(P.GAIT_PHASE_CYCLES)
    cycles[0] = phase1
    if first is not None:
        cycles[1:] = [first] * 6
    return (G.StartCycle(phase_cycles=tuple(cycles)),)


def variants() -> dict[str, G.GaitTable]:
    base = G.GaitTable.profile()
    settle = P.GAIT_SETTLE_CYCLES
    v = {"base": base,
         "settle_2x": base.replace(extra_settle_cycles=settle),
         "settle_4x": base.replace(extra_settle_cycles=3 * settle)}
    for name, kw in {
        "ramp_step_1/2": dict(steps=(0.5,)),
        "ramp_step_1/3,2/3": dict(steps=(1 / 3, 2 / 3)),
        "ramp_step_0,1/3,2/3": dict(steps=(0.0, 1 / 3, 2 / 3)),
        "ramp_lean_2/3": dict(leans=(2 / 3,)),
        "ramp_lean_4/3": dict(leans=(4 / 3,)),
        "ramp_both_1/3,2/3": dict(steps=(1 / 3, 2 / 3), leans=(2 / 3, 5 / 6)),
        "ramp_lean_1/4,1/2,3/4": dict(leans=(0.25, 0.5, 0.75)),
        "ramp_both_0,1/3,2/3": dict(steps=(0.0, 1 / 3, 2 / 3), leans=(0.25, 0.5, 0.75)),
    }.items():
        v[name] = base.replace(start=ramp(**kw))
    for lean in (1.5, 2.0, 3.0, 3.5, 4.5):
        v[f"start_lean_{lean:g}"] = base.replace(keyframes=frames(start_lean_deg=lean))
    v["slow_phase1_40"] = base.replace(start=slow(40))
    v["slow_phase1_60"] = base.replace(start=slow(60))
    v["slow_first_cycle_15"] = base.replace(start=slow(20, 15))
    v["slow_phase1_40_first_20"] = base.replace(start=slow(40, 20))
    return v


class DebouncedEnv(BioloidEnv):
    """BioloidEnv whose fall rule must fire on `debounce` control cycles in a row (or the
    torso tilt past the rule's 35 degrees) before the walk ends: what if a one-cycle unloading
    of both soles were not a fall? (An experiment on the rule, which is the firmware's.)"""

    def __init__(self, *args, debounce: int = 2, **kw):
        super().__init__(*args, **kw)
        self.debounce = debounce

    def step(self, action):
        import math

        from sim2d.env import reward_eq9
        from sim2d.model import control_cycle, fallen_by_registers
        a, bias = self._parse_action(action)
        phase = self.clock.phase
        _, phase_cycles, start = self.gait.cycle(self._steps)
        self.clock.phase_cycles = phase_cycles
        goals = self._goals(phase, a, bias, start)
        self._steps += 1
        run, down = 0, False
        for _ in range(phase_cycles[phase - 1]):
            registers = control_cycle(self.model, goals)
            self.clock.tick()
            run = run + 1 if fallen_by_registers(*registers) else 0
            tilt = max(abs(math.degrees(x)) for x in self.model.torso_pitch_roll_rad())
            if run >= self.debounce or tilt > P.STATE_FALL_TILT_CDEG / 100:
                down = True
                break
        self._perceive(registers)
        self._fallen = down
        reward = reward_eq9(self.perception, phase, self.reward_lambda)
        return self._obs(), reward, down, False, self._info()


def walk(env, action: int, robot, max_steps: int) -> tuple[int, float]:
    """(phases walked, distance m) of `action` held constant, zero bias."""
    env.reset(seed=0, options=None if robot is None else {"robot": robot})
    env_action = {"action": action, "bias_cdeg": np.zeros(len(P.ELEMENTS_NAMES))}
    steps, info = 0, {"distance_m": 0.0}
    while steps < max_steps:
        _, _, ended, _, info = env.step(env_action)
        steps += 1
        if ended:
            break
    return steps, float(info["distance_m"])


def measure(job):
    """One (variant, action) on the held-out robots and on the nominal robot."""
    name, table, action, count, seed, max_steps, family, debounce = job
    env = BioloidEnv("flat", gait=table) if debounce <= 1 else DebouncedEnv("flat", gait=table, debounce=debounce)
    robots = load_family(family).held_out(count, seed)
    walks = [walk(env, action, r, max_steps) for r in robots]
    nominal = walk(env, action, None, max_steps)
    return name, action, walks, nominal


def run(jobs, workers: int):
    if workers <= 1:
        return [measure(j) for j in jobs]
    # one extra process: the worker takes every other job, this process the rest
    with mp.get_context("fork").Pool(workers - 1) as pool:
        theirs = pool.map_async(measure, jobs[1::2], chunksize=1)
        mine = [measure(j) for j in jobs[0::2]]
        out = theirs.get()
    return mine + out


NUDGES = {"torso mass x1.002": ("torso.mass_kg", lambda v: v * 1.002),
          "torso mass x0.998": ("torso.mass_kg", lambda v: v * 0.998),
          "floor bumps_seed + 1": ("floor.bumps_seed", lambda v: v + 1)}


def sensitivity(action: int, count: int, seed: int, family: str, max_steps: int) -> None:
    """Does a robot's fate follow from its parameters? `action` on the base gait on each
    held-out robot and on the same robot nudged by an amount no builder could measure."""
    env = BioloidEnv("flat")
    robots = load_family(family).held_out(count, seed)
    walked = [walk(env, action, r, max_steps)[0] >= max_steps for r in robots]
    print(f"{P.ACTIONS_NAMES[action]} on the base gait: {sum(walked)}/{count} walk {max_steps} phases")
    for name, (path, f) in NUDGES.items():
        nudged = [walk(env, action, r.replace(path, f(r.get(path))), max_steps)[0] >= max_steps
                  for r in robots]
        flips = sum(a != b for a, b in zip(walked, nudged))
        print(f"  {name:<22} {sum(nudged):>2}/{count} walk; {flips} robots change fate", flush=True)


def after_fall(action: int, count: int, seed: int, family: str, max_steps: int) -> None:
    """What the fall rule calls a fall: walk `action` on the base gait on each held-out robot
    with the rule ignored (the clock and goals as the env runs them) and print, for the robots
    that 'fall', when and for how many control cycles the rule fires and whether the torso ever
    tilts past the rule's own 35 degrees (a robot on the floor)."""
    import math

    from sim2d.model import control_cycle, fallen_by_registers
    tilt_limit = P.STATE_FALL_TILT_CDEG / 100
    env = BioloidEnv("flat")
    robots = load_family(family).held_out(count, seed)
    falls = down = 0
    for i, robot in enumerate(robots):
        steps, _ = walk(env, action, robot, max_steps)
        if steps >= max_steps:
            continue
        falls += 1
        env.reset(seed=0, options={"robot": robot})
        fired, longest, run, first, tilted, step = 0, 0, 0, None, None, 0
        for step in range(max_steps):
            phase = env.clock.phase
            goals = env._goals(phase, action, (0,) * len(P.ELEMENTS_NAMES))
            for _ in range(env.gait.phase_cycles[phase - 1]):
                registers = control_cycle(env.model, goals)
                env.clock.tick()
                if fallen_by_registers(*registers):
                    fired, run = fired + 1, run + 1
                    first = step + 1 if first is None else first
                    longest = max(longest, run)
                else:
                    run = 0
                pitch, roll = env.model.torso_pitch_roll_rad()
                if max(abs(math.degrees(pitch)), abs(math.degrees(roll))) > tilt_limit:
                    tilted = step + 1
                    break
            if tilted:
                break
        down += tilted is not None
        print(f"  robot {i:2d}: rule fires at phase {first}, {fired} cycles in all (longest run "
              f"{longest}); {'torso past 35 deg at phase ' + str(tilted) if tilted else f'upright through {max_steps} phases'}"
              f", {env.model.distance_m:.2f} m", flush=True)
    print(f"{P.ACTIONS_NAMES[action]}: {falls}/{count} robots 'fall'; {down} of them end with the torso past "
          f"35 deg when the gait walks on, {falls - down} stay upright through {max_steps} phases")


def train_daq(episodes: int, debounce: int, out: str, count: int, seed: int, family: str,
              max_steps: int) -> None:
    """One short DAQ run over the family as configs/flat_daq_family.toml (SE_short prior,
    alpha 0.1, decay_T scaled 300 per 2500 episodes) on DebouncedEnv, judged on the held-out
    robots on the same env beside SE_short held constant."""
    from bipedq.evaluate import load_table, table_policy
    from bipedq import training
    cfg = training.RunConfig(algo="daq", terrain="flat", episodes=episodes, seed=0,
                            robots=family, hyper={"alpha": 0.1, "prior_action": 14,
                                                  "decay_T": 300.0 * episodes / 2500})
    factory = lambda terrain, lam: DebouncedEnv(terrain, reward_lambda=lam, robots=family,  # noqa: E731
                                                debounce=debounce)
    training.train(cfg, out, progress=False, env_factory=factory)
    table = load_table(out)
    env = DebouncedEnv("flat", debounce=debounce)
    robots = load_family(family).held_out(count, seed)
    policy = table_policy(table)
    rows = {"DAQ table": [], "SE_short": []}
    for r in robots:
        obs, _ = env.reset(seed=0, options={"robot": r})
        steps, info = 0, {"distance_m": 0.0}
        while steps < max_steps:
            _, action = policy(obs)
            obs, _, ended, _, info = env.step(action)
            steps += 1
            if ended:
                break
        rows["DAQ table"].append((steps, float(info["distance_m"])))
        rows["SE_short"].append(walk(env, 14, r, max_steps))
    for name, w in rows.items():
        full, mean = summary(w, max_steps)
        print(f"{name:<10} (debounce {debounce}, {episodes} episodes): {full}/{count} walk {max_steps} "
              f"phases, mean {mean:.2f} m", flush=True)


def summary(walks, max_steps):
    full = sum(s >= max_steps for s, _ in walks)
    return full, float(np.mean([d for _, d in walks]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="bioloid")
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0, help="held-out stream seed")
    ap.add_argument("--workers", type=int, default=2, help="processes, this one included (max 2)")
    ap.add_argument("--only", nargs="*", help="variant names (default all)")
    ap.add_argument("--sensitivity", type=int, metavar="ACTION",
                    help="instead: ACTION on the base gait, each robot also nudged (fate flips)")
    ap.add_argument("--debounce", type=int, default=1, metavar="K",
                    help="a fall needs the rule to fire K control cycles in a row (default 1: the "
                         "firmware's rule) or the torso past 35 deg")
    ap.add_argument("--after-fall", type=int, metavar="ACTION",
                    help="instead: ACTION on the base gait with the fall rule ignored (is it a fall?)")
    ap.add_argument("--train-daq", type=int, metavar="EPISODES",
                    help="instead: a short DAQ run over the family on the --debounce env, judged "
                         "on the held-out robots (--out DIR)")
    ap.add_argument("--out", default="runs/start_transient_daq")
    args = ap.parse_args(argv)
    max_steps = task.EPISODE_STEPS["flat"]
    if args.train_daq is not None:
        train_daq(args.train_daq, args.debounce, args.out, args.robots, args.seed, args.family, max_steps)
        return 0
    if args.after_fall is not None:
        after_fall(args.after_fall, args.robots, args.seed, args.family, max_steps)
        return 0
    if args.sensitivity is not None:
        sensitivity(args.sensitivity, args.robots, args.seed, args.family, max_steps)
        return 0
    table = variants()
    names = args.only or list(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        raise SystemExit(f"unknown variant(s) {unknown}; known: {list(table)}")
    print(f"{args.robots} held-out robots of {args.family!r} (seed {args.seed}), flat, {max_steps} phases, "
          "16 constant actions per variant" + (f"; a fall: {args.debounce} cycles in a row" if args.debounce > 1 else ""))
    print(f"{'variant':<26} {'best constant':<14} {'robots':>6} {'mean m':>7}   "
          + "   ".join(f"{k:>12}" for k in WATCH) + "   nominal walks   some constant walks   best's median fall phase")
    for name in names:
        t0 = time.time()
        jobs = [(name, table[name], a, args.robots, args.seed, max_steps, args.family, args.debounce)
                for a in range(len(P.ACTIONS_NAMES))]
        res = sorted(run(jobs, min(2, args.workers)), key=lambda r: r[1])
        scores = {a: summary(w, max_steps) for _, a, w, _ in res}
        nominal_walks = sum(n[0] >= max_steps for _, _, _, n in res)
        some = sum(any(w[k][0] >= max_steps for _, _, w, _ in res) for k in range(args.robots))
        best = max(scores, key=lambda a: (scores[a][0], scores[a][1], -a))
        falls = sorted(w[0] for w in res[best][2] if w[0] < max_steps)
        fall_at = f"{falls[len(falls) // 2]:>3}" if falls else "  -"
        watch = "   ".join(f"{scores[a][0]:>2}/{args.robots} {scores[a][1]:.2f}m" for a in WATCH.values())
        print(f"{name:<26} {P.ACTIONS_NAMES[best]:<14} {scores[best][0]:>3}/{args.robots} "
              f"{scores[best][1]:>6.2f}   {watch}   {nominal_walks:>2}/16   {some:>2}/{args.robots}   {fall_at}"
              f"   ({time.time() - t0:.0f} s)",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
