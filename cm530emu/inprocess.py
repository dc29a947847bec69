"""Boards reachable as pyserial URLs cm530emu://NAME in this process (protocol_cm530emu.py)."""
from __future__ import annotations

import serial

_BOARDS: dict[str, tuple] = {}

if "cm530emu" not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append("cm530emu")


def register(name: str, board, endpoint=None) -> str:
    """Make board's PC link (a hostlink.QueueEndpoint) reachable as cm530emu://name."""
    _BOARDS[name] = (board, endpoint if endpoint is not None else board.links[0][1])
    return f"cm530emu://{name}"


def unregister(name: str) -> None:
    _BOARDS.pop(name, None)


def lookup(name: str):
    return _BOARDS[name]
