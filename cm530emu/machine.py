"""The Cortex-M3 core of the emulated CM-530: unicorn for the instructions, Python for what
unicorn lacks on M-profile (time, SysTick, the NVIC, exception entry and return, WFI).

Time. One clock in ticks of 1/576 MHz (8 ticks per cycle at 72 MHz, 72 at the 8 MHz HSI,
10,000 per bit at 57,600 baud, 576 per bit at 1 Mbps), advanced by the instructions executed
(counted per basic block by a block hook: exact, ~0.6 us of Python per block) at one cycle per
instruction, and by warps: an erase that stalls the bus, a status register polled in a loop
(`spin`), WFI (the core sleeps until the next scheduled event). So a wait costs one Python call,
not a loop of emulated instructions, and the run stays deterministic: every device event is
scheduled in emulated time, none in wall time, except host-link bytes, which are taken as they
come.

Exceptions (ARMv7-M ARM, B1.5.6 exception entry, B1.5.8 exception return): entry pushes the
8-word frame (8-byte aligned, bit 9 of the stacked xPSR as STKALIGN does), sets LR to
EXC_RETURN 0xFFFFFFF9 and PC from the vector table at VTOR; a handler's return to EXC_RETURN
raises QEMU's exception-exit interrupt (UC_HOOK_INTR, number 8), where the frame is popped here.
Both happen inside the hooks (PC written there), so the core does not leave unicorn for them.
All interrupts run at the reset priority (the firmware sets none), so none preempts another and
a pending one is taken, lowest exception number first, when PRIMASK is clear and no handler is
active. Taking an interrupt only between basic blocks delays it by a few instructions, as the
core's own pipeline does.

SysTick (ARMv7-M ARM B3.3) and the NVIC (B3.4) and the SCB registers the firmware uses (CPUID,
ICSR, VTOR) are modelled in the system control space; anything else there stops the run.
"""
from __future__ import annotations

import ctypes
import heapq
import struct
from dataclasses import dataclass, field
from typing import Callable

from unicorn import (UC_ARCH_ARM, UC_HOOK_BLOCK, UC_HOOK_CODE, UC_HOOK_INTR,
                     UC_HOOK_MEM_UNMAPPED, UC_HOOK_MEM_WRITE_PROT,
                     UC_MEM_FETCH_UNMAPPED, UC_MEM_READ_UNMAPPED, UC_MEM_WRITE_UNMAPPED, UC_MODE_MCLASS,
                     UC_MODE_THUMB, UC_PROT_EXEC, UC_PROT_READ, UC_PROT_ALL, Uc, UcError)
from unicorn import arm_const as A
import unicorn.unicorn_py3.unicorn as _ucpy

TICKS_PER_S = 576_000_000          # the emulator's clock unit: 1/576 MHz
FLASH_BASE = 0x08000000
FLASH_BYTES = 512 * 1024           # STM32F103RE
RAM_BASE = 0x20000000
RAM_BYTES = 64 * 1024
PPB_BASE = 0xE000E000              # system control space: SysTick, NVIC, SCB
EXC_RETURN_THREAD_MSP = 0xFFFFFFF9
EXCP_EXCEPTION_EXIT = 8            # QEMU's exception number for a return to EXC_RETURN
SYSTICK_EXC = 15
IRQ_BASE_EXC = 16
F103_IRQS = 60
CPUID_CORTEX_M3_R1P1 = 0x411FC231  # PM0056: the STM32F10x core's CPUID
WFI = 0xBF30


class EmulationError(Exception):
    """The run stopped: the firmware did something the model refuses, or that has no model
    (an unmodelled address, a write to the bootloader, a fault). The message names it."""


class BootloaderRegionError(EmulationError):
    """An erase or write aimed at 0x08000000-0x08002FFF, the ROBOTIS bootloader."""


class PowerCut(Exception):
    """Raised by a device to stop the run as a power cut would (not a failure)."""


def thumb_instruction_count(code: bytes) -> int:
    """Instructions in a run of Thumb code: a half-word whose top five bits are 0b11101,
    0b11110 or 0b11111 starts a 32-bit instruction (ARMv7-M ARM A5.1)."""
    n = i = 0
    while i + 1 < len(code):
        hw = code[i] | code[i + 1] << 8
        i += 4 if (hw >> 11) in (0x1D, 0x1E, 0x1F) else 2
        n += 1
    return n


@dataclass
class Stats:
    blocks: int = 0           # instructions are Machine.instr
    interrupts: int = 0
    sleep_ticks: int = 0       # time in WFI
    stall_ticks: int = 0       # time the bus stalled (flash erase / program)
    spin_ticks: int = 0        # time skipped in polling loops (the CPU was busy waiting)


@dataclass(order=True)
class _Event:
    t: int
    seq: int
    fn: Callable[[], None] = field(compare=False)


class SysTick:
    """SYST_CSR/RVR/CVR/CALIB (ARMv7-M ARM B3.3.2). The counter is computed from time, not
    stepped: after a write to CVR (or enable) at t0 it reloads RVR at the next clock and
    wraps to 0 every RVR + 1 clocks, setting COUNTFLAG and pending the exception (TICKINT)."""

    CALIB = 9000  # RM0008 7.2: SysTick calibration 9000 (1 ms at HCLK/8 = 9 MHz)

    def __init__(self, m: "Machine"):
        self.m = m
        self.csr = 0
        self.rvr = 0
        self.t0 = 0
        self.countflag = False
        self.event: _Event | None = None

    def clock_ticks(self) -> int:
        hclk = self.m.hclk_hz if self.csr & 4 else self.m.hclk_hz // 8  # CLKSOURCE: HCLK or HCLK/8
        return max(1, round(TICKS_PER_S / hclk))

    def _clocks_since_t0(self) -> int:
        return (self.m.now() - self.t0) // self.clock_ticks()

    def cvr(self) -> int:
        if not self.csr & 1:
            return 0
        k = self._clocks_since_t0()
        return 0 if k == 0 else self.rvr - ((k - 1) % (self.rvr + 1))

    def _reschedule(self) -> None:
        if self.event is not None:
            self.m.cancel(self.event)
            self.event = None
        if self.csr & 1 and self.rvr > 0:
            period = (self.rvr + 1) * self.clock_ticks()
            k = self._clocks_since_t0()
            n = k // (self.rvr + 1) + 1
            self.event = self.m.schedule(self.t0 + n * period, self._wrap)

    def _wrap(self) -> None:
        self.countflag = True
        if self.csr & 2:
            self.m.pend(SYSTICK_EXC)
        self.event = None
        self._reschedule()

    def clock_changed(self) -> None:
        """HCLK changed under a running counter: keep the count, re-anchor it (approximation)."""
        if self.csr & 1:
            value = self.cvr()
            self.t0 = self.m.now() - (self.rvr - value + 1) * self.clock_ticks()
            self._reschedule()

    def read(self, off: int) -> int:
        if off == 0x0:
            v = self.csr | (0x10000 if self.countflag else 0)
            self.countflag = False  # COUNTFLAG clears on read
            return v
        if off == 0x4:
            return self.rvr
        if off == 0x8:
            return self.cvr()
        if off == 0xC:
            return self.CALIB
        raise KeyError(off)

    def write(self, off: int, value: int) -> None:
        if off == 0x0:
            if value & ~0x7:
                raise EmulationError(f"SYST_CSR write 0x{value:08X}: only ENABLE, TICKINT, CLKSOURCE are modelled")
            was = self.csr & 1
            self.csr = value & 7
            if (value & 1) and not was:
                self.t0 = self.m.now()
            self._reschedule()
        elif off == 0x4:
            self.rvr = value & 0xFFFFFF
            self._reschedule()
        elif off == 0x8:
            self.t0 = self.m.now()  # any write clears the counter and COUNTFLAG
            self.countflag = False
            self._reschedule()
        else:
            raise KeyError(off)


class Machine:
    """The core, memory map, clock, scheduler and interrupt controller. Devices register
    MMIO blocks with map_device(); a Board (board.py) wires the CM-530's."""

    def __init__(self, flash_buffer, stats: Stats | None = None):
        self.uc = Uc(UC_ARCH_ARM, UC_MODE_THUMB | UC_MODE_MCLASS)
        self.stats = stats or Stats()
        # Flash: read/execute only, so every CPU store to it reaches the FPEC model
        # (UC_HOOK_MEM_WRITE_PROT: the store is skipped unless the model writes it).
        self._flash_buffer = flash_buffer
        self._flash_c = (ctypes.c_char * FLASH_BYTES).from_buffer(flash_buffer)  # keeps the mapping alive
        self._flash_ptr = ctypes.addressof(self._flash_c)
        self.uc.mem_map_ptr(FLASH_BASE, FLASH_BYTES, UC_PROT_READ | UC_PROT_EXEC, self._flash_ptr)
        self.uc.mem_map(RAM_BASE, RAM_BYTES, UC_PROT_ALL)
        self.flash_write_hook: Callable[[int, int, int], None] | None = None
        self.uc.hook_add(UC_HOOK_MEM_WRITE_PROT, self._on_write_prot)
        self.uc.hook_add(UC_HOOK_MEM_UNMAPPED, self._on_unmapped)
        # The block hook runs for every basic block: registered on the C API directly, without
        # the binding's per-call wrappers (about a third of its cost).
        self._uch = self.uc._uch
        self._reg_buf = ctypes.c_uint32()
        self._reg_ptr = ctypes.cast(ctypes.byref(self._reg_buf), ctypes.c_void_p)
        self._mmio_cbs: list = []
        self._block_cb = _ucpy.HOOK_CODE_CFUNC(self._on_block_raw)
        handle = _ucpy.uc_hook_h()
        status = _ucpy.uclib.uc_hook_add(self.uc._uch, ctypes.byref(handle), UC_HOOK_BLOCK, self._block_cb,
                                         ctypes.c_void_p(0), ctypes.c_uint64(1), ctypes.c_uint64(0))
        if status:
            raise UcError(status)
        self.uc.hook_add(UC_HOOK_INTR, self._on_intr)
        self._block_instr: dict[tuple[int, int], int] = {}
        # time
        self.hclk_hz = 8_000_000
        self.cycle_ticks = TICKS_PER_S // self.hclk_hz
        self.instr = 0
        self._t_base = 0
        self._instr_base = 0
        self._events: list[_Event] = []
        self._seq = 0
        self._stop_at_instr = 1 << 62
        self._attention = False
        self._last_block = 0
        # interrupts
        self.vtor = 0
        self.enabled = 0          # NVIC_ISER bits, IRQ n -> bit n
        self.pending: set[int] = set()    # exception numbers pended (SysTick, latched IRQs)
        self.irq_levels: dict[int, Callable[[], bool]] = {}  # IRQ -> line asserted (level)
        self.active = 0           # exception number being handled, 0 in thread mode
        self.systick = SysTick(self)
        self.failure: EmulationError | None = None
        self._mmio_last = (None, 0, 0, 0)
        self.on_block_hooks: list[Callable[[int], None]] = []  # for profiling (budget.py)
        self.on_mmio: Callable[[], None] | None = None        # called before every device access
        self.service: Callable[[], None] | None = None        # called at every event (host links)
        self.idle: Callable[[int | None], bool] | None = None  # see run()
        self.stop_requested = False
        self.map_device(PPB_BASE, 0x1000, "SCS", self._scs_read, self._scs_write)

    # ---- time ------------------------------------------------------------------------------

    def now(self) -> int:
        return self._t_base + (self.instr - self._instr_base) * self.cycle_ticks

    def advance_to(self, t: int) -> int:
        """Warp the clock forward to t (no-op if already there); returns the ticks skipped."""
        now = self.now()
        if t <= now:
            return 0
        self._t_base, self._instr_base = t, self.instr
        self._update_stop()
        return t - now

    def set_hclk(self, hz: int) -> None:
        if hz == self.hclk_hz:
            return
        self._t_base, self._instr_base = self.now(), self.instr
        self.hclk_hz = hz
        self.cycle_ticks = max(1, round(TICKS_PER_S / hz))
        self.systick.clock_changed()
        self._update_stop()

    def schedule(self, t: int, fn: Callable[[], None]) -> _Event:
        self._seq += 1
        ev = _Event(max(t, self.now()), self._seq, fn)
        heapq.heappush(self._events, ev)
        self._update_stop()
        return ev

    def cancel(self, ev: _Event) -> None:
        ev.fn = _noop

    def next_event_t(self) -> int | None:
        while self._events and self._events[0].fn is _noop:
            heapq.heappop(self._events)
        return self._events[0].t if self._events else None

    def run_due(self) -> None:
        """Run every event due by now, in time order."""
        events = self._events
        if not events or events[0].t > self.now():
            return
        while events and events[0].t <= self.now():
            heapq.heappop(events).fn()
        self._update_stop()

    def _update_stop(self) -> None:
        t = self.next_event_t()
        if t is None:
            self._stop_at_instr = 1 << 62
        else:
            self._stop_at_instr = self._instr_base + max(0, -(-(t - self._t_base) // self.cycle_ticks))

    def spin(self, key, value: int) -> None:
        """A device register read. When the same basic block, entered again within a few
        instructions, reads the same value from the same register, the CPU is polling it: skip
        to the next event (the end of the wait it spins in). Two reads in one pass of a block
        are not a poll."""
        here = (key, self._last_block)
        last_here, last_value, last_instr, last_blocks = self._mmio_last
        if (last_here == here and last_value == value and self.stats.blocks != last_blocks
                and self.instr - last_instr <= 64):
            t = self.next_event_t()
            if t is not None:
                self.stats.spin_ticks += self.advance_to(t)
                self.run_due()
        self._mmio_last = (here, value, self.instr, self.stats.blocks)

    # ---- interrupts --------------------------------------------------------------------------

    def pend(self, exc: int) -> None:
        self.pending.add(exc)
        self._attention = True

    def irq_changed(self) -> None:
        """A device's interrupt line may have changed: look again at the next block."""
        self._attention = True

    def _ready_exceptions(self) -> list[int]:
        ready = [e for e in self.pending if e < IRQ_BASE_EXC or self.enabled >> (e - IRQ_BASE_EXC) & 1]
        for irq, asserted in self.irq_levels.items():
            if self.enabled >> irq & 1 and asserted():
                ready.append(IRQ_BASE_EXC + irq)
        return sorted(set(ready))

    _FRAME_REGS = (A.UC_ARM_REG_R0, A.UC_ARM_REG_R1, A.UC_ARM_REG_R2, A.UC_ARM_REG_R3, A.UC_ARM_REG_R12,
                   A.UC_ARM_REG_LR)

    def _take_exception(self, exc: int, return_pc: int) -> None:
        uc = self.uc
        vector_addr = self.vtor + 4 * exc
        if not (FLASH_BASE + 0x3000 <= vector_addr < FLASH_BASE + FLASH_BYTES) and not (
                RAM_BASE <= vector_addr < RAM_BASE + RAM_BYTES):
            raise EmulationError(f"exception {exc} taken through the vector table at VTOR 0x{self.vtor:08X}, "
                                 "which is not the application's (the bootloader's table, or none)")
        handler = struct.unpack("<I", uc.mem_read(vector_addr, 4))[0]
        if not handler & 1:
            raise EmulationError(f"vector {exc} at 0x{vector_addr:08X} is 0x{handler:08X}: not a Thumb address "
                                 "(a UsageFault on the chip)")
        regs = [self.reg(r) for r in self._FRAME_REGS]
        xpsr, sp = self.reg(A.UC_ARM_REG_XPSR), self.reg(A.UC_ARM_REG_SP)
        xpsr = (xpsr & ~0x1FF) | (1 << 24)  # thread mode: IPSR 0; T bit
        align = sp & 4
        sp = (sp - 32) & ~7
        if align:
            xpsr |= 1 << 9
        if sp < RAM_BASE:
            raise EmulationError(f"stack overflow at exception entry: SP 0x{sp:08X} below RAM")
        uc.mem_write(sp, struct.pack("<8I", *regs, return_pc & ~1, xpsr))
        self.set_reg(A.UC_ARM_REG_SP, sp)
        self.set_reg(A.UC_ARM_REG_LR, EXC_RETURN_THREAD_MSP)
        self.set_reg(A.UC_ARM_REG_IPSR, exc)
        self.set_reg(A.UC_ARM_REG_PC, handler | 1)
        self.pending.discard(exc)
        self.active = exc
        self.stats.interrupts += 1

    def _return_from_exception(self) -> None:
        uc = self.uc
        pc, sp = self.reg(A.UC_ARM_REG_PC), self.reg(A.UC_ARM_REG_SP)
        if (pc | 1) != EXC_RETURN_THREAD_MSP or not self.active:
            raise EmulationError(f"exception return to 0x{pc | 1:08X} with exception {self.active} active: "
                                 "only returns to thread mode on the main stack are modelled")
        frame = struct.unpack("<8I", uc.mem_read(sp, 32))
        for reg, v in zip(self._FRAME_REGS, frame[:6]):
            self.set_reg(reg, v)
        xpsr = frame[7]
        self.set_reg(A.UC_ARM_REG_SP, sp + 32 + (4 if xpsr & (1 << 9) else 0))
        self.set_reg(A.UC_ARM_REG_IPSR, 0)
        self.set_reg(A.UC_ARM_REG_XPSR_NZCVQ, xpsr & 0xF8000000)
        self.set_reg(A.UC_ARM_REG_PC, frame[6] | 1)
        self.active = 0
        self._attention = True

    def _deliver(self, return_pc: int) -> bool:
        """Take the first ready exception if the core can (PRIMASK clear, none active)."""
        ready = self._ready_exceptions()
        if not ready or self.active:
            self._attention = False
            return False
        if self.reg(A.UC_ARM_REG_PRIMASK):
            self._attention = True  # look again after every block until CPSIE / MSR clears it
            return False
        self._take_exception(ready[0], return_pc)
        self._attention = False
        return True

    # ---- hooks -------------------------------------------------------------------------------

    def _on_block_raw(self, _uch, addr, size, _ud):
        try:
            self._on_block(self.uc, addr, size)
        except BaseException as e:  # noqa: BLE001  (a ctypes callback must not raise)
            self._stop_with(e if isinstance(e, (EmulationError, PowerCut))
                            else EmulationError(f"emulator error in the block hook: {type(e).__name__}: {e}"))

    def _on_block(self, uc, addr, size):
        n = self._block_instr.get(addr)
        if n is None or n[1] != size:
            n = self._block_instr[addr] = (thumb_instruction_count(bytes(uc.mem_read(addr, size))), size)
        if self.instr >= self._stop_at_instr or self._attention:
            try:
                self.run_due()
                if self.service is not None:
                    self.service()
                if self._deliver(addr):
                    return  # PC moved to the handler: this block has not run
            except (EmulationError, PowerCut) as e:
                self._stop_with(e)
                return
            if self.stop_requested:
                uc.emu_stop()
                return
        self.instr += n[0]
        self.stats.blocks += 1
        self._last_block = addr
        if self.on_block_hooks:
            for hook in self.on_block_hooks:
                hook(addr)

    def block_instructions(self, addr: int) -> int:
        return self._block_instr[addr][0]

    def _on_intr(self, uc, intno, _ud):
        if intno == EXCP_EXCEPTION_EXIT:
            try:
                self._return_from_exception()
            except EmulationError as e:
                self._stop_with(e)
            return
        self._stop_with(EmulationError(f"CPU exception {intno} (a fault) near PC 0x{self.pc():08X}"))

    def _on_wfi(self, uc, addr, size, _ud):
        """WFI: sleep until the next event; wake on any enabled pending interrupt, even masked
        (ARMv7-M B1.5.19). The instruction is then skipped (PC written past it)."""
        try:
            if not self._ready_exceptions():
                t_next = self.next_event_t()
                if self.idle is None or self.idle(t_next):
                    if t_next is None:
                        raise EmulationError(f"WFI at PC 0x{addr:08X} with no interrupt that could ever wake it")
                    self.stats.sleep_ticks += self.advance_to(t_next)
                self.run_due()
                if self.service is not None:
                    self.service()
            self.set_reg(A.UC_ARM_REG_PC, (addr + 2) | 1)
            self._attention = True
        except (EmulationError, PowerCut) as e:
            self._stop_with(e)

    def _stop_with(self, e) -> None:
        if isinstance(e, PowerCut):
            self.power_cut = e
        elif self.failure is None:
            self.failure = e
        self.uc.emu_stop()

    def hook_wfi(self, code: bytes, base: int) -> None:
        """A code hook on every WFI of the image (half-words 0xBF30; a data match never runs)."""
        for off in range(0, len(code) - 1, 2):
            if code[off] | code[off + 1] << 8 == WFI:
                self.uc.hook_add(UC_HOOK_CODE, self._on_wfi, None, base + off, base + off)

    def _on_unmapped(self, uc, access, addr, size, value, _ud):
        kind = {UC_MEM_READ_UNMAPPED: "read of", UC_MEM_WRITE_UNMAPPED: "write to",
                UC_MEM_FETCH_UNMAPPED: "instruction fetch from"}.get(access, "access to")
        region = ("an unmodelled peripheral address" if 0x40000000 <= addr < 0x60000000 or addr >= 0xE0000000
                  else "an address with no memory")
        self.fail(EmulationError(f"{kind} {region} 0x{addr:08X} ({size} bytes) near PC 0x{self.pc():08X}"))
        return False

    def _on_write_prot(self, uc, access, addr, size, value, _ud):
        if FLASH_BASE <= addr < FLASH_BASE + FLASH_BYTES and self.flash_write_hook is not None:
            try:
                self.flash_write_hook(addr, size, value)  # writes what the chip would, or raises
            except (EmulationError, PowerCut) as e:
                self._stop_with(e)
            return True  # the CPU's own store is skipped
        self.fail(EmulationError(f"write to read-only memory 0x{addr:08X}"))
        return False

    def fail(self, err: EmulationError) -> None:
        if self.failure is None:
            self.failure = err
        self.uc.emu_stop()

    def pc(self) -> int:
        return self.reg(A.UC_ARM_REG_PC)

    def reg(self, reg: int) -> int:
        """A 32-bit core register through the C API (the binding's reg_read costs ~5x more)."""
        _ucpy.uclib.uc_reg_read(self._uch, reg, self._reg_ptr)
        return self._reg_buf.value

    def set_reg(self, reg: int, value: int) -> None:
        self._reg_buf.value = value & 0xFFFFFFFF
        _ucpy.uclib.uc_reg_write(self._uch, reg, self._reg_ptr)

    # ---- devices -----------------------------------------------------------------------------

    def map_device(self, base: int, size: int, name: str, read: Callable[[int, int], int],
                   write: Callable[[int, int, int], None]) -> None:
        """An MMIO block: read(offset, size) -> value, write(offset, size, value). A KeyError
        from either means an unmodelled register: the run stops naming the address."""
        machine = self

        def on_read(uc, off, size, _ud):
            if machine.on_mmio:
                machine.on_mmio()
            machine.run_due()
            try:
                return read(off, size)
            except KeyError:
                machine.fail(EmulationError(f"read of unmodelled register {name} 0x{base + off:08X} "
                                            f"near PC 0x{machine.pc():08X}"))
                return 0
            except (EmulationError, PowerCut) as e:
                machine._stop_with(e)
                return 0

        def on_write(uc, off, size, value, _ud):
            if machine.on_mmio:
                machine.on_mmio()
            machine.run_due()
            try:
                write(off, size, value)
            except KeyError:
                machine.fail(EmulationError(f"write of 0x{value:X} to unmodelled register {name} "
                                            f"0x{base + off:08X} near PC 0x{machine.pc():08X}"))
            except (EmulationError, PowerCut) as e:
                machine._stop_with(e)

        def raw_read(_uch, off, size, _ud):
            try:
                return on_read(None, off, size, None)
            except BaseException as e:  # noqa: BLE001  (a ctypes callback must not raise)
                machine._stop_with(EmulationError(f"emulator error reading {name}: {type(e).__name__}: {e}"))
                return 0

        def raw_write(_uch, off, size, value, _ud):
            try:
                on_write(None, off, size, value, None)
            except BaseException as e:  # noqa: BLE001
                machine._stop_with(EmulationError(f"emulator error writing {name}: {type(e).__name__}: {e}"))

        # On the C API directly, as the block hook (the binding adds two Python layers per access).
        cbs = (_ucpy.MMIO_READ_CFUNC(raw_read), _ucpy.MMIO_WRITE_CFUNC(raw_write))
        self._mmio_cbs.append(cbs)
        status = _ucpy.uclib.uc_mmio_map(self._uch, base, size, ctypes.cast(cbs[0], ctypes.c_void_p), None,
                                         ctypes.cast(cbs[1], ctypes.c_void_p), None)
        if status:
            raise UcError(status)

    power_cut: PowerCut | None = None

    def _scs_read(self, off: int, size: int) -> int:
        if 0x10 <= off < 0x20:
            v = self.systick.read(off - 0x10)
            if off == 0x10:
                self.spin(("SYST_CSR",), v & 0x10000)
            return v
        if 0x100 <= off < 0x108:  # NVIC_ISER0/1
            return (self.enabled >> (32 * ((off - 0x100) // 4))) & 0xFFFFFFFF
        if 0x180 <= off < 0x188:  # NVIC_ICER0/1
            return (self.enabled >> (32 * ((off - 0x180) // 4))) & 0xFFFFFFFF
        if 0x200 <= off < 0x208:  # NVIC_ISPR0/1
            word = (off - 0x200) // 4
            return sum(1 << (e - IRQ_BASE_EXC - 32 * word) for e in self.pending
                       if 0 <= e - IRQ_BASE_EXC - 32 * word < 32)
        if off == 0xD00:
            return CPUID_CORTEX_M3_R1P1
        if off == 0xD04:  # ICSR: VECTACTIVE, VECTPENDING, PENDSTSET
            ready = self._ready_exceptions()
            return (self.active & 0x1FF) | ((ready[0] if ready else 0) << 12) | \
                ((1 << 26) if SYSTICK_EXC in self.pending else 0)
        if off == 0xD08:
            return self.vtor
        raise KeyError(off)

    def _scs_write(self, off: int, size: int, value: int) -> None:
        if 0x10 <= off < 0x20:
            return self.systick.write(off - 0x10, value)
        if 0x100 <= off < 0x108:
            self.enabled |= value << (32 * ((off - 0x100) // 4))
            self.enabled &= (1 << F103_IRQS) - 1
            self._attention = True
            return
        if 0x180 <= off < 0x188:
            self.enabled &= ~(value << (32 * ((off - 0x180) // 4)))
            return
        if 0x280 <= off < 0x288:  # NVIC_ICPR: clear latched pending IRQs
            word = (off - 0x280) // 4
            self.pending = {e for e in self.pending
                            if not (e >= IRQ_BASE_EXC and 0 <= e - IRQ_BASE_EXC - 32 * word < 32
                                    and value >> (e - IRQ_BASE_EXC - 32 * word) & 1)}
            return
        if off == 0xD04:  # ICSR: PENDSTSET (26) / PENDSTCLR (25)
            if value & ~((1 << 26) | (1 << 25)):
                raise EmulationError(f"SCB_ICSR write 0x{value:08X}: only PENDSTSET/PENDSTCLR are modelled")
            if value & (1 << 26):
                self.pend(SYSTICK_EXC)
            if value & (1 << 25):
                self.pending.discard(SYSTICK_EXC)
            return
        if off == 0xD08:
            # VTOR: TBLOFF bits 29:7 (ARMv7-M B3.2.5); the table must be aligned to its size
            # rounded up to a power of two: 76 entries -> 512 bytes.
            if value & 0x1FF:
                raise EmulationError(f"SCB_VTOR = 0x{value:08X}: a 76-entry vector table must be 512-byte aligned")
            self.vtor = value & 0x3FFFFF80
            return
        raise KeyError(off)

    # ---- running -----------------------------------------------------------------------------

    def reset_from_vectors(self, table_addr: int) -> None:
        """The state the bootloader leaves: SP and PC from the application's vector table."""
        sp, pc = struct.unpack("<II", self.uc.mem_read(table_addr, 8))
        if not (RAM_BASE < sp <= RAM_BASE + RAM_BYTES) or not pc & 1:
            raise EmulationError(f"no application at 0x{table_addr:08X}: initial SP 0x{sp:08X}, PC 0x{pc:08X}")
        self.uc.reg_write(A.UC_ARM_REG_SP, sp)
        self.uc.reg_write(A.UC_ARM_REG_MSP, sp)
        self.uc.reg_write(A.UC_ARM_REG_PC, pc & ~1)

    def run(self) -> None:
        """Run until stop_requested (set by service(), checked at every event), a failure or a
        power cut. Interrupts, exception returns and WFI are handled inside the hooks, so the
        core leaves unicorn only here. idle(t_next) is called when the core sleeps in WFI with
        nothing pending; it may wait (host bytes) and returns True to let the clock skip to t_next."""
        uc = self.uc
        self.stop_requested = False
        self._attention = True
        while not self.stop_requested:
            pc = self.pc()
            try:
                uc.emu_start(pc | 1, 0xFFFFFFFF)
            except UcError as e:
                if self.failure is None and self.power_cut is None:
                    raise EmulationError(f"CPU fault ({e}) at PC 0x{self.pc():08X}") from None
            if self.failure is not None:
                raise self.failure
            if self.power_cut is not None:
                raise self.power_cut


def _noop() -> None:
    pass
