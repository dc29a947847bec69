"""The cm530 firmware image (firmware/.pio/build/cm530/firmware.bin), unmodified, on an emulated
STM32F103RE: unicorn-engine runs the Cortex-M3 Thumb-2 code, Python models the peripherals it
touches from ST's RM0008 (docs/firmware.md, "The CM-530 under emulation").

    machine.py      core, clock, SysTick, NVIC, exceptions, WFI
    peripherals.py  RCC, FLASH (FPEC), GPIO, AFIO, USART
    board.py        the CM-530: memory map, servo bus to a VirtualRobot, host links, flash file
    hostlink.py     host-link endpoints (TCP server, tty, in-process queue)
    rig.py          the board in a child process, as `bipedq hil --firmware cm530-emu` runs it
    budget.py       instructions, cycles and stack of the control step, counted on the image
"""
from .board import Board, create_flash_file
from .machine import BootloaderRegionError, EmulationError, PowerCut

__all__ = ["Board", "create_flash_file", "EmulationError", "BootloaderRegionError", "PowerCut"]
