"""Writes the end-to-end walk vector the firmware's robot test replays (JSON on stdout).

Each scenario is a random policy exported by bipedq.tablefile (the docs/architecture.md format)
and a script of foot-board readings, one per control cycle; the expected mode, phase, state,
action and 18 goal positions of each cycle come from the host's side of the parity contract:
bipedq.tablefile's reader (greedy action, KTL experience, bias mean) and protocol/bipedq_core/chain.py
(perceive, element_angles_cdeg, goal_positions, seesaw_stage, GaitClock), stepped in the cycle
order of docs/architecture.md. The firmware must reproduce them bit for bit."""
from __future__ import annotations

import json
import random
import sys
import zlib

import numpy as np

from bipedq import tablefile
from bipedq_core import chain
from bipedq_core import profile as P

PHASES, STATES, ACTIONS, ELEMENTS = tablefile.PHASES, tablefile.STATES, tablefile.ACTIONS, tablefile.ELEMENTS
MODE_WALK, MODE_SAFE = 2, 4


def make_table(rng: random.Random, experiences: int, stages: int, generation: int) -> bytes:
    """A random policy exported by the host's own writer (bipedq.tablefile)."""
    np_rng = np.random.default_rng(rng.randrange(2**32))
    shape_bias = (experiences, PHASES, ACTIONS, ELEMENTS)
    policy = tablefile.PolicyTable(
        q=np_rng.uniform(-20.0, 20.0, (experiences, PHASES, STATES, ACTIONS)),
        bias_mean_cdeg=np_rng.uniform(-300.0, 300.0, shape_bias),
        bias_var=np_rng.uniform(0.0, 4.0, shape_bias),
        ktl_q=np_rng.uniform(-5.0, 5.0, (stages, experiences)) if stages else None,
        generation=generation)
    return tablefile.encode_table(policy)


def reading(rng: random.Random, k: int, fall_at: int):
    """Loaded feet, the support foot alternating now and then, tilts within the fall limit."""
    heavy = [rng.randint(1000, 9000) for _ in range(4)]
    light = [rng.randint(0, 600) for _ in range(4)]
    forces = heavy + light if (k // 7) % 2 == 0 else light + heavy
    pitch = [rng.randint(-600, 600), rng.randint(-600, 600)]
    roll = [rng.randint(-400, 400), rng.randint(-400, 400)]
    if k >= fall_at:
        pitch = [P.STATE_FALL_TILT_CDEG + 100] * 2
    return forces, pitch, roll


def scenario(name: str, seed: int, experiences: int, stages: int, cycles: int, fall_at: int) -> dict:
    rng = random.Random(seed)
    table = make_table(rng, experiences, stages, generation=seed)
    t = tablefile.decode_table(table)  # read back as the firmware reads it: i16 Q, i16 Bm
    clock, mode, action, experience, goals = chain.GaitClock(), MODE_WALK, chain.NO_ACTION, 0, None
    steps = []
    for k in range(cycles):
        forces, pitch, roll = reading(rng, k, fall_at)
        p = chain.perceive(forces, pitch, roll)
        phase = clock.phase
        if mode == MODE_SAFE or (p.fallen and clock.phase > 0):  # no fall while settling (sim2d's reset)
            mode, action = MODE_SAFE, chain.NO_ACTION
            goals = chain.goal_positions(P.GAIT_SAFE_POSE, [0] * ELEMENTS)
        elif clock.phase == 0:
            goals = chain.goal_positions(P.GAIT_STAND_POSE, [0] * ELEMENTS)
        elif clock.phase_start:
            experience = t.experience_for_stage(chain.seesaw_stage(pitch[p.support_foot]))
            action = t.greedy_action(experience, phase, p.state)
            theta = chain.element_angles_cdeg(action, t.bias_mean(experience, phase, action))  # Eq. 3, Eq. 4
            goals = chain.goal_positions(P.GAIT_KEYFRAMES[phase - 1], theta)
        steps.append({"forces_mN": forces, "pitch_cdeg": pitch, "roll_cdeg": roll, "mode": mode,
                      "phase": phase if mode == MODE_WALK else 0, "state": p.state,
                      "action": action if mode == MODE_WALK and phase > 0 else chain.NO_ACTION,
                      "experience": experience, "goals": goals})
        if mode == MODE_WALK:
            clock.tick()
    return {"name": name, "generation": seed, "table_hex": table.hex(), "table_crc32": zlib.crc32(table),
            "cycles": steps}


def main() -> int:
    settle_and_two_loops = P.GAIT_SETTLE_CYCLES + sum(P.GAIT_PHASE_CYCLES) + sum(P.GAIT_PHASE_CYCLES[1:])
    doc = {"description": __doc__.splitlines()[0], "profile_hash": f"0x{P.PROFILE_HASH:08X}",
           "scenarios": [scenario("caq_walk_then_fall", 7, 1, 0, settle_and_two_loops + 5, settle_and_two_loops),
                         scenario("ktl_walk", 11, 3, P.SEESAW_STAGE_COUNT, settle_and_two_loops, 10**9),
                         scenario("tilted_while_settling", 13, 1, 0, P.GAIT_SETTLE_CYCLES + 5, 5)]}
    json.dump(doc, sys.stdout)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
