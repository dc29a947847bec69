"""The STM32F103RE peripherals the cm530 firmware touches, modelled from ST's reference manual
RM0008 (STM32F101/102/103/105/107, Rev. 21) and, for the flash controller, ST's PM0075 (STM32F10xxx
Flash memory programming). Each register the firmware may use is modelled; any other offset
raises KeyError, which stops the run naming the address (machine.map_device).

Timing figures are the STM32F103xC/D/E datasheet's: HSE start-up ~2 ms (t_SU(HSE)), PLL lock
200 us (t_LOCK), half-word programming 52 us (t_PROG typ.), page erase 20 ms (t_ERASE min.).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .machine import (FLASH_BASE, FLASH_BYTES, TICKS_PER_S, BootloaderRegionError, EmulationError, Machine,
                      PowerCut)

HSI_HZ = 8_000_000
HSE_HZ = 8_000_000            # the CM-530's crystal
BOOTLOADER_END = 0x08003000   # ROBOTIS bootloader: 0x08000000-0x08002FFF
PAGE_BYTES = 2048             # RM0008 3.3.3: high-density devices, 2 KB pages
HSE_STARTUP_S = 2e-3
PLL_LOCK_S = 200e-6
T_PROG_S = 52e-6
T_ERASE_S = 20e-3
BAUD_TOLERANCE = 0.02         # half a receiver's tolerance (RM0008 27.3.5: ~3.75 %), the rest for the peer


def ticks(seconds: float) -> int:
    return round(seconds * TICKS_PER_S)


# ---- RCC (RM0008 section 7.3) ------------------------------------------------------------------

class Rcc:
    """RCC_CR (7.3.1): HSION/HSIRDY, HSEON/HSERDY, PLLON/PLLRDY; RCC_CFGR (7.3.2): SW/SWS, HPRE,
    PPRE1/2, PLLSRC, PLLXTPRE, PLLMUL; RCC_APB2ENR (7.3.7), RCC_APB1ENR (7.3.8).
    hse_starts=False models a crystal that never oscillates: HSERDY never sets."""

    def __init__(self, m: Machine, flash_acr: Callable[[], int], hse_starts: bool = True,
                 bootloader_pll: bool = True):
        self.m = m
        self.flash_acr = flash_acr
        self.hse_starts = hse_starts
        self.cr = 0x00000083        # reset: HSION, HSIRDY, HSITRIM = 16
        self.cfgr = 0
        self.apb2enr = 0            # 7.3.7: reset value 0
        self.apb1enr = 0            # 7.3.8: reset value 0
        self.ahbenr = 0x14          # 7.3.6: SRAMEN, FLITFEN on at reset
        self._hse_ready_at: int | None = None
        self._pll_ready_at: int | None = None
        self.hse_failed_reads = 0
        self.notes: list[str] = []
        if bootloader_pll:
            # What the ROBOTIS bootloader is assumed to leave (it talks to the PC at 57,600
            # baud): HSE on, PLL x9 from HSE selected, APB1 /2, its GPIO and USART3 clocks on.
            if hse_starts:
                self.cr |= (1 << 16) | (1 << 17) | (1 << 24) | (1 << 25)
                self.cfgr = (7 << 18) | (1 << 16) | (4 << 8) | (2 << 2) | 2
                self.apb2enr = (1 << 3) | 1       # IOPB, AFIO
                self.apb1enr = 1 << 18            # USART3
        self.m.set_hclk(self.hclk_hz())

    # clock tree
    def pll_hz(self) -> int:
        mul = min(16, ((self.cfgr >> 18) & 0xF) + 2)
        src = (HSE_HZ // (2 if self.cfgr >> 17 & 1 else 1)) if self.cfgr >> 16 & 1 else HSI_HZ // 2
        return src * mul

    def sysclk_hz(self) -> int:
        sws = (self.cfgr >> 2) & 3
        return {0: HSI_HZ, 1: HSE_HZ, 2: self.pll_hz()}.get(sws, HSI_HZ)

    def hclk_hz(self) -> int:
        hpre = (self.cfgr >> 4) & 0xF
        div = 1 if hpre < 8 else (2, 4, 8, 16, 64, 128, 256, 512)[hpre - 8]
        return self.sysclk_hz() // div

    def _apb_div(self, bits: int) -> int:
        return 1 if bits < 4 else (2, 4, 8, 16)[bits - 4]

    def pclk1_hz(self) -> int:
        return self.hclk_hz() // self._apb_div((self.cfgr >> 8) & 7)

    def pclk2_hz(self) -> int:
        return self.hclk_hz() // self._apb_div((self.cfgr >> 11) & 7)

    def _ready_flags(self) -> None:
        now = self.m.now()
        if self._hse_ready_at is not None and now >= self._hse_ready_at:
            self.cr |= 1 << 17
            self._hse_ready_at = None
        if self._pll_ready_at is not None and now >= self._pll_ready_at:
            self.cr |= 1 << 25
            self._pll_ready_at = None

    def _switch(self) -> None:
        """SWS follows SW once the selected source is ready (7.3.2); the new clock is checked
        against the limits of 7.2 (SYSCLK <= 72 MHz, APB1 <= 36 MHz) and the flash latency of
        3.3.3 (0 WS up to 24 MHz, 1 up to 48, 2 up to 72)."""
        sw = self.cfgr & 3
        ready = {0: self.cr >> 1 & 1, 1: self.cr >> 17 & 1, 2: self.cr >> 25 & 1}.get(sw, 0)
        if sw == 3:
            raise EmulationError("RCC_CFGR.SW = 11 is not allowed (RM0008 7.3.2)")
        if ready:
            self.cfgr = (self.cfgr & ~0xC) | (sw << 2)
        sysclk = self.sysclk_hz()
        if sysclk > 72_000_000:
            raise EmulationError(f"SYSCLK {sysclk / 1e6:g} MHz exceeds the F103's 72 MHz (RM0008 7.2)")
        if self.pclk1_hz() > 36_000_000:
            raise EmulationError(f"APB1 at {self.pclk1_hz() / 1e6:g} MHz exceeds its 36 MHz (RM0008 7.2)")
        need = 0 if sysclk <= 24_000_000 else 1 if sysclk <= 48_000_000 else 2
        if self.flash_acr() & 7 < need:
            raise EmulationError(f"SYSCLK {sysclk / 1e6:g} MHz with FLASH_ACR.LATENCY {self.flash_acr() & 7}: "
                                 f"needs {need} wait states (RM0008 3.3.3); the core would read flash wrong")
        self.m.set_hclk(self.hclk_hz())

    def read(self, off: int, size: int) -> int:
        self._ready_flags()
        if off == 0x00:
            v = self.cr
            if not self.hse_starts and self.cr >> 16 & 1:
                self.hse_failed_reads += 1
            self.m.spin(("RCC_CR",), v)
            return v
        if off == 0x04:
            self.m.spin(("RCC_CFGR",), self.cfgr)
            return self.cfgr
        if off == 0x14:
            return self.ahbenr
        if off == 0x18:
            return self.apb2enr
        if off == 0x1C:
            return self.apb1enr
        raise KeyError(off)

    def write(self, off: int, size: int, value: int) -> None:
        self._ready_flags()
        if off == 0x00:
            old = self.cr
            hseon, pllon = value >> 16 & 1, value >> 24 & 1
            if value & ((1 << 18) | (1 << 19)):
                raise EmulationError(f"RCC_CR = 0x{value:08X}: HSEBYP / CSSON are not modelled")
            keep = self.cr & ((1 << 1) | (1 << 17) | (1 << 25))
            self.cr = (value & ((1 << 0) | (0x1F << 3) | (1 << 16) | (1 << 24))) | keep | 0x2
            if hseon and not old >> 16 & 1 and self.hse_starts:
                self._hse_ready_at = self.m.now() + ticks(HSE_STARTUP_S)
                self.m.schedule(self._hse_ready_at, self._ready_flags)
            if not hseon:
                self.cr &= ~(1 << 17)
                self._hse_ready_at = None
            if pllon and not old >> 24 & 1:
                src_ready = (self.cr >> 17 & 1) if self.cfgr >> 16 & 1 else 1
                if src_ready:
                    self._pll_ready_at = self.m.now() + ticks(PLL_LOCK_S)
                    self.m.schedule(self._pll_ready_at, self._ready_flags)
            if not pllon:
                if (self.cfgr >> 2) & 3 == 2:
                    raise EmulationError("PLL turned off while it clocks the system (RM0008 7.3.1: PLLON "
                                         "cannot be reset while the PLL is the system clock)")
                self.cr &= ~(1 << 25)
                self._pll_ready_at = None
            return
        if off == 0x04:
            if self.cr >> 24 & 1 and (value ^ self.cfgr) & (0x3F << 16):
                # 7.3.2: PLLSRC/PLLXTPRE/PLLMUL "can be written only when the PLL is disabled":
                # the chip keeps the old values, and so does the model.
                value = (value & ~(0x3F << 16)) | (self.cfgr & (0x3F << 16))
                self.notes.append("RCC_CFGR written with the PLL on: PLL bits kept")
            if value & ((1 << 22) | (7 << 24) | (3 << 14)):
                raise EmulationError(f"RCC_CFGR = 0x{value:08X}: USBPRE / MCO / ADCPRE are not modelled")
            self.cfgr = (value & ~0xC) | (self.cfgr & 0xC)
            self._switch()
            return
        if off == 0x14:
            self.ahbenr = value
            return
        if off == 0x18:
            self.apb2enr = value
            return
        if off == 0x1C:
            self.apb1enr = value
            return
        raise KeyError(off)


# ---- FLASH / FPEC (RM0008 3.3.3, PM0075) ------------------------------------------------------

@dataclass
class FlashOp:
    kind: str          # "erase" or "program"
    addr: int          # page address, or half-word address
    value: int = 0     # the half-word programmed


class Fpec:
    """FLASH_ACR, KEYR, SR, CR, AR (PM0075 register descriptions).

    - Unlock: KEY1 0x45670123 then KEY2 0xCDEF89AB into KEYR clears CR.LOCK; a wrong sequence
      locks the FPEC until reset (and is an error here). A write to CR while locked is an error.
    - Programming (PG): one half-word store into flash; BSY for t_PROG, then EOP. A half-word
      that is not erased (0xFFFF) is left as it is and PGERR set, except when 0x0000 is written.
      A store with PG clear, while BSY, or not a half-word at an even address: an error (a bus
      error on the chip).
    - Page erase (PER, AR, STRT): the 2 KB page holding AR reads 0xFF after t_ERASE; BSY until
      then, EOP at the end. The CPU stalls meanwhile (flash cannot be read while erased).
    - Any erase or program in 0x08000000-0x08002FFF stops the run: BootloaderRegionError.
    - Mass erase and option bytes: not modelled (an error: a mass erase takes the bootloader).
    Every erase and program is an FPEC operation, counted; cut_at=N cuts the power during the
    N-th (0-based), leaving that operation torn (an erase half done, a half-word with only its
    low byte programmed), as a real power loss can."""

    KEY1, KEY2 = 0x45670123, 0xCDEF89AB

    def __init__(self, m: Machine, flash_buffer, cut_at: int | None = None):
        self.m = m
        self.mem = flash_buffer
        self.acr = 0x30
        self.locked = True
        self.key_state = 0
        self.sr = 0
        self.cr = 0            # LOCK is kept in self.locked
        self.ar = 0
        self.busy_until = 0
        self.ops: list[FlashOp] = []
        self.cut_at = cut_at
        self.on_op: Callable[[FlashOp], None] | None = None
        m.flash_write_hook = self.cpu_store

    def _bsy(self) -> bool:
        return self.m.now() < self.busy_until

    def _start_op(self, op: FlashOp, duration_s: float) -> bool:
        """Count the operation; False if the power is cut during it."""
        index = len(self.ops)
        self.ops.append(op)
        if self.on_op:
            self.on_op(op)
        if op.addr < BOOTLOADER_END:
            raise BootloaderRegionError(f"FPEC {op.kind} at 0x{op.addr:08X}: inside the ROBOTIS bootloader "
                                        f"(0x08000000-0x08002FFF); the robot would need an SWD probe")
        # The CPU stalls on its next flash fetch until the operation ends (RM0008 3.3.3).
        self.m.stats.stall_ticks += self.m.advance_to(self.m.now() + ticks(duration_s))
        return self.cut_at is None or index != self.cut_at

    def _erase(self, page: int, torn: bool = False) -> None:
        n = PAGE_BYTES // 2 if torn else PAGE_BYTES
        self.m.uc.mem_write(page, b"\xff" * n)

    def _program(self, addr: int, value: int) -> None:
        self.m.uc.mem_write(addr, value.to_bytes(2, "little"))

    def cpu_store(self, addr: int, size: int, value: int) -> None:
        """A CPU store into the flash address space (flash is mapped read-only)."""
        if self.locked or not self.cr & 1:
            raise EmulationError(f"store of 0x{value:X} to flash 0x{addr:08X} with the FPEC "
                                 f"{'locked' if self.locked else 'not in PG mode'} (a bus error on the chip)")
        if size != 2 or addr & 1:
            raise EmulationError(f"{size}-byte store to flash 0x{addr:08X}: the FPEC programs aligned "
                                 "half-words only (PM0075; a bus error on the chip)")
        if self._bsy():
            raise EmulationError(f"store to flash 0x{addr:08X} while the FPEC is busy (BSY)")
        old = int.from_bytes(self.m.uc.mem_read(addr, 2), "little")
        if not self._start_op(FlashOp("program", addr, value & 0xFFFF), T_PROG_S):
            self._program(addr, old & ((value & 0xFFFF) | 0xFF00))  # torn: low byte only
            raise PowerCut(f"power cut while programming 0x{addr:08X}")
        if old != 0xFFFF and value & 0xFFFF != 0:
            self.sr |= 1 << 2  # PGERR: not erased; the half-word stays as it was
        else:
            self._program(addr, value & 0xFFFF)
        self.sr |= 1 << 5      # EOP

    def read(self, off: int, size: int) -> int:
        if off == 0x00:
            return self.acr | ((self.acr & 0x10) << 1)  # PRFTBS follows PRFTBE
        if off == 0x0C:
            v = self.sr | (1 if self._bsy() else 0)
            self.m.spin(("FLASH_SR",), v)
            return v
        if off == 0x10:
            return self.cr | (0x80 if self.locked else 0)
        if off == 0x14:
            return self.ar
        if off == 0x1C:
            return 0x03FFFFFC  # OBR: no read protection, option bytes at their erased values
        if off == 0x20:
            return 0xFFFFFFFF  # WRPR: no page write-protected
        raise KeyError(off)

    def write(self, off: int, size: int, value: int) -> None:
        if off == 0x00:
            if value & ~0x1F:
                raise EmulationError(f"FLASH_ACR = 0x{value:08X}: reserved bits")
            self.acr = value & 0x1F
            return
        if off == 0x04:
            if self.key_state == 0 and value == self.KEY1:
                self.key_state = 1
            elif self.key_state == 1 and value == self.KEY2:
                self.key_state, self.locked = 0, False
            else:
                raise EmulationError(f"FLASH_KEYR write 0x{value:08X} out of the KEY1/KEY2 sequence: the FPEC "
                                     "stays locked until reset (PM0075)")
            return
        if off == 0x0C:
            self.sr &= ~(value & ((1 << 2) | (1 << 4) | (1 << 5)))  # write 1 to clear
            return
        if off == 0x10:
            if self.locked:
                if value & ~0x80 == self.cr & ~0x80:
                    return  # setting LOCK again: nothing changes
                raise EmulationError(f"FLASH_CR = 0x{value:08X} while the FPEC is locked (unlock with KEY1, KEY2)")
            if value & ((1 << 2) | (1 << 4) | (1 << 5)):
                raise EmulationError(f"FLASH_CR = 0x{value:08X}: mass erase (it would erase the bootloader) and "
                                     "option bytes are not allowed here")
            if value & ((1 << 10) | (1 << 12)):
                raise EmulationError(f"FLASH_CR = 0x{value:08X}: flash interrupts are not modelled")
            if self._bsy() and (value ^ self.cr) & 0x43:
                raise EmulationError("FLASH_CR changed while BSY")
            self.cr = value & 0x43
            if value & 0x80:
                self.locked = True
                self.cr &= ~0x40
            if value & 0x40:  # STRT
                self.cr &= ~0x40
                if not value & 2:
                    raise EmulationError("FLASH_CR.STRT without PER: only page erase is modelled")
                page = self.ar & ~(PAGE_BYTES - 1)
                if not FLASH_BASE <= page < FLASH_BASE + FLASH_BYTES:
                    raise EmulationError(f"page erase at FLASH_AR 0x{self.ar:08X}: not a flash address")
                if not self._start_op(FlashOp("erase", page), T_ERASE_S):
                    self._erase(page, torn=True)
                    raise PowerCut(f"power cut while erasing the page at 0x{page:08X}")
                self._erase(page)
                self.sr |= 1 << 5
            return
        if off == 0x14:
            if self.locked:
                raise EmulationError(f"FLASH_AR = 0x{value:08X} while the FPEC is locked")
            self.ar = value
            return
        raise KeyError(off)


# ---- GPIO and AFIO (RM0008 sections 9.2, 9.4) -------------------------------------------------

class Gpio:
    """GPIOx_CRL/CRH (9.2.1/9.2.2: 4 bits per pin, MODE then CNF), IDR, ODR, BSRR (9.2.5), BRR.
    on_change(port, old_odr, new_odr) is called after every output change."""

    def __init__(self, name: str, on_change: Callable[[str, int, int], None]):
        self.name = name
        self.crl = self.crh = 0x44444444  # reset: all floating inputs
        self.odr = 0
        self.on_change = on_change

    def cfg(self, pin: int) -> int:
        return ((self.crl if pin < 8 else self.crh) >> (4 * (pin % 8))) & 0xF

    def is_output(self, pin: int) -> bool:
        cfg = self.cfg(pin)
        return cfg & 3 != 0 and cfg >> 2 in (0, 1)   # MODE != input, CNF: push-pull / open-drain GPIO

    def is_af_output(self, pin: int) -> bool:
        cfg = self.cfg(pin)
        return cfg & 3 != 0 and cfg >> 2 in (2, 3)

    def is_input(self, pin: int) -> bool:
        return self.cfg(pin) & 3 == 0

    def level(self, pin: int) -> bool:
        return bool(self.odr >> pin & 1)

    def _set_odr(self, value: int) -> None:
        old, self.odr = self.odr, value & 0xFFFF
        if old != self.odr:
            self.on_change(self.name, old, self.odr)

    def read(self, off: int, size: int) -> int:
        if off == 0x00:
            return self.crl
        if off == 0x04:
            return self.crh
        if off in (0x08, 0x0C):  # IDR: an output pin reads its own level; inputs read low here
            return self.odr
        raise KeyError(off)

    def write(self, off: int, size: int, value: int) -> None:
        if off == 0x00:
            self.crl = value
        elif off == 0x04:
            self.crh = value
        elif off == 0x0C:
            self._set_odr(value)
        elif off == 0x10:  # BSRR: set bits 0-15, reset bits 16-31 (set wins)
            self._set_odr((self.odr & ~(value >> 16)) | (value & 0xFFFF))
        elif off == 0x14:
            self._set_odr(self.odr & ~value)
        else:
            raise KeyError(off)


class Afio:
    """AFIO_MAPR (9.4.2): USART1_REMAP (bit 2), USART3_REMAP (5:4), SWJ_CFG (26:24, write-only)."""

    def __init__(self):
        self.mapr = 0
        self.swj_cfg = 0

    def usart1_remapped(self) -> bool:
        return bool(self.mapr >> 2 & 1)

    def jtag_off(self) -> bool:
        return self.swj_cfg in (2, 4)  # PB4 (NJTRST) is a GPIO only with JTAG disabled

    def read(self, off: int, size: int) -> int:
        if off == 0x04:
            return self.mapr  # SWJ_CFG reads as 0
        raise KeyError(off)

    def write(self, off: int, size: int, value: int) -> None:
        if off == 0x04:
            self.mapr = value & ~(7 << 24)
            self.swj_cfg = value >> 24 & 7
            return
        raise KeyError(off)


# ---- USART (RM0008 section 27.6) ---------------------------------------------------------------

class Usart:
    """USART_SR (27.6.1): TXE, TC, RXNE, ORE; DR (27.6.2); BRR (27.6.3); CR1 (27.6.4): UE, TE, RE,
    RXNEIE; CR2/CR3 only at their 8N1, no-flow-control values.

    Bytes take 10 bit times (8N1) of emulated time. A write to DR with the shift register idle
    starts at once (TXE stays set); a second byte waits in DR (TXE clear) until the first has
    gone; TC sets when the last stop bit is out and clears on a read of SR followed by a write
    to DR, as on the chip. A received byte sets RXNE; one arriving while RXNE is still set
    is lost and sets ORE (cleared by reading SR then DR). The baud rate pclk/BRR is checked
    against `nominal_baud` on every byte, from the clock of that moment.

    on_tx_start(byte): the byte enters the shift register; on_tx_done(byte): its stop bit is out."""

    def __init__(self, m: Machine, name: str, irq: int, pclk: Callable[[], int], nominal_baud: int,
                 clock_on: Callable[[], bool]):
        self.m = m
        self.name = name
        self.irq = irq
        self.pclk = pclk
        self.nominal_baud = nominal_baud
        self.clock_on = clock_on
        self.cr1 = self.cr2 = self.cr3 = 0
        self.brr = 0
        self.rxne = False
        self.ore = False
        self.rdr = 0
        self.tdr: int | None = None
        self.shifting: int | None = None
        self.tc = True
        self._sr_read_with_tc = False
        self._sr_read_with_ore = False
        self.rx_lost = 0
        self.overruns = 0
        self.on_tx_start: Callable[[int], None] = lambda b: None
        self.on_tx_done: Callable[[int], None] = lambda b: None
        m.irq_levels[irq] = self.irq_asserted

    def irq_asserted(self) -> bool:
        return bool(self.cr1 & (1 << 5)) and (self.rxne or self.ore)

    def byte_ticks(self) -> int:
        return ticks(10 / self.baud())

    def baud(self) -> float:
        return self.pclk() / self.brr if self.brr else 0.0

    def check_baud(self) -> None:
        if self.brr < 16:
            raise EmulationError(f"{self.name} BRR 0x{self.brr:04X}: USARTDIV below 1 (RM0008 27.3.4); "
                                 f"{self.nominal_baud} baud cannot be made from {self.pclk() / 1e6:g} MHz")
        baud = self.baud()
        if abs(baud / self.nominal_baud - 1) > BAUD_TOLERANCE:
            raise EmulationError(f"{self.name} BRR 0x{self.brr:04X} at {self.pclk() / 1e6:g} MHz gives {baud:.0f} baud, "
                                 f"the link runs at {self.nominal_baud} (off by more than "
                                 f"{100 * BAUD_TOLERANCE:g} %, RM0008 27.3.4)")

    def _enabled(self, bit: int) -> bool:
        return bool(self.cr1 & (1 << 13)) and bool(self.cr1 & (1 << bit))

    # transmit
    def _start(self, byte: int) -> None:
        self.check_baud()
        self.shifting = byte
        self.on_tx_start(byte)
        self.m.schedule(self.m.now() + self.byte_ticks(), self._done)

    def _done(self) -> None:
        byte, self.shifting = self.shifting, None
        self.on_tx_done(byte)
        if self.tdr is not None:
            nxt, self.tdr = self.tdr, None
            self._start(nxt)
        else:
            self.tc = True

    # receive (called by the peer's delivery events)
    def receive(self, byte: int) -> None:
        if not self._enabled(2) or not self.clock_on():
            self.rx_lost += 1
            return
        self.check_baud()
        if self.rxne:
            self.ore = True
            self.overruns += 1
        else:
            self.rdr, self.rxne = byte, True
        self.m.irq_changed()

    def read(self, off: int, size: int) -> int:
        if not self.clock_on():
            raise EmulationError(f"{self.name} read with its clock off (RCC enable bit clear)")
        if off == 0x00:
            sr = (0x80 if self.tdr is None else 0) | (0x40 if self.tc else 0) | (0x20 if self.rxne else 0) | \
                 (0x08 if self.ore else 0)
            self._sr_read_with_tc = self.tc
            self._sr_read_with_ore = self.ore
            self.m.spin((self.name, "SR"), sr)
            return sr
        if off == 0x04:
            v = self.rdr
            self.rxne = False
            if self._sr_read_with_ore:
                self.ore = self._sr_read_with_ore = False
            self.m.irq_changed()
            return v
        if off == 0x08:
            return self.brr
        if off == 0x0C:
            return self.cr1
        if off == 0x10:
            return self.cr2
        if off == 0x14:
            return self.cr3
        raise KeyError(off)

    def write(self, off: int, size: int, value: int) -> None:
        if not self.clock_on():
            raise EmulationError(f"{self.name} written with its clock off (RCC enable bit clear)")
        if off == 0x00:
            # rc_w0 bits: software may clear RXNE / TC by writing 0
            if not value & 0x40:
                self.tc = False
            if not value & 0x20:
                self.rxne = False
            return
        if off == 0x04:
            if not self._enabled(3):
                raise EmulationError(f"{self.name}: a byte written to DR with the transmitter off (UE/TE)")
            if self.tdr is not None:
                raise EmulationError(f"{self.name}: DR written while TXE is clear: byte 0x{self.tdr:02X} would be lost")
            if self._sr_read_with_tc:
                self.tc = self._sr_read_with_tc = False
            if self.shifting is None:
                self._start(value & 0xFF)
            else:
                self.tdr = value & 0xFF
            return
        if off == 0x08:
            self.brr = value & 0xFFFF
            return
        if off == 0x0C:
            if value & ((1 << 12) | (1 << 10) | (1 << 8) | (1 << 7) | (1 << 6) | (1 << 4) | 3):
                raise EmulationError(f"{self.name} CR1 = 0x{value:04X}: 9-bit words, parity, TXE/TC/IDLE/PE "
                                     "interrupts, mute and break are not modelled")
            self.cr1 = value & 0xFFFF
            self.m.irq_changed()
            return
        if off == 0x10:
            if value != 0:
                raise EmulationError(f"{self.name} CR2 = 0x{value:04X}: only 1 stop bit, no LIN/clock is modelled")
            self.cr2 = value
            return
        if off == 0x14:
            if value != 0:
                raise EmulationError(f"{self.name} CR3 = 0x{value:04X}: DMA, flow control, half-duplex (HDSEL), "
                                     "smartcard and IrDA are not modelled")
            self.cr3 = value
            return
        raise KeyError(off)
