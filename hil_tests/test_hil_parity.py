"""Parity in closed loop: the real firmware walking the virtual robot takes the same action as the
pure-Python evaluation of the same table, phase after phase, and gets exactly as far.

Lock-step (one SYNC_WRITE = one control period of simulation) makes the firmware's walk the
Python evaluation's, bit for bit: the same actions (and experiences), the same number of phases,
and the same distance. Neither distance is rounded (the virtual robot's model.distance_m comes
back through a pipe as the float it is; bipedq evaluate keeps env info's float), so they are
compared with ==; only the printed line rounds them."""
from __future__ import annotations

import pytest

from hil_support import require_firmware

from bipedq.hil import run_hil

# (board, gait phases, control period). Lock-step makes a walk independent of the period, so
# the native build runs a 2 ms one (5x faster); the QEMU image keeps its 10 ms SysTick and walks
# a shorter way to keep the suite fast.
WALKS = [("native", 300, 2), ("qemu", 120, None)]


@pytest.mark.parametrize("kind, steps, period_ms", WALKS)
def test_hil_walk_takes_the_python_evaluations_actions(kind, steps, period_ms, trained_table):
    require_firmware(kind)
    cmp, facts = run_hil(kind, trained_table, "flat", steps, seed=0, period_ms=period_ms)
    hil, py = cmp.hil, cmp.python
    print(f"\n{kind}: {hil.steps} phases, actions agree {cmp.matching_actions}/{cmp.compared_phases}, "
          f"distance HIL {hil.distance_m:.4f} m vs Python {py.distance_m:.4f} m, "
          f"max cycle {max(hil.cycle_us, default=0)} us, upload {facts['upload_s']:.2f} s")
    assert hil.steps > 0, "the firmware never started a gait phase"
    assert hil.missed_frames == 0, "telemetry frames were lost on a lossless link"
    first_diff = next((i for i, (a, b) in enumerate(zip(hil.actions, py.actions)) if a != b), None)
    assert hil.actions == py.actions, (
        f"actions differ from phase {first_diff}: HIL {hil.actions[first_diff:first_diff + 5]} vs "
        f"Python {py.actions[first_diff:first_diff + 5]}")
    assert hil.steps == py.steps
    assert hil.fallen == py.fallen
    assert hil.distance_m == py.distance_m, f"distance {hil.distance_m!r} m vs {py.distance_m!r} m"


@pytest.mark.parametrize("kind, period_ms", [("native", 2), ("qemu", None)])
def test_hil_ktl_table_crosses_the_seesaw_as_the_python_evaluation_does(kind, period_ms, seesaw_ktl_table):
    # The firmware switches experiences by the sole's pitch, as KTL learned; the walk ends
    # where the Python episode does, at the board's far end.
    require_firmware(kind)
    cmp, _ = run_hil(kind, seesaw_ktl_table, "seesaw", 100, seed=0, period_ms=period_ms)
    hil, py = cmp.hil, cmp.python
    print(f"\n{kind} seesaw: {hil.steps} phases, actions agree {cmp.matching_actions}/{cmp.compared_phases}, "
          f"experiences {sorted(set(hil.experiences))}, distance HIL {hil.distance_m:.4f} m vs "
          f"Python {py.distance_m:.4f} m")
    assert py.crossed and not py.fallen
    assert hil.steps == py.steps and not hil.fallen
    assert hil.actions == py.actions and hil.experiences == py.experiences
    assert len(set(hil.experiences)) > 1, "KTL's table never switched experience"
    assert hil.distance_m == py.distance_m, f"distance {hil.distance_m!r} m vs {py.distance_m!r} m"


def test_hil_parity_holds_on_a_held_out_robot_of_the_family(trained_table):
    # A robot that is not the model, on both sides: other masses, servo offsets, sole, floor
    # bumps, and force sensors with their own gain, offset and noise (the virtual robot draws the
    # noise from the same seeded stream as the env). Of the first 10 held-out robots, the one the
    # table walks longest on, so the walk is more than a fall in the first gait cycle.
    require_firmware("native")
    from bipedq.evaluate import evaluate_table
    from bipedq.envs import load_robot_family
    from bipedq.tablefile import read_table_file
    table = read_table_file(trained_table)
    robots = load_robot_family("bioloid").held_out(10)
    walks = [evaluate_table(table, "flat", seed=0, max_steps=300, robot=r).steps for r in robots]
    robot = robots[walks.index(max(walks))]
    assert any(s.noise_mN > 0 for s in robot.sensors) and robot.floor.unevenness_m > 0
    cmp, _ = run_hil("native", trained_table, "flat", 300, seed=0, period_ms=2, robot_params=robot)
    hil, py = cmp.hil, cmp.python
    print(f"\nnative, held-out robot: {hil.steps} phases, distance HIL {hil.distance_m:.4f} m vs "
          f"Python {py.distance_m:.4f} m")
    assert py.steps == max(walks) and hil.steps == py.steps and hil.fallen == py.fallen
    assert hil.actions == py.actions
    assert hil.distance_m == py.distance_m, f"distance {hil.distance_m!r} m vs {py.distance_m!r} m"
