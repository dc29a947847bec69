"""Budgets of the control step on the real instruction set: the cm530 image's Thumb-2 code,
counted by the emulator while it runs (board.py), per call of the firmware's own functions.

  step (bq_robot_compute)  perception -> state -> (at a phase start) greedy action, bias mean,
                           18 goal positions: `phase_start` when it called
                           bq_policy_greedy_action, `ordinary` otherwise (the phase's goals hold)
  cycle (bq_robot_cycle)   the whole control cycle: three bus requests and their replies, the
                           step, the SYNC_WRITE, telemetry; with its emulated time, of which the
                           core spun on a status register, slept (WFI), or stalled on flash

Symbol addresses come from firmware.elf beside the image (never executed; the .bin is).

Cycles at 72 MHz. The emulator counts instructions and basic blocks exactly. The Cortex-M3
executes most instructions in 1 cycle with zero wait states (ARM DDI 0337, Table 3.1); a branch
costs 1 + P, P = 1..3 cycles of pipeline refill; at 72 MHz the F1 flash needs 2 wait states
(RM0008 3.3.3), which the prefetch buffer hides on straight-line code but not on a branch
target. So: lower bound = instructions (CPI 1); estimate = instructions + 5 cycles per basic
block entered (every block is entered by a branch or an exception: 3 refill + 2 wait states),
which is pessimistic for not-taken branches and ignores load/store extra cycles (LDR is 2).
"""
from __future__ import annotations

import bisect
import statistics
import subprocess
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from unicorn import arm_const as A

CPU_HZ = 72_000_000
BRANCH_PENALTY_CYCLES = 5   # 3-cycle refill (ARM DDI 0337 P max) + 2 flash wait states (RM0008 3.3.3)
TARGET_PHASE_START = 3000
AIM_PHASE_START = 1500
TARGET_CPU_SHARE = 0.20
PERIOD_S = 0.010


def elf_symbols(elf: Path, names: set[str]) -> dict[str, int]:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], check=True, capture_output=True, text=True).stdout
    found = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] in names:
            found[parts[2]] = int(parts[0], 16)
    missing = names - found.keys()
    if missing:
        raise RuntimeError(f"{elf}: no symbol {', '.join(sorted(missing))}")
    return found


def elf_functions(elf: Path) -> list[tuple[int, str]]:
    """(address, name) of every function symbol, sorted: which function a block belongs to."""
    out = subprocess.run(["arm-none-eabi-nm", "-n", str(elf)], check=True, capture_output=True, text=True).stdout
    return [(int(a, 16) & ~1, n) for a, t, n in (line.split() for line in out.splitlines() if len(line.split()) == 3)
            if t in "tTwW"]


@dataclass
class Call:
    instructions: int
    blocks: int
    ticks: int = 0
    spin_ticks: int = 0
    sleep_ticks: int = 0
    stall_ticks: int = 0
    phase_start: bool = False

    def cycles_estimate(self) -> int:
        return self.instructions + BRANCH_PENALTY_CYCLES * self.blocks


@dataclass
class _Open:
    ret: int
    sp: int
    instr: int
    blocks: int
    t: int
    spin: int
    sleep: int
    stall: int
    phase_start: bool = False


class StepBudget:
    """Watches bq_robot_compute and bq_robot_cycle on a Board (board.m.on_block_hooks)."""

    def __init__(self, board, elf: Path):
        sym = elf_symbols(elf, {"bq_robot_compute", "bq_robot_cycle", "bq_policy_greedy_action",
                                "__stack_limit", "_estack"})
        self.board = board
        self.compute_addr = sym["bq_robot_compute"] & ~1
        self.cycle_addr = sym["bq_robot_cycle"] & ~1
        self.greedy_addr = sym["bq_policy_greedy_action"] & ~1
        self.stack_limit, self.stack_top = sym["__stack_limit"], sym["_estack"]
        self.steps: list[Call] = []
        self.cycles: list[Call] = []
        self._compute: _Open | None = None
        self._functions = elf_functions(elf)
        self._fn_addrs = [a for a, _ in self._functions]
        self._in_step: Counter = Counter()      # instructions by function, this step
        self.phase_start_by_function: Counter = Counter()  # summed over phase-start steps
        self._cycle: _Open | None = None
        board.m.on_block_hooks.append(self._on_block)

    def _open(self, n_entry: int) -> _Open:
        m = self.board.m
        s = m.stats
        return _Open(m.reg(A.UC_ARM_REG_LR) & ~1, m.reg(A.UC_ARM_REG_SP), m.instr - n_entry,
                     s.blocks - 1, m.now(), s.spin_ticks, s.sleep_ticks, s.stall_ticks)

    def _close(self, o: _Open) -> Call:
        m = self.board.m
        s = m.stats
        return Call(m.instr - o.instr - m.block_instructions(m._last_block), s.blocks - 1 - o.blocks, m.now() - o.t,
                    s.spin_ticks - o.spin, s.sleep_ticks - o.sleep, s.stall_ticks - o.stall, o.phase_start)

    def _on_block(self, addr: int) -> None:
        m = self.board.m
        if addr == self.compute_addr:
            self._compute = self._open(m.block_instructions(m._last_block))
            self._in_step = Counter()
        elif addr == self.cycle_addr:
            self._cycle = self._open(m.block_instructions(m._last_block))
        elif addr == self.greedy_addr and self._compute is not None:
            self._compute.phase_start = True
        if self._compute is not None:
            i = bisect.bisect_right(self._fn_addrs, addr) - 1
            self._in_step[self._functions[i][1] if i >= 0 else "?"] += m.block_instructions(addr)
        if self._compute is not None and addr == self._compute.ret and \
                m.reg(A.UC_ARM_REG_SP) == self._compute.sp:
            self._in_step[self._functions[bisect.bisect_right(self._fn_addrs, addr) - 1][1]] -= \
                m.block_instructions(addr)  # the return block is the caller's, not the step's
            self.steps.append(self._close(self._compute))
            if self._compute.phase_start:
                self.phase_start_by_function.update(self._in_step)
            self._compute = None
        if self._cycle is not None and addr == self._cycle.ret and m.reg(A.UC_ARM_REG_SP) == self._cycle.sp:
            call = self._close(self._cycle)
            call.phase_start = bool(self.steps) and self.steps[-1].phase_start
            self.cycles.append(call)
            self._cycle = None

    def stack_bytes(self) -> int:
        return self.board.stack_high_water_bytes(self.stack_limit, self.stack_top)

    def summary(self) -> dict:
        def stats(calls: list[Call]) -> dict:
            if not calls:
                return {"count": 0}
            ins = [c.instructions for c in calls]
            est = [c.cycles_estimate() for c in calls]
            return {"count": len(calls), "instructions_max": max(ins), "instructions_mean": statistics.mean(ins),
                    "blocks_max": max(c.blocks for c in calls), "cycles_estimate_max": max(est),
                    "cycles_estimate_mean": statistics.mean(est)}

        n_ps = sum(1 for c in self.steps if c.phase_start) or 1
        by_fn = {k: round(v / n_ps) for k, v in self.phase_start_by_function.most_common(8) if v > 0}
        walking = [c for c in self.cycles if c.instructions > 0]
        out = {"phase_start": stats([c for c in self.steps if c.phase_start]),
               "ordinary": stats([c for c in self.steps if not c.phase_start]),
               "cycle": stats(walking),
               "stack_high_water_bytes": self.stack_bytes(),
               "static_ram_bytes": self.stack_limit - 0x20000000,
               "phase_start_by_function": by_fn}
        if walking:
            worst = max(walking, key=lambda c: c.cycles_estimate())
            out["cycle_worst"] = {"instructions": worst.instructions, "blocks": worst.blocks,
                                  "emulated_us": worst.ticks / 576, "spin_us": worst.spin_ticks / 576,
                                  "sleep_us": worst.sleep_ticks / 576, "stall_us": worst.stall_ticks / 576,
                                  "cpu_us_estimate": worst.cycles_estimate() / CPU_HZ * 1e6}
        return out
