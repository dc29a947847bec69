"""The CM-530 as the firmware sees it: the STM32F103RE's memory map with the peripherals of
peripherals.py at their RM0008 addresses (3.3 memory map, Table 3), the Dynamixel bus on USART1
through the half-duplex buffer (TX enable PB4, RX enable PB5) to a sim2d VirtualRobot, and the
host links: USART3 (PC link) and UART5 (Bluetooth) to endpoints (hostlink.py).

Flash is a 512 KB file, memory-mapped: what the FPEC model writes is in the file at once, so
killing the process is a power cut that keeps every completed operation, like the chip. At
every power-on the image (firmware.bin, unmodified) is written at 0x08003000 if the file does
not already hold it (as `bipedq flash` would), and the core starts from its vector table: SP and
PC from 0x08003000/4, VTOR still 0 (the bootloader's), the clocks as the bootloader left them.
"""
from __future__ import annotations

import mmap
import os
import struct
import time
from dataclasses import dataclass
from pathlib import Path

from .machine import FLASH_BASE, FLASH_BYTES, TICKS_PER_S, EmulationError, Machine, Stats
from .peripherals import (BOOTLOADER_END, Afio, Fpec, Gpio, Rcc, Usart, ticks)

APP_BASE = 0x08003000
TABLE_AREA = 0x08060000          # boards/cm530/stm32f103re_app.ld
BUS_BAUD = 1_000_000
HOST_BAUD = 57_600
# A stand-in for the ROBOTIS bootloader's 12 KB (its code is not ours to ship): a pattern that is
# neither erased nor code, so an erase or a stray write would show in the file too.
BOOTLOADER_STAND_IN = b"ROBOTIS bootloader (stand-in)\x00\x00\x00" * (0x3000 // 32)

GPIO_BASES = {"GPIOA": 0x40010800, "GPIOB": 0x40010C00, "GPIOC": 0x40011000, "GPIOD": 0x40011400}
GPIO_CLOCK_BITS = {"GPIOA": 2, "GPIOB": 3, "GPIOC": 4, "GPIOD": 5}   # RCC_APB2ENR IOPxEN
TX_ENABLE_PIN, RX_ENABLE_PIN, BUS_TX_PIN, BUS_RX_PIN = 4, 5, 6, 7    # all on GPIOB (pins.h)


def create_flash_file(path: Path) -> None:
    """A new chip as a ROBOTIS board ships: bootloader in place, everything else erased."""
    image = bytearray(b"\xff" * FLASH_BYTES)
    image[:len(BOOTLOADER_STAND_IN)] = BOOTLOADER_STAND_IN
    path.write_bytes(bytes(image))


@dataclass
class BusStats:
    packets_out: int = 0
    bytes_out: int = 0
    bytes_in: int = 0
    bytes_lost: int = 0           # reply bytes that met a bus buffer still driving the line
    sync_writes: int = 0


class Board:
    """One power-on of the emulated CM-530. Use run_*() to execute; close() (or a PowerCut)
    ends it, leaving the flash file as it was at that instant.

    image: firmware.bin bytes; flash_file: the chip's 512 KB (created when missing);
    robot: a sim2d.virtual_robot.VirtualRobot (or anything with feed(bytes) -> bytes) on the
    servo bus, None for a bus nobody answers; pc_link / radio_link: hostlink endpoints for
    USART3 and UART5 (None: nothing connected); hse_starts=False: a crystal that never starts;
    cut_at: cut the power during that FPEC operation (0-based count since power-on);
    realtime: while the core sleeps (WFI) emulated time waits for wall time instead of skipping
    ahead (a real board's pace; the default runs idle time as fast as it can)."""

    def __init__(self, image: bytes, flash_file: Path, robot=None, pc_link=None, radio_link=None,
                 hse_starts: bool = True, bootloader_pll: bool = True, cut_at: int | None = None,
                 realtime: bool = False, bus_return_delay_us: float = 10.0):
        self.image = image
        self.flash_file = Path(flash_file)
        if not self.flash_file.is_file() or self.flash_file.stat().st_size != FLASH_BYTES:
            create_flash_file(self.flash_file)
        self._fd = os.open(self.flash_file, os.O_RDWR)
        self.flash = mmap.mmap(self._fd, FLASH_BYTES)
        if APP_BASE - FLASH_BASE + len(image) > TABLE_AREA - FLASH_BASE:
            raise EmulationError(f"the image ({len(image)} B) does not fit between 0x08003000 and the table area")
        off = APP_BASE - FLASH_BASE
        if self.flash[off:off + len(image)] != image:
            self.flash[off:off + len(image)] = image      # flashed through the bootloader
        self.stats = Stats()
        self.m = Machine(self.flash, self.stats)
        m = self.m
        self.fpec = Fpec(m, self.flash, cut_at=cut_at)
        self.rcc = Rcc(m, lambda: self.fpec.acr, hse_starts=hse_starts, bootloader_pll=bootloader_pll)
        self.afio = Afio()
        self.gpio = {name: Gpio(name, self._gpio_changed) for name in GPIO_BASES}
        apb2 = lambda bit: (lambda: bool(self.rcc.apb2enr >> bit & 1))  # noqa: E731
        apb1 = lambda bit: (lambda: bool(self.rcc.apb1enr >> bit & 1))  # noqa: E731
        self.usart1 = Usart(m, "USART1", 37, self.rcc.pclk2_hz, BUS_BAUD, apb2(14))
        self.usart3 = Usart(m, "USART3", 39, self.rcc.pclk1_hz, HOST_BAUD, apb1(18))
        self.uart5 = Usart(m, "UART5", 53, self.rcc.pclk1_hz, HOST_BAUD, apb1(20))
        m.map_device(0x40021000, 0x400, "RCC", self.rcc.read, self.rcc.write)
        m.map_device(0x40022000, 0x400, "FLASH", self.fpec.read, self.fpec.write)
        m.map_device(0x40010000, 0x400, "AFIO", self._clocked(self.afio.read, apb2(0), "AFIO"),
                     self._clocked(self.afio.write, apb2(0), "AFIO"))
        for name, base in GPIO_BASES.items():
            on = apb2(GPIO_CLOCK_BITS[name])
            m.map_device(base, 0x400, name, self._clocked(self.gpio[name].read, on, name),
                         self._clocked(self.gpio[name].write, on, name))
        for u, base in ((self.usart1, 0x40013800), (self.usart3, 0x40004800), (self.uart5, 0x40005000)):
            m.map_device(base, 0x400, u.name, u.read, u.write)
        # the servo bus
        self.robot = robot
        self.bus = BusStats()
        self.bus_return_delay = ticks(bus_return_delay_us * 1e-6)
        self._bus_packet = bytearray()
        self.usart1.on_tx_start = self._bus_tx_start
        self.usart1.on_tx_done = self._bus_tx_done
        # the host links
        self.links = [(self.usart3, pc_link), (self.uart5, radio_link)]
        self._rx_queue = {id(u): bytearray() for u, _ in self.links}
        self._rx_scheduled = {id(u): False for u, _ in self.links}
        self._tx_out = {id(u): bytearray() for u, _ in self.links}
        for u, ep in self.links:
            u.on_tx_done = (lambda usart: (lambda b: self._tx_out[id(usart)].append(b)))(u)
        self.realtime = realtime
        self._wall0 = time.monotonic()
        self._stop_when = None
        m.service = self._service
        m.idle = self._idle
        m.hook_wfi(image, APP_BASE)
        m.reset_from_vectors(APP_BASE)

    # ---- devices wiring ----------------------------------------------------------------------

    @staticmethod
    def _clocked(fn, clock_on, name):
        def access(*args):
            if not clock_on():
                raise EmulationError(f"{name} accessed with its clock off (RCC_APB2ENR)")
            return fn(*args)
        return access

    def _pin(self, pin: int) -> tuple[bool, bool]:
        """(configured as a GPIO output, level) of a GPIOB pin."""
        b = self.gpio["GPIOB"]
        return b.is_output(pin), b.level(pin)

    def _bus_transmitting(self) -> bool:
        return self.usart1.shifting is not None or self.usart1.tdr is not None

    def _gpio_changed(self, port: str, old: int, new: int) -> None:
        if port != "GPIOB":
            return
        released = (old >> TX_ENABLE_PIN & 1 and not new >> TX_ENABLE_PIN & 1) or \
                   (not old >> RX_ENABLE_PIN & 1 and new >> RX_ENABLE_PIN & 1)
        if released and self._bus_transmitting():
            raise EmulationError("bus direction released (PB4 low or PB5 high) before USART1's TC: the last "
                                 f"byte 0x{self.usart1.shifting or 0:02X} of the packet would be cut off")

    def _bus_tx_start(self, byte: int) -> None:
        """Each bus byte: USART1 on PB6/PB7 (remapped), the buffer set to drive the line."""
        if not self.afio.usart1_remapped():
            raise EmulationError("USART1 sends on PA9 (AFIO_MAPR.USART1_REMAP clear): the CM-530's bus is on PB6")
        if not self.gpio["GPIOB"].is_af_output(BUS_TX_PIN):
            raise EmulationError("USART1 sends but PB6 is not an alternate-function output (GPIOB_CRL)")
        if not self.afio.jtag_off():
            raise EmulationError("PB4 is still NJTRST (AFIO_MAPR.SWJ_CFG): the TX enable cannot be driven")
        tx_out, tx_high = self._pin(TX_ENABLE_PIN)
        rx_out, rx_high = self._pin(RX_ENABLE_PIN)
        if not (tx_out and tx_high):
            raise EmulationError(f"bus byte 0x{byte:02X} sent with the TX enable (PB4) "
                                 f"{'low' if tx_out else 'not an output'}: it never reaches the servos")
        if not rx_out:
            raise EmulationError("PB5 (RX enable) is not an output")
        if rx_high:
            # both enables on: our own byte comes back into USART1 (an echo the firmware would read)
            self.m.schedule(self.m.now() + self.usart1.byte_ticks(), lambda: self.usart1.receive(byte))

    def _bus_tx_done(self, byte: int) -> None:
        self.bus.bytes_out += 1
        if self.robot is None:
            return
        reply = self.robot.feed(bytes([byte]))
        if byte == 0x83 and len(self._bus_packet) == 4 and self._bus_packet[2] == 0xFE:
            self.bus.sync_writes += 1
        self._bus_packet = (self._bus_packet + bytes([byte]))[-5:]
        if reply:
            self.bus.packets_out += 1
            t = self.m.now() + self.bus_return_delay
            per = ticks(10 / BUS_BAUD)
            for k, b in enumerate(reply):
                self.m.schedule(t + (k + 1) * per, (lambda v: (lambda: self._bus_deliver(v)))(b))

    def _bus_deliver(self, byte: int) -> None:
        tx_out, tx_high = self._pin(TX_ENABLE_PIN)
        rx_out, rx_high = self._pin(RX_ENABLE_PIN)
        if tx_high or not rx_high:
            self.bus.bytes_lost += 1   # the buffer still drives the line, or does not listen
            return
        self.bus.bytes_in += 1
        self.usart1.receive(byte)

    # ---- host links --------------------------------------------------------------------------

    def _service_links(self) -> None:
        for usart, ep in self.links:
            if ep is None:
                continue
            out = self._tx_out[id(usart)]
            if out:
                ep.send(bytes(out))
                out.clear()
            data = ep.poll()
            if data:
                self._rx_queue[id(usart)] += data
            if self._rx_queue[id(usart)] and not self._rx_scheduled[id(usart)]:
                self._schedule_rx(usart, self.m.now())

    def _schedule_rx(self, usart: Usart, t: int) -> None:
        """The next queued host byte starts on the wire at t and is in (stop bit) a byte time
        later. Bytes follow each other on the wire whatever the CPU does: after a stall (a page
        erase) the ones that came meanwhile arrive at once, and all but one overrun, as on the chip."""
        self._rx_scheduled[id(usart)] = True
        t_in = t + (usart.byte_ticks() if usart.brr else ticks(10 / HOST_BAUD))

        def arrive():
            q = self._rx_queue[id(usart)]
            self._rx_scheduled[id(usart)] = False
            if q:
                usart.receive(q.pop(0))
                if q:
                    self._schedule_rx(usart, t_in)  # back to back on the wire

        self.m.schedule(t_in, arrive)

    def _idle(self, t_next: int | None) -> bool:
        if not self.realtime:
            return True
        # Sleep in wall time until the next event is due, or host bytes come.
        deadline = self._wall0 + (t_next if t_next is not None else self.m.now() + TICKS_PER_S) / TICKS_PER_S
        while True:
            for _, ep in self.links:
                if ep is not None and ep.pending():
                    wall_t = round((time.monotonic() - self._wall0) * TICKS_PER_S)
                    self.stats.sleep_ticks += self.m.advance_to(min(wall_t, t_next or wall_t))
                    return False
            left = deadline - time.monotonic()
            if left <= 0:
                return True
            time.sleep(min(left, 0.002))

    # ---- running -----------------------------------------------------------------------------

    def seconds(self) -> float:
        """Emulated time since power-on."""
        return self.m.now() / TICKS_PER_S

    def _service(self) -> None:
        self._service_links()
        if self._stop_when is not None and self._stop_when():
            self.m.stop_requested = True

    def _run(self, stop_when) -> None:
        self._stop_when = stop_when
        try:
            self.m.run()
        finally:
            self._stop_when = None
            self._service_links()

    def run_for(self, seconds: float) -> None:
        end = self.m.now() + ticks(seconds)
        self.m.schedule(end, lambda: None)  # an event there, so the core stops on time
        self._run(lambda: self.m.now() >= end)

    def run_until(self, done, timeout_s: float | None = 60.0, wall_timeout_s: float | None = 120.0,
                  raise_on_timeout: bool = True) -> bool:
        """Run until done() holds (True), or a timeout in emulated or wall seconds (False, or
        EmulationError when raise_on_timeout)."""
        end = None if timeout_s is None else self.m.now() + ticks(timeout_s)
        wall_end = None if wall_timeout_s is None else time.monotonic() + wall_timeout_s
        if end is not None:
            self.m.schedule(end, lambda: None)
        state = {"done": done()}
        if state["done"]:
            return True

        def stop() -> bool:
            if done():
                state["done"] = True
                return True
            return (end is not None and self.m.now() >= end) or (wall_end is not None and time.monotonic() > wall_end)

        self._run(stop)
        if not state["done"] and raise_on_timeout:
            raise EmulationError(f"timed out after {self.seconds():.3f} s emulated waiting for the firmware")
        return state["done"]

    def run_forever(self, stop=lambda: False) -> None:
        self._run(stop)

    def close(self) -> None:
        try:
            self.flash.flush()
        except (ValueError, OSError):
            pass
        self.m = None  # the Uc holds the mapping's pointer: drop it first
        try:
            self.flash.close()
        except BufferError:
            pass
        os.close(self._fd)

    # ---- what a test may look at (the firmware cannot) -----------------------------------------

    def read_flash(self, addr: int, n: int) -> bytes:
        return bytes(self.flash[addr - FLASH_BASE:addr - FLASH_BASE + n])

    def bootloader_intact(self) -> bool:
        return self.read_flash(FLASH_BASE, BOOTLOADER_END - FLASH_BASE) == \
            BOOTLOADER_STAND_IN[:BOOTLOADER_END - FLASH_BASE]

    def stack_high_water_bytes(self, stack_limit: int, stack_top: int, paint: int = 0xC5AC5AC5) -> int:
        """Deepest stack reached: the lowest word the startup's paint no longer holds."""
        data = bytes(self.m.uc.mem_read(stack_limit, stack_top - stack_limit))
        word = struct.pack("<I", paint)
        i = 0
        while i < len(data) and data[i:i + 4] == word:
            i += 4
        return stack_top - (stack_limit + i)
