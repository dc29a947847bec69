"""sim2d.gait.GaitTable's start hook (docs/experiments/gentler-start.md): the first gait cycles' own
keyframes and phase cycles and a longer settle are used when given, and the default gait (no
start cycles, no extra settle) is walked exactly as before."""
import numpy as np
import pytest

from bipedq_core import profile as P
from sim2d.env import BioloidEnv
from sim2d.gait import GaitParams, GaitTable, StartCycle, keyframes

ZERO = np.zeros(7)


def trace(gait=None, steps=16, action=14):
    env = BioloidEnv("flat", gait=gait)
    obs, info = env.reset(seed=0)
    out = [(info["cycles"], obs["forces_mN"].tolist())]
    for _ in range(steps):
        obs, r, term, _, info = env.step({"action": action, "bias_cdeg": ZERO})
        out.append((int(obs["phase"]), info["cycles"], obs["forces_mN"].tolist(), r, info["distance_m"]))
        if term:
            break
    return out


def test_the_default_gait_has_no_start_and_a_start_that_changes_nothing_walks_the_same():
    base = GaitTable.profile()
    assert base.start == () and base.extra_settle_cycles == 0
    assert base.cycle(0) == (base.keyframes, base.phase_cycles, None)
    same = base.replace(start=(StartCycle(), StartCycle(keyframes=base.keyframes,
                                                        phase_cycles=base.phase_cycles)))
    assert trace(same) == trace(base) == trace()


def test_start_cycles_are_walked_in_the_first_gait_cycles_only():
    base = GaitTable.profile()
    short, _ = keyframes(GaitParams(step_m=0.02))
    table = base.replace(start=(StartCycle(keyframes=short),))
    # step 0 is phase 1, steps 1..6 phases 2..7 of the first cycle, then the gait's frames
    assert [table.cycle(k)[2] for k in range(9)] == [0] * 7 + [None] * 2
    assert table.cycle(3)[0] == tuple(tuple(f) for f in short) and table.cycle(7)[0] == base.keyframes
    env = BioloidEnv("flat", gait=table)
    env.reset(seed=0)
    for k in range(8):
        env.step({"action": 14, "bias_cdeg": ZERO})
    start_goals = env._goals(3, 14, (0,) * 7, table.cycle(3)[0], 0)
    assert start_goals != env._goals(3, 14, (0,) * 7)   # the start frame, not the gait's
    assert trace(table) != trace(base)


def test_slower_start_phases_and_a_longer_settle_take_their_control_cycles():
    base = GaitTable.profile()
    cycles = (40,) + tuple(P.GAIT_PHASE_CYCLES[1:])
    slow = trace(base.replace(start=(StartCycle(phase_cycles=cycles),), extra_settle_cycles=30), steps=8)
    settle = P.GAIT_SETTLE_CYCLES + 30
    assert slow[0][0] == settle
    assert [s[1] for s in slow[1:]] == [settle + 40 + 10 * k for k in range(8)]
    assert [s[0] for s in slow[1:]] == [2, 3, 4, 5, 6, 7, 2, 3]   # the phase clock keeps up


def test_bad_start_tables_are_refused():
    base = GaitTable.profile()
    with pytest.raises(ValueError, match="start cycle's keyframes"):
        StartCycle(keyframes=base.keyframes[:3])
    with pytest.raises(ValueError, match="start cycle's phase_cycles"):
        StartCycle(phase_cycles=(0,) * 7)
    with pytest.raises(ValueError, match="StartCycle"):
        base.replace(start=(base.keyframes,))
    with pytest.raises(ValueError, match="extra_settle_cycles"):
        base.replace(extra_settle_cycles=-1)
