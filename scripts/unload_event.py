"""What are the 'falls' of a constant gait on the robot family: a robot on the floor, or one
control cycle in which both soles read under the fall rule's min_support_load (2 N), after
which the robot walks on upright? (measurement only: docs/experiments/both-planes-foot-loads.md)

This script looks at the cycles on which the rule fires and at what in sim2d causes them. Each
setting below is a parameter of the model: a sim2d.PhysicsSettings the env builds its models
with, or a RobotParams field. Nothing in sim2d is patched: the walk with the rule ignored runs
the env's model cycle by cycle (sim2d.model.control_cycle) with the goals the env sends
(sim2d.gait.GaitTable.goals).

    nice .venv/bin/python scripts/unload_event.py --events            # which robots, which cycle
    nice .venv/bin/python scripts/unload_event.py --trace 13           # one robot's event, cycle by cycle
    nice .venv/bin/python scripts/unload_event.py --trace 13 --setting substeps_2
    nice .venv/bin/python scripts/unload_event.py --settings          # falls of 50 per model setting
    nice .venv/bin/python scripts/unload_event.py --settings --only base substeps_2
    nice .venv/bin/python scripts/unload_event.py --sim3d             # sim3d: min pad load while walking
    nice .venv/bin/python scripts/unload_event.py --sim3d --sim3d-actions 14 0 --sim3d-robots 50

--events walks ACTION on the held-out robots with the fall rule ignored and lists, per robot
that 'falls', the cycles on which the rule fires and, on the first, both planes' sole contact
loads and centre-of-mass accelerations. --trace ROBOT prints, for the cycles around the first
one, at the end of each control cycle (its last physics step): each plane's (sagittal,
lateral) contact normal force per sole and on the torso (pymunk arbiters' total_impulse / dt:
pymunk's API; the floor's side of a contact through sim2d.pymunk_batch, as its segments have
no pymunk Shape), each sole's lowest point and vertical velocity, the plane's centre-of-mass
vertical velocity and acceleration, the torso pitch and roll, the sagittal legs' length change
over the cycle (what the lateral plane's legs follow), and the foot boards' readings (a foot's
load is the mean of both planes' contact loads; the lateral plane gives the -x/+x split, the
sagittal plane the toe/heel split). --settings counts how many of the held-out robots fall
(the firmware's rule, one cycle) under each setting, and whether the nominal robot walks.
--max-steps caps the phases of every walk (default: the flat episode's).
--sim3d walks constant actions (rule ignored, up to a 35 deg torso) on sim3d's nominal robot
(and --sim3d-robots held-out ones) and reports the smallest sum of both soles' pad forces
(MuJoCo's touch sensors at the period's last physics step) on any cycle, and how many cycles
have both soles under 2 N.
"""
from __future__ import annotations

import argparse
import math

import pymunk

from bipedq_core import profile as P
from bipedq_core import task
from sim2d import model as M
from sim2d import pymunk_batch as PB
from sim2d.env import BioloidEnv
from sim2d.family import load_family
from sim2d.model import PhysicsSettings, fallen_by_registers

G = 9.81
MIN_LOAD_N = P.STATE_MIN_SUPPORT_LOAD_MN / 1000.0
NO_BIAS = (0,) * len(P.ELEMENTS_NAMES)

# ---- model settings, one at a time: each a PhysicsSettings and RobotParams changes ----
# name: (PhysicsSettings, RobotParams changes, what)
SETTINGS = {
    "base": (PhysicsSettings(), {}, "sim2d as it is: 1 x 10 ms step, 10 iterations, slop 0.5 mm, bias default"),
    "substeps_2": (PhysicsSettings(substeps=2), {}, "2 x 5 ms physics steps per control period"),
    "substeps_4": (PhysicsSettings(substeps=4), {}, "4 x 2.5 ms"),
    "iterations_30": (PhysicsSettings(solver_iterations=30), {}, "30 solver iterations (10)"),
    "slop_0.1mm": (PhysicsSettings(collision_slop_m=0.0001), {}, "collision slop 0.1 mm (0.5)"),
    "slop_2mm": (PhysicsSettings(collision_slop_m=0.002), {}, "collision slop 2 mm"),
    "bias_soft": (PhysicsSettings(collision_bias=0.1), {},
                  "collision_bias 0.1 (10% of overlap left after 1 s; default 0.0018)"),
    "bias_stiff": (PhysicsSettings(collision_bias=1e-6), {}, "collision_bias 1e-6"),
    "flat_sole": (PhysicsSettings(), {"sole.toe_heel_rise_m": 0.0, "sole.edge_rise_m": 0.0},
                  "flat sole on two corner circles per plane (rocker rise 0)"),
    "ankle_soft": (PhysicsSettings(), {"sole.ankle_error_left_per_s": 1e-3},
                   "sole compliance: ankle servos 1e-3 left per s (~145 ms; 1e-4 nominal)"),
}


def setting(name: str):
    """(PhysicsSettings, function robot -> robot) of setting `name`."""
    physics, robot_changes, _ = SETTINGS[name]

    def robot_of(r):
        for path, value in robot_changes.items():
            r = r.replace(path, value)
        return r
    return physics, robot_of


def loads_N(registers) -> tuple[float, float]:
    f = registers[0]
    return sum(f[:4]) / 1000.0, sum(f[4:]) / 1000.0


def walk_ignoring_rule(env, action, robot, max_steps, on_cycle=None):
    """Walk `action` (zero bias) with the fall rule ignored: from env.reset, each phase's goals
    (env.gait.goals) for its control cycles (env.gait.cycle), the env's clock ticked after
    each, as env.step walks them but on past the rule; stop at a tilted torso (35 deg), or when
    on_cycle(cycle, phase walked, registers) returns True. Returns (cycle numbers the rule
    fires on, phases walked, distance m, phase of first fire)."""
    env.reset(seed=0, options=None if robot is None else {"robot": robot})
    tilt = P.STATE_FALL_TILT_CDEG / 100
    fired, first_phase, cycle = [], None, 0
    for step in range(max_steps):
        phase = env.clock.phase
        _, phase_cycles, _ = env.gait.cycle(step)
        env.clock.phase_cycles = phase_cycles
        goals = env.gait.goals(step, phase, action)
        for _ in range(phase_cycles[phase - 1]):
            registers = M.control_cycle(env.model, goals)
            env.clock.tick()
            cycle += 1
            if on_cycle is not None and on_cycle(cycle, step + 1, registers):
                return fired, step + 1, env.model.distance_m, first_phase
            if fallen_by_registers(*registers):
                fired.append(cycle)
                first_phase = step + 1 if first_phase is None else first_phase
            if max(abs(math.degrees(x)) for x in env.model.torso_pitch_roll_rad()) > tilt:
                return fired, step + 1, env.model.distance_m, first_phase
    return fired, max_steps, env.model.distance_m, first_phase


def first_fall(env, action, robot, max_steps) -> int:
    """Phases walked under the firmware's rule (one cycle ends the walk)."""
    env.reset(seed=0, options=None if robot is None else {"robot": robot})
    act = {"action": action, "bias_cdeg": list(NO_BIAS)}
    for step in range(max_steps):
        _, _, ended, _, _ = env.step(act)
        if ended:
            return step + 1
    return max_steps


def events(action, count, seed, family, max_steps, physics=PhysicsSettings(), robot_of=lambda r: r):
    env = BioloidEnv("flat", physics=physics)
    robots = load_family(family).held_out(count, seed)
    falls = one = lateral_only = 0
    for i, r in enumerate(robots):
        if first_fall(env, action, robot_of(r), max_steps) >= max_steps:
            continue
        falls += 1
        planes = {"prev": None, "at": {}}

        def on_cycle(cycle, phase, registers):
            # both planes' sole loads and centre-of-mass accelerations on the cycle the rule fires
            sag, lat = _plane_snapshot(env.model.sag), _plane_snapshot(env.model.lat)
            prev, planes["prev"] = planes["prev"], (sag[7], lat[7])
            if fallen_by_registers(*registers) and not planes["at"]:
                dt, prev = M.CONTROL_PERIOD_S, prev or (math.nan, math.nan)
                planes["at"] = {"sag_N": sum(sag[0]), "lat_N": sum(lat[0]),
                                "sag_g": (sag[7] - prev[0]) / dt / G, "lat_g": (lat[7] - prev[1]) / dt / G,
                                "lat_gap_mm": 1000 * min(lat[4]), "torso_N": sag[1] + lat[1]}
        fired, walked, dist, ph = walk_ignoring_rule(env, action, robot_of(r), max_steps, on_cycle)
        at = planes["at"] or {k: math.nan for k in ("sag_N", "lat_N", "sag_g", "lat_g", "lat_gap_mm", "torso_N")}
        lateral_only += at["lat_N"] == 0.0 and at["sag_N"] >= MIN_LOAD_N
        runs, run = [], 1
        for a, b in zip(fired, fired[1:] + [None]):
            if b == a + 1:
                run += 1
            else:
                runs.append(run)
                run = 1
        runs = [r for r in runs if fired] or [0]   # no fire: the torso tilted past 35 deg first
        one += max(runs) == 1 and walked >= max_steps
        if not fired:
            print(f"robot {i:2d}: the torso tilts past 35 deg at phase {walked} before the rule fires", flush=True)
            continue
        print(f"robot {i:2d}: fires on cycles {fired[:8]}{' ...' if len(fired) > 8 else ''} "
              f"(first at phase {ph}, longest run {max(runs)}); walked {walked} phases, {dist:.2f} m; "
              f"first cycle: soles' contact load sagittal {at['sag_N']:5.2f} N, lateral {at['lat_N']:5.2f} N"
              f" (torso {at['torso_N']:.1f} N); com acceleration sagittal {at['sag_g']:+.2f} g, lateral "
              f"{at['lat_g']:+.2f} g; lateral plane's lower sole {at['lat_gap_mm']:+.2f} mm", flush=True)
    print(f"{P.ACTIONS_NAMES[action]}: {falls}/{count} 'fall'; {one} of them only on isolated single "
          f"cycles and walk all phases upright with the rule ignored; on {lateral_only} the first such cycle "
          f"has no contact at all in the lateral plane while the sagittal plane's soles carry >= {MIN_LOAD_N:g} N")


# ---- the trace: at the end of each control cycle, through pymunk's public API ----
def _plane_snapshot(plane):
    """(contact N per foot r/l, torso N, other N, deepest contact per foot, sole bottom y per
    foot, sole vy per foot, com y, com vy, mass) of a plane as of its last step: each robot
    body's arbiters with the ground, their total impulse along the contact normal / dt."""
    dt = plane.physics.physics_dt_s
    feet = {plane.feet[0]: 0, plane.feet[1]: 1}
    torso = plane.bodies["torso"]
    foot_n, depth = [0.0, 0.0], [None, None]
    torso_n = other_n = 0.0
    for body in plane.bodies.values():
        def each(arb, body=body):
            nonlocal torso_n, other_n
            if pymunk.Body.STATIC not in PB.arbiter_body_types(arb):
                return   # robot on robot (the filter's group keeps these out)
            n = abs(arb.total_impulse.dot(arb.normal)) / dt
            if body in feet:
                k = feet[body]
                foot_n[k] += n
                points = arb.contact_point_set.points
                if points:
                    d = min(p.distance for p in points)
                    depth[k] = d if depth[k] is None else min(depth[k], d)
            elif body is torso:
                torso_n += n
            else:
                other_n += n
        body.each_arbiter(each)
    bottom, vy = [], []
    for foot in plane.feet:
        ys = [foot.local_to_world(v).y for s in foot.shapes for v in
              (s.get_vertices() if hasattr(s, "get_vertices") else [s.offset])]
        bottom.append(min(ys))
        vy.append(foot.velocity.y)
    mass = sum(b.mass for b in plane.bodies.values())
    com_y = sum(b.mass * b.local_to_world(b.center_of_gravity).y for b in plane.bodies.values()) / mass
    com_vy = sum(b.mass * b.velocity.y for b in plane.bodies.values()) / mass
    return foot_n, torso_n, other_n, depth, bottom, vy, com_y, com_vy, mass


def trace(robot_index, action, count, seed, family, max_steps, before, after,
          physics=PhysicsSettings(), robot_of=lambda r: r):
    env = BioloidEnv("flat", physics=physics)
    robot = robot_of(load_family(family).held_out(count, seed)[robot_index])
    fired, *_ = walk_ignoring_rule(env, action, robot, max_steps)
    if not fired:
        print(f"robot {robot_index}: the rule never fires")
        return
    target = fired[0]
    dt = M.CONTROL_PERIOD_S
    print(f"robot {robot_index}, {P.ACTIONS_NAMES[action]}: rule fires on cycles {fired[:6]}; trace "
          f"around cycle {target} (at the end of each {dt * 1000:g} ms control cycle, "
          f"{physics.substeps} physics step(s) each)")
    print("  N: contact normal force (impulse/dt) on the soles r/l and on the torso; bottom: the sole's "
          "lowest point (mm, ground top = 0); depth: deepest contact point (mm, < 0 = penetration); "
          "com: the plane's centre of mass")
    sides = (M.RIGHT, M.LEFT)
    prev = {"legs": None}

    def on_cycle(cycle, phase, registers):
        model = env.model
        sag, lat = _plane_snapshot(model.sag), _plane_snapshot(model.lat)
        legs = [model.leg_length_m(side) for side in sides]
        dl = [b - a for a, b in zip(prev["legs"] or legs, legs)]
        vys = {"sag": sag[7], "lat": lat[7]}
        last = {name: prev.get(name, vy) for name, vy in vys.items()}
        prev.update(vys, legs=legs)
        if cycle < target - before:
            return False
        rn, ln = loads_N(registers)
        flag = " <- rule fires" if fallen_by_registers(*registers) else ""
        print(f"cycle {cycle} (phase {phase}): boards r {rn:5.2f} N, l {ln:5.2f} N; "
              f"sagittal leg length change r {dl[0] * 1000:+.2f} l {dl[1] * 1000:+.2f} mm{flag}")
        pitch, roll = (math.degrees(p.bodies["torso"].angle) for p in (model.sag, model.lat))
        for name, snap in (("sag", sag), ("lat", lat)):
            fn, tn, on, depth, bottom, vy, cy, cvy, mass = snap
            ay = (cvy - last[name]) / dt
            dep = " ".join("  -  " if d is None else f"{d * 1000:+5.2f}" for d in depth)
            print(f"   {name}: N r {fn[0]:6.2f} l {fn[1]:6.2f} torso {tn:4.1f} other {on:4.1f} "
                  f"(weight {mass * G:5.2f}) | bottom r {bottom[0] * 1000:+6.2f} l {bottom[1] * 1000:+6.2f} mm"
                  f" depth {dep} | sole vy r {vy[0]:+.3f} l {vy[1]:+.3f} m/s | com vy {cvy:+.3f} m/s,"
                  f" ay {ay:+6.2f} m/s2 ({ay / G:+.2f} g)"
                  + (f" | torso pitch {pitch:+.1f} roll {roll:+.1f} deg" if name == "lat" else ""))
        return cycle >= target + after

    walk_ignoring_rule(env, action, robot, max_steps, on_cycle)


def settings(names, action, count, seed, family, max_steps):
    robots = load_family(family).held_out(count, seed)
    print(f"{P.ACTIONS_NAMES[action]} on {count} held-out robots of {family!r} (seed {seed}), flat, "
          f"{max_steps} phases; a fall = the firmware's rule on one cycle")
    for name in names:
        physics, robot_of = setting(name)
        env = BioloidEnv("flat", physics=physics)
        walked = [first_fall(env, action, robot_of(r), max_steps) for r in robots]
        falls = sum(w < max_steps for w in walked)
        phases = sorted(w for w in walked if w < max_steps)
        med = phases[len(phases) // 2] if phases else "-"
        single = 0   # falls that are isolated single cycles, the robot walking on upright
        for r, w in zip(robots, walked):
            if w < max_steps:
                fired, steps, _, _ = walk_ignoring_rule(env, action, robot_of(r), max_steps)
                isolated = all(b - a > 1 for a, b in zip(fired, fired[1:]))
                single += isolated and steps >= max_steps
        nominal = [first_fall(env, a, robot_of(M.NOMINAL), max_steps) >= max_steps
                   for a in range(len(P.ACTIONS_NAMES))]
        print(f"{name:<18} {falls:>2}/{count} fall (median phase {med}), {single} of them one-cycle "
              f"events (walk on upright with the rule ignored); nominal walks with "
              f"{sum(nominal):>2}/16 constants {[P.ACTIONS_NAMES[a] for a, w in enumerate(nominal) if w]}"
              f"   [{SETTINGS[name][2]}]", flush=True)


def sim3d(actions, max_steps, count, seed, family):
    from sim3d.env import Bioloid3DEnv
    env = Bioloid3DEnv("flat")
    robots = [(None, "nominal")] + [(r, f"held-out {i}") for i, r in
                                    enumerate(load_family(family).held_out(count, seed))] if count else [(None, "nominal")]
    total = {a: {"min": 1e9, "under": 0, "board_under": 0, "cycles": 0, "walk": 0} for a in actions}
    for robot, label in robots:
        for a in actions:
            low = {"min": 1e9, "under": 0, "board_under": 0, "cycles": 0}

            def on_cycle(cycle, phase, registers):
                pads = env.model.pad_forces_N()
                total = float(pads.sum())
                low["cycles"] += 1
                if total < low["min"]:
                    low["min"], low["at"] = total, (cycle, phase)
                low["under"] += total < MIN_LOAD_N
                low["board_under"] += max(loads_N(registers)) < MIN_LOAD_N
            fired, walked, dist, _ = walk_ignoring_rule(env, a, robot, max_steps, on_cycle)
            print(f"sim3d {label}, {P.ACTIONS_NAMES[a]:<9}: {walked} phases ({low['cycles']} cycles), "
                  f"{dist:.2f} m; least pad force sum {low['min']:.2f} N at cycle/phase {low.get('at')}; "
                  f"cycles with both soles' pads under {MIN_LOAD_N:g} N: {low['under']}; "
                  f"both boards under: {low['board_under']}", flush=True)
            t = total[a]
            t["min"] = min(t["min"], low["min"])
            for k in ("under", "board_under", "cycles"):
                t[k] += low[k]
            t["walk"] += walked >= max_steps
    for a, t in total.items():
        print(f"sim3d {P.ACTIONS_NAMES[a]} on {len(robots)} robot(s): {t['cycles']} cycles walked, {t['walk']} "
              f"robots walk {max_steps} phases; least pad force sum {t['min']:.2f} N; cycles with both soles' "
              f"pads under {MIN_LOAD_N:g} N: {t['under']}, with both boards under: {t['board_under']}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="bioloid")
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--action", type=int, default=14, help="constant action (default 14, SE_short)")
    ap.add_argument("--events", action="store_true")
    ap.add_argument("--trace", type=int, metavar="ROBOT")
    ap.add_argument("--before", type=int, default=2, help="--trace: cycles before the event")
    ap.add_argument("--after", type=int, default=2, help="--trace: cycles after it")
    ap.add_argument("--setting", default="base", help="--trace/--events under this setting")
    ap.add_argument("--settings", action="store_true")
    ap.add_argument("--only", nargs="*", help="--settings: these (default all)")
    ap.add_argument("--sim3d", action="store_true")
    ap.add_argument("--sim3d-actions", type=int, nargs="*", default=[14, 0, 5, 3])
    ap.add_argument("--sim3d-robots", type=int, default=0, help="also this many held-out robots")
    ap.add_argument("--max-steps", type=int, default=task.EPISODE_STEPS["flat"],
                    help="phases per walk (default: the flat episode's)")
    args = ap.parse_args(argv)
    steps = args.max_steps
    if args.settings:
        names = args.only or list(SETTINGS)
        unknown = [n for n in names if n not in SETTINGS]
        if unknown:
            raise SystemExit(f"unknown setting(s) {unknown}; known: {list(SETTINGS)}")
        settings(names, args.action, args.robots, args.seed, args.family, steps)
    elif args.sim3d:
        sim3d(args.sim3d_actions, steps, args.sim3d_robots, args.seed, args.family)
    else:
        if args.setting not in SETTINGS:
            raise SystemExit(f"unknown setting {args.setting!r}; known: {list(SETTINGS)}")
        physics, robot_of = setting(args.setting)
        if args.trace is not None:
            trace(args.trace, args.action, args.robots, args.seed, args.family, steps, args.before,
                  args.after, physics, robot_of)
        else:
            events(args.action, args.robots, args.seed, args.family, steps, physics, robot_of)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
