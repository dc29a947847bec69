"""The cm530 image on the emulated STM32F103RE: instructions per control step on Thumb-2, cycles and CPU share at 72 MHz, stack high-water mark, walk speed.

The real firmware.bin runs in cm530emu/ (unicorn + RM0008 peripheral models). It
takes a constant-gait table (SE_short) through the real host client, then walks the virtual
robot lock-stepped; budget.py counts, per call of bq_robot_compute, the instructions executed
(phase start: the call that ran bq_policy_greedy_action; ordinary: the others), and per
bq_robot_cycle the instructions, basic blocks and emulated time. Cycle estimate at 72 MHz:
instructions + 5 cycles per basic block (3-cycle refill + 2 flash wait states at 72 MHz,
RM0008 3.3.3), see budget.py. The stack is read back from the startup's paint.

    bipedq bench cm530_emu                 300-phase walk (about 3 minutes)
    bipedq bench cm530_emu --quick         30 phases
    python -m bipedq.experiments.benchmarks.cm530_emu --phases 300 --sweep-every 50
        also the FPEC power-cut sweep, every 50th operation (1 = all ~10,800: about an hour)
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from bipedq.errors import UserError


def _walk_rig(distance: list[float]):
    class Rig:  # what bipedq.hil.walk() asks of a rig
        class robot:
            @staticmethod
            def distance_after(k):
                return distance[k - 1] if k else 0.0

        class firmware:
            @staticmethod
            def check_alive():
                pass
    return Rig


def measure(phases: int, sweep_every: int | None = None) -> dict:
    try:
        from cm530emu import Board, inprocess
        from cm530emu.budget import StepBudget
        from cm530emu.hostlink import QueueEndpoint
        from cm530emu.paths import cm530_bin, cm530_elf
    except ImportError as exc:
        raise UserError(f"the CM-530 emulator cannot load ({exc}): run `make setup`") from None
    from sim2d.virtual_robot import VirtualRobot

    from bipedq.evaluate import evaluate_table
    from bipedq.hil import walk
    from bipedq.learners.ktl import Experience
    from bipedq.training import export_table
    from bipedq.link.client import RobotLink
    from bipedq.tablefile import read_table_file

    image_path = cm530_bin()
    if not image_path.is_file():
        raise UserError(f"{image_path} is not built: run `make -C firmware -f pio.mk build`")
    image = image_path.read_bytes()
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="bq-cm530emu-") as tmp:
        tmp = Path(tmp)
        export_table(tmp / "table.bin", Experience.constant(14), generation=2)
        data = (tmp / "table.bin").read_bytes()
        robot = VirtualRobot("loop://", terrain="flat", seed=0)
        distance: list[float] = []
        robot.on_period.append(lambda r: distance.append(float(r.distance_m)))
        flash = tmp / "flash.bin"
        board = Board(image, flash, robot=robot, pc_link=QueueEndpoint())
        budget = StepBudget(board, cm530_elf(image_path))
        board.run_for(0.03)
        url = inprocess.register("bench", board)
        with RobotLink(url, timeout_s=2.0, retries=5) as link:
            link.hello()
            if sweep_every:  # an old table in force first, so a cut can show a mix of old and new
                from bipedq.experiments.benchmarks.firmware_size import example_table
                link.upload_table(example_table(generation=1))
            before = flash.read_bytes()
            ops0 = len(board.fpec.ops)
            t0, c0 = time.monotonic(), time.process_time()
            link.upload_table(data)
            out["upload_wall_s"], out["upload_cpu_s"] = time.monotonic() - t0, time.process_time() - c0
            ops = board.fpec.ops[ops0:]
            while link.table_status().active_generation != 2:
                pass
            t0, c0 = time.monotonic(), time.process_time()
            hil = walk(_walk_rig(distance), link, phases)
            out["walk_wall_s"], out["walk_cpu_s"] = time.monotonic() - t0, time.process_time() - c0
        out["walk"] = hil
        out["python"] = evaluate_table(read_table_file(tmp / "table.bin"), "flat", seed=0, max_steps=phases)
        out["budget"] = budget.summary()
        out["bus"] = board.bus
        board.close()
        if sweep_every:
            from bipedq_rigs.cm530_power_cuts import check_cut, flash_at_cut, sweep_points, table_in_force
            from bipedq.experiments.benchmarks.firmware_size import example_table
            tables = {1: example_table(generation=1), 2: data}
            cut = tmp / "cut.bin"
            points = sweep_points(ops, sweep_every)
            outcomes = {1: 0, 2: 0}
            t0 = time.monotonic()
            for k in points:
                cut.write_bytes(flash_at_cut(before, ops, k))
                outcomes[check_cut(table_in_force(image, cut), tables, k, len(ops), old_generation=1)] += 1
            out["sweep"] = {"points": len(points), "ops": len(ops), "outcomes": outcomes,
                            "wall_s": time.monotonic() - t0}
    return out


def report(r: dict) -> list[str]:
    from cm530emu.budget import AIM_PHASE_START, CPU_HZ, PERIOD_S, TARGET_CPU_SHARE, TARGET_PHASE_START
    b = r["budget"]
    ps, od, cy = b["phase_start"], b["ordinary"], b["cycle"]
    hil, py = r["walk"], r["python"]
    worst = b.get("cycle_worst", {})
    cpu_share = cy["cycles_estimate_max"] / CPU_HZ / PERIOD_S if cy.get("count") else float("nan")
    cpu_share_lo = cy["instructions_max"] / CPU_HZ / PERIOD_S if cy.get("count") else float("nan")
    lines = [
        f"control step, phase start (bq_robot_compute with the greedy action): max {ps.get('instructions_max')} "
        f"instructions, mean {ps.get('instructions_mean', 0):.0f} over {ps['count']} (target <= {TARGET_PHASE_START}, "
        f"aim <= {AIM_PHASE_START})",
        "  a phase start by function (instructions): " + ", ".join(f"{k} {v}" for k, v in
                                                                  b.get("phase_start_by_function", {}).items()),
        f"control step, ordinary (inside a phase):                            max {od.get('instructions_max')} "
        f"instructions, mean {od.get('instructions_mean', 0):.0f} over {od['count']}",
        f"whole cycle (bq_robot_cycle: 3 bus requests, step, SYNC_WRITE, telemetry): max {cy.get('instructions_max')} "
        f"instructions, {cy.get('blocks_max')} basic blocks",
        f"  at 72 MHz: {cy.get('instructions_max', 0) / CPU_HZ * 1e6:.0f} us at CPI 1 .. "
        f"{cy.get('cycles_estimate_max', 0) / CPU_HZ * 1e6:.0f} us with 5 cycles per block (refill + 2 flash "
        f"wait states): {100 * cpu_share_lo:.1f} .. {100 * cpu_share:.1f} % of the {PERIOD_S * 1e3:.0f} ms period "
        f"(target <= {100 * TARGET_CPU_SHARE:.0f} %)",
        f"  worst cycle's emulated time {worst.get('emulated_us', 0):.0f} us: busy-waiting on a UART "
        f"{worst.get('spin_us', 0):.0f} us, asleep (WFI) {worst.get('sleep_us', 0):.0f} us",
        f"stack high-water mark: {b['stack_high_water_bytes']} B (static RAM {b['static_ram_bytes']} B of 64 KB)",
        f"walk: {hil.steps} phases, {hil.cycles} cycles in {r['walk_wall_s']:.1f} s wall, "
        f"{r['walk_cpu_s']:.1f} s CPU ({1000 * r['walk_cpu_s'] / max(1, hil.cycles):.1f} ms CPU per cycle); "
        f"actions == Python's: {hil.actions == py.actions}, phases {hil.steps} vs {py.steps}, distance "
        f"{hil.distance_m:.4f} m vs {py.distance_m:.4f} m",
        f"upload of {len(b'') or 21536} B through RobotLink: {r['upload_wall_s']:.1f} s wall, {r['upload_cpu_s']:.1f} s CPU",
    ]
    if "sweep" in r:
        s = r["sweep"]
        lines.append(f"FPEC power-cut sweep: {s['points']} cuts of {s['ops']} operations -> {s['outcomes']} "
                     f"(the old table kept / the new one complete), {s['wall_s']:.0f} s")
    return lines


def run(args) -> int:
    phases = 30 if getattr(args, "quick", False) else 300
    r = measure(getattr(args, "phases", None) or phases, getattr(args, "sweep_every", None))
    for line in report(r):
        print(line)
    ps = r["budget"]["phase_start"]
    return 0 if ps.get("count") and ps["instructions_max"] <= 3000 else 1


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phases", type=int, default=300)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--sweep-every", type=int, default=None)
    raise SystemExit(run(ap.parse_args()))
