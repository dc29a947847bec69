"""The cm530 image (firmware/.pio/build/cm530/firmware.bin, unmodified) on the emulated STM32F103RE
of cm530emu: it boots from the vector table at 0x08003000, answers HELLO on USART3,
takes a table upload from the real host client (RobotLink over the in-process pyserial URL
cm530emu://NAME), commits it to the emulated flash through the FPEC, and runs it after a reboot;
power cut at FPEC operations of an upload leaves the old table or the new one complete; an erase
aimed at the bootloader stops the run; and it walks the virtual robot through USART1, lock-stepped,
with the Python evaluation's actions and distance.

One upload (module fixture) is shared: the boot/commit/reboot test, the power-cut sweep (which
replays the FPEC operations it recorded) and the walk all start from it."""
from __future__ import annotations

import subprocess
import time
import zlib
from pathlib import Path

import pytest

pytest.importorskip("unicorn")

from cm530emu import Board, BootloaderRegionError, EmulationError, PowerCut, inprocess  # noqa: E402
from cm530emu.board import FLASH_BASE  # noqa: E402
from cm530emu.hostlink import QueueEndpoint  # noqa: E402
from cm530emu.machine import RAM_BASE  # noqa: E402
from cm530emu.paths import cm530_bin, cm530_elf  # noqa: E402
from bipedq_rigs.cm530_power_cuts import check_cut, flash_at_cut, sweep_points, table_in_force  # noqa: E402

from bipedq_core import messages as M  # noqa: E402

IMAGE = cm530_bin()
pytestmark = pytest.mark.skipif(not IMAGE.is_file(), reason=f"{IMAGE} is not built: make -C firmware -f pio.mk build")

TABLE_AREA = 0x08060000
# The power-cut sweep of make test: every FPEC operation of the upload would be ~10,800 boots
# (python -m bipedq.experiments.benchmarks.cm530_emu --sweep-every 1 runs them all). Here: every erase, the first and last
# half-words of each page, the commit record's 12 half-words, and every 100th operation.
SWEEP_STRIDE = 100


def _image() -> bytes:
    return IMAGE.read_bytes()


def _boot(flash: Path, name: str, robot=None, boot_s: float = 0.03, **kw) -> tuple[Board, str]:
    """Power on; run boot_s of emulated time first, so the host's first bytes do not meet a
    USART3 not yet enabled (lost, as on the chip: the client would then wait out a timeout)."""
    board = Board(_image(), flash, robot=robot, pc_link=QueueEndpoint(), **kw)
    if boot_s:
        board.run_for(boot_s)
    return board, inprocess.register(name, board)


def _link(url: str, timeout_s: float = 2.0):
    from bipedq.link.client import RobotLink
    return RobotLink(url, timeout_s=timeout_s, retries=5)


def _table(generation: int, tmp: Path) -> bytes:
    """Generation 1: the firmware_size benchmark's example table; generation 2: SE_short
    everywhere (a constant gait that walks), so the walk starts from the fixture's flash."""
    if generation == 1:
        from bipedq.experiments.benchmarks.firmware_size import example_table
        return example_table(generation=1)
    from bipedq.learners.ktl import Experience
    from bipedq.training import export_table
    (tmp / "se").mkdir(exist_ok=True)
    export_table(tmp / "se" / "table.bin", Experience.constant(WALK_ACTION), generation=generation)
    return (tmp / "se" / "table.bin").read_bytes()


@pytest.fixture(scope="module")
def uploaded(tmp_path_factory):
    """Generation 1 committed, then generation 2 uploaded and committed on top, recording
    every FPEC operation of the second upload. Returns (flash before it, ops, tables, facts)."""
    root = tmp_path_factory.mktemp("cm530emu")
    flash = root / "flash.bin"
    tables = {1: _table(1, root), 2: _table(2, root)}
    board, url = _boot(flash, "up")
    t0 = time.monotonic()
    with _link(url) as link:
        info = link.hello()
        assert info.board == M.Board.CM530 and info.active_generation == 0
        assert link.upload_table(tables[1]).active_generation == 1
    before = flash.read_bytes()
    ops_start = len(board.fpec.ops)
    with _link(url) as link:
        t1 = time.monotonic()
        ack = link.upload_table(tables[2])
        facts = {"upload_wall_s": time.monotonic() - t1, "total_wall_s": time.monotonic() - t0}
        assert ack.status == M.Err.OK and ack.active_generation == 2
    facts.update(emulated_s=board.seconds(), host_overruns=board.usart3.overruns)
    ops = board.fpec.ops[ops_start:]
    assert board.bootloader_intact()
    board.close()
    return {"flash": flash, "before": before, "after": flash.read_bytes(), "ops": ops, "tables": tables,
            "facts": facts, "root": root, "table2_path": root / "se" / "table.bin"}


def test_boot_upload_commit_and_reboot_runs_the_new_table(uploaded):
    ops = uploaded["ops"]
    erases = [op for op in ops if op.kind == "erase"]
    programs = [op for op in ops if op.kind == "program"]
    table = uploaded["tables"][2]
    # 2 KB pages: the record page first, then each page of the table as its first byte lands
    assert len(erases) == 1 + (len(table) + 2047) // 2048
    assert len(programs) == len(table) // 2 + 12  # half-words of the table, then the 24-byte record
    assert all(TABLE_AREA <= op.addr < FLASH_BASE + 512 * 1024 for op in ops)
    print(f"\nupload of {len(table)} B through RobotLink: {uploaded['facts']['upload_wall_s']:.1f} s wall, "
          f"{len(ops)} FPEC operations ({len(erases)} erases); facts {uploaded['facts']}")
    # Power-on again on the same flash file: the committed table is in force.
    board, url = _boot(uploaded["flash"], "reboot")
    try:
        with _link(url) as link:
            info = link.hello()
            assert info.active_generation == 2 and info.active_crc32 == zlib.crc32(table)
            # (the CRC is the firmware's own, computed over the slot at boot; a full read-back
            # through the 57,600-baud link is 7 s here, so the first page is read back)
            assert link.read_table(M.TableReadSource.ACTIVE, length=2048) == table[:2048]
    finally:
        board.close()


def test_replayed_cut_equals_a_real_cut(uploaded, tmp_path):
    # A real cut: the FPEC model stops the run during operation k of the same upload.
    for k in (0, 7, 300):  # the record-page erase, the first page's erase and half-words
        flash = tmp_path / f"cut{k}.bin"
        flash.write_bytes(uploaded["before"])
        board, url = _boot(flash, f"cut{k}", cut_at=k)
        with pytest.raises(PowerCut), _link(url) as link:
            link.upload_table(uploaded["tables"][2])
        board.close()
        assert flash.read_bytes() == flash_at_cut(uploaded["before"], uploaded["ops"], k), f"cut at op {k}"


def test_power_cut_at_fpec_operations_leaves_the_old_table_or_the_new_one_complete(uploaded, tmp_path):
    ops, tables = uploaded["ops"], uploaded["tables"]
    points = sweep_points(ops, SWEEP_STRIDE)
    outcomes = {1: 0, 2: 0}
    flash = tmp_path / "sweep.bin"
    image = _image()
    t0 = time.monotonic()
    for k in points:
        flash.write_bytes(flash_at_cut(uploaded["before"], ops, k))
        outcomes[check_cut(table_in_force(image, flash), tables, k, len(ops), old_generation=1)] += 1
    print(f"\n{len(points)} power cuts of {len(ops)} FPEC operations: {outcomes} (old kept, new complete); "
          f"{time.monotonic() - t0:.1f} s")
    assert outcomes[1] > 0


def test_an_erase_aimed_at_the_bootloader_stops_the_run(tmp_path):
    """The emulator: the FPEC sequence itself, run by the CPU from RAM, aimed at 0x08000800."""
    flash = tmp_path / "f.bin"
    board, _ = _boot(flash, "guard")
    board.run_for(0.02)  # booted: clocks up, so the stub runs on the firmware's own set-up
    stub = _thumb("""
        ldr r0, =0x40022000
        ldr r1, =0x45670123
        str r1, [r0, #4]
        ldr r1, =0xCDEF89AB
        str r1, [r0, #4]
        movs r1, #2
        str r1, [r0, #0x10]
        ldr r1, =0x08000800
        str r1, [r0, #0x14]
        movs r1, #0x42
        str r1, [r0, #0x10]
        b .
    """)
    board.m.uc.mem_write(RAM_BASE + 0x8000, stub)
    board.m.uc.reg_write(__import__("unicorn").arm_const.UC_ARM_REG_PC, RAM_BASE + 0x8000)
    board.m.uc.reg_write(__import__("unicorn").arm_const.UC_ARM_REG_PRIMASK, 1)
    with pytest.raises(BootloaderRegionError, match="0x08000800"):
        board.run_for(0.01)
    assert board.bootloader_intact()
    board.close()


def _run_stub(tmp_path, name: str, asm: str, expect, match: str) -> Board:
    """Boot, then run a Thumb stub from RAM on the firmware's set-up (clocks, pins, USARTs)."""
    from unicorn import arm_const as A
    board, _ = _boot(tmp_path / f"{name}.bin", name)
    board.m.uc.mem_write(RAM_BASE + 0x8000, _thumb(asm))
    board.m.set_reg(A.UC_ARM_REG_PRIMASK, 1)
    board.m.set_reg(A.UC_ARM_REG_PC, (RAM_BASE + 0x8000) | 1)
    with pytest.raises(expect, match=match):
        board.run_for(0.01)
    board.close()
    return board


def test_an_access_to_an_unmodelled_peripheral_stops_the_run_naming_it(tmp_path):
    # ADC1 (RM0008 3.3: 0x40012400) has no model: nothing is silently ignored
    _run_stub(tmp_path, "adc", "ldr r0, =0x40012400\n ldr r1, [r0]\n b .", EmulationError, "0x40012400")


def test_a_bus_byte_sent_without_the_tx_enable_stops_the_run(tmp_path):
    # PB4 low (BSRR reset bit 20), then a byte into USART1's DR: it would never reach the servos
    _run_stub(tmp_path, "dir", """
        ldr r0, =0x40010C10
        ldr r1, =0x00100000
        str r1, [r0]
        ldr r0, =0x40013804
        movs r1, #0xFF
        str r1, [r0]
        b .""", EmulationError, "TX enable")


def test_the_firmware_refuses_flash_operations_outside_its_table_area(tmp_path):
    """The firmware's own guard (boards/cm530/f1_flash.c): its erase and program functions,
    called on the image with offsets that reach below the table area, return -1 without any
    FPEC operation."""
    from cm530emu.budget import elf_symbols
    sym = elf_symbols(cm530_elf(IMAGE), {"flash_erase_page", "flash_program"})
    flash = tmp_path / "f.bin"
    board, _ = _boot(flash, "fwguard")
    board.run_for(0.02)
    aimed = (FLASH_BASE + 0x800 - TABLE_AREA) & 0xFFFFFFFF  # area_base + off = 0x08000800
    assert _call(board, sym["flash_erase_page"], [0, aimed]) == 0xFFFFFFFF
    assert _call(board, sym["flash_program"], [0, aimed, RAM_BASE, 2]) == 0xFFFFFFFF
    assert board.fpec.ops == [] and board.bootloader_intact()
    board.close()


def _call(board: Board, fn: int, args: list[int]) -> int:
    """Call a firmware function on the emulated core (AAPCS: r0-r3, return in r0)."""
    from unicorn import arm_const as A
    uc = board.m.uc
    ret = RAM_BASE + 0x9000
    uc.mem_write(ret, b"\xfe\xe7")  # b .
    for reg, v in zip((A.UC_ARM_REG_R0, A.UC_ARM_REG_R1, A.UC_ARM_REG_R2, A.UC_ARM_REG_R3), args):
        uc.reg_write(reg, v)
    uc.reg_write(A.UC_ARM_REG_LR, ret | 1)
    uc.reg_write(A.UC_ARM_REG_PRIMASK, 1)
    uc.reg_write(A.UC_ARM_REG_PC, fn | 1)
    board.run_until(lambda: board.m.pc() == ret, timeout_s=0.5)
    return uc.reg_read(A.UC_ARM_REG_R0)


def _thumb(asm: str) -> bytes:
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        src, obj, out = Path(d, "s.s"), Path(d, "s.o"), Path(d, "s.bin")
        src.write_text(".syntax unified\n.thumb\n" + asm + "\n.ltorg\n")
        subprocess.run(["arm-none-eabi-as", "-mcpu=cortex-m3", "-mthumb", str(src), "-o", str(obj)], check=True)
        subprocess.run(["arm-none-eabi-objcopy", "-O", "binary", str(obj), str(out)], check=True)
        return out.read_bytes()


def test_hse_that_never_starts_falls_back_to_the_hsi_pll_and_keeps_both_links(tmp_path):
    """No crystal: the firmware runs the PLL from HSI / 2 (64 MHz), so USART1 still makes
    1 Mbps (from 8 MHz it cannot: the emulator stops on BRR 8) and USART3 57,600 baud."""
    from sim2d.virtual_robot import VirtualRobot
    robot = VirtualRobot("loop://", terrain="flat", seed=0)
    board, url = _boot(tmp_path / "f.bin", "nohse", robot=robot, hse_starts=False, bootloader_pll=False,
                       boot_s=0.6)  # the firmware waits ~0.4 s for HSERDY at 8 MHz
    try:
        with _link(url, timeout_s=5.0) as link:
            assert link.hello().board == M.Board.CM530
        board.run_for(0.05)  # idle cycles read both foot boards over the bus
        assert board.rcc.hse_failed_reads > 0, "the firmware never waited for HSERDY"
        assert board.m.hclk_hz == 64_000_000
        assert board.bus.bytes_in > 0 and board.bus.bytes_lost == 0
    finally:
        board.close()


WALK_PHASES = 20
WALK_ACTION = 14  # SE_short


def test_short_walk_takes_the_python_evaluations_actions(uploaded, tmp_path):
    """Closed loop through the emulated USART1 and the direction pins, lock-stepped on
    sim2d's VirtualRobot: the fixture's committed table (SE_short everywhere) walks WALK_PHASES
    phases with the Python evaluation's actions, phase count and distance (compared with ==)."""
    import shutil

    from sim2d.virtual_robot import VirtualRobot

    from bipedq.evaluate import evaluate_table
    from bipedq.hil import walk
    from bipedq.tablefile import read_table_file

    python = evaluate_table(read_table_file(uploaded["table2_path"]), "flat", seed=0, max_steps=WALK_PHASES)
    robot = VirtualRobot("loop://", terrain="flat", seed=0)
    distance = []
    robot.on_period.append(lambda r: distance.append(float(r.distance_m)))
    flash = tmp_path / "walk.bin"
    shutil.copy(uploaded["after"] and uploaded["flash"], flash)
    board, url = _boot(flash, "walk", robot=robot)

    class Rig:  # what hil.walk() asks of a rig
        class robot:
            @staticmethod
            def distance_after(k):
                return distance[k - 1] if k else 0.0

        class firmware:
            @staticmethod
            def check_alive():
                pass

    try:
        with _link(url) as link:
            assert link.hello().active_generation == 2
            t_walk = time.monotonic()
            hil = walk(Rig, link, WALK_PHASES)
            walk_s = time.monotonic() - t_walk
    finally:
        board.close()
    print(f"\ncm530-emu walk: {hil.steps} phases ({hil.walk_cycles} cycles) in {walk_s:.1f} s wall "
          f"({walk_s / max(1, hil.cycles) * 1000:.1f} ms per cycle), distance {hil.distance_m:.4f} m vs "
          f"Python {python.distance_m:.4f} m; bus {board.bus}")
    assert hil.steps > 0 and hil.missed_frames == 0
    assert hil.actions == python.actions
    assert hil.steps == python.steps and hil.fallen == python.fallen
    assert hil.distance_m == python.distance_m
    assert board.bus.bytes_lost == 0


def test_bipedq_hil_rig_runs_the_emulated_cm530(uploaded):
    """`bipedq hil --firmware cm530-emu`: HilRig with the emulator's process as firmware and robot
    (host link on the rig's pty through its fault proxy), a short walk beside the Python one."""
    from bipedq.hil import run_hil
    cmp, facts = run_hil("cm530-emu", uploaded["table2_path"], "flat", 4, seed=0)
    print(f"\nbipedq hil --firmware cm530-emu: {cmp.hil.steps} phases, upload {facts['upload_s']:.1f} s, "
          f"board {facts['board']}")
    assert facts["board"] == "cm530"
    assert cmp.hil.actions == cmp.python.actions and cmp.hil.steps == cmp.python.steps == 4
    assert cmp.hil.distance_m == cmp.python.distance_m
