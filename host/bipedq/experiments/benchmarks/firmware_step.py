"""Firmware control step in instructions (callgrind, native build) and the 100 Hz / 1 Mbps bus budget of one cycle.

firmware/test/bench/bench_step.c walks the core on the in-memory fake bus to a phase start,
then runs one step with callgrind's collection toggled on around it (client requests), so the
count is exactly that step's instructions on x86-64 at -O2:

  phase_start  bq_robot_compute at a phase's first cycle: perceive, greedy argmax over the Q row
               read from flash, bias mean, 18 goal positions (the worst case; target <= 3,000)
  mid_phase    bq_robot_compute inside a phase: perception only, the phase's goals hold
  cycle        a whole bq_robot_cycle: the three bus requests, parsing the replies, the
               SYNC_WRITE and a TELEMETRY frame (includes the fake bus's own instructions)

The bus budget is arithmetic from the robot profile: bytes of one cycle's packets at 10 bits a
byte, plus each reply's return delay, against the control period.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from bipedq import paths
from bipedq.errors import UserError
from bipedq_core import profile as P

TARGET_INSTRUCTIONS = 3000
STEPS = ("phase_start", "mid_phase", "cycle")
AX12_DEFAULT_RETURN_DELAY_US = 500  # return delay register 250 x 2 us (ROBOTIS e-manual)


def build(out_dir: Path) -> Path:
    fw = paths.FIRMWARE
    sources = sorted(str(p) for p in [*(fw / "core").glob("*.c"), *(fw / "core" / "gen").glob("*.c")])
    sources += [str(fw / "test" / n) for n in ("fake_robot.c", "emu_flash.c", "table_builder.c")]
    sources.append(str(fw / "test" / "bench" / "bench_step.c"))
    exe = out_dir / "bench_step"
    cmd = ["gcc", "-std=c11", "-O2", f"-I{fw / 'core'}", f"-I{fw / 'hal'}", f"-I{fw / 'test'}", "-o", str(exe),
           *sources]
    subprocess.run(cmd, check=True)
    return exe


def instructions(exe: Path, step: str, out_dir: Path) -> int:
    out_file = out_dir / f"callgrind.{step}"
    subprocess.run(["valgrind", "--tool=callgrind", "--collect-atstart=no", f"--callgrind-out-file={out_file}",
                    str(exe), step], check=True, capture_output=True, text=True)
    match = re.search(r"^summary:\s+(\d+)", out_file.read_text(), re.MULTILINE)
    if not match:
        raise UserError(f"callgrind wrote no summary in {out_file}")
    return int(match.group(1))


def bus_budget() -> list[str]:
    """One cycle's Dynamixel traffic: READ both foot boards, READ one servo, one SYNC_WRITE."""
    read_request = 8  # FF FF id 4 READ addr n checksum
    foot_reply = 6 + P.BUS_FOOT_READ_BYTES
    servo_reply = 6 + 2
    sync_write = 4 + 3 + 3 * P.ROBOT_SERVO_COUNT + 1
    total = 2 * (read_request + foot_reply) + (read_request + servo_reply) + sync_write
    wire_us = total * 10 * 1_000_000 // P.BUS_BAUD  # 8N1: 10 bits a byte
    period_us = P.ROBOT_CONTROL_PERIOD_MS * 1000
    delayed_us = wire_us + 3 * AX12_DEFAULT_RETURN_DELAY_US
    return [
        f"bus per cycle: {total} bytes (2 foot READs {read_request}+{foot_reply}, servo READ "
        f"{read_request}+{servo_reply}, SYNC_WRITE {sync_write}) = {wire_us} us at {P.BUS_BAUD} baud",
        f"  with return delay 0: {wire_us} us = {100 * wire_us / period_us:.1f}% of the {period_us} us period",
        f"  with the AX-12 default return delay (500 us x 3 replies): {delayed_us} us = "
        f"{100 * delayed_us / period_us:.1f}% of the period",
    ]


def run(args) -> int:
    if shutil.which("valgrind") is None or shutil.which("gcc") is None:
        raise UserError("firmware_step needs gcc and valgrind (make setup installs them)")
    with tempfile.TemporaryDirectory(prefix="bq-step-") as tmp:
        exe = build(Path(tmp))
        counts = {step: instructions(exe, step, Path(tmp)) for step in STEPS}
    print(f"control step, phase start (forces in -> 18 goals out): {counts['phase_start']} instructions "
          f"(target <= {TARGET_INSTRUCTIONS})")
    print(f"control step, inside a phase:                          {counts['mid_phase']} instructions")
    print(f"whole cycle with bus packets and telemetry (fake bus): {counts['cycle']} instructions")
    for line in bus_budget():
        print(line)
    return 0 if counts["phase_start"] <= TARGET_INSTRUCTIONS else 1


if __name__ == "__main__":
    raise SystemExit(run(None))
