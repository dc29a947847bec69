"""The link's port: open a pyserial URL (/dev/ttyUSB0, socket://, loop://, cm530emu://), write
bytes, read what arrives, close. No frames and no requests: those are channel.py's (the split of
DynamixelSDK's PortHandler, under its PacketHandler).
"""
from __future__ import annotations

from bipedq.errors import UserError


class LinkError(UserError):
    """The robot did not answer, or answered something unusable."""


class LinkPort:
    """One open serial port (DynamixelSDK's PortHandler: open, write bytes, read bytes, baud).
    Opened by the constructor; LinkError when it cannot be."""

    def __init__(self, url: str, baud: int = 57600) -> None:
        import serial

        try:
            self._serial = serial.serial_for_url(url, baudrate=baud, timeout=0)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkError(f"cannot open the robot link {url}: {exc}") from None
        _no_delay(self._serial)
        self.url = url
        self.baud = baud

    @property
    def is_open(self) -> bool:
        return self._serial is not None

    def close(self) -> None:
        if self._serial is not None:
            self._serial.close()
            self._serial = None

    def write(self, data: bytes) -> None:
        import serial

        try:
            self._serial.write(data)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"writing to {self.url} failed: {exc}") from None

    def read(self, wait_s: float) -> bytes:
        """What arrives within wait_s (at most 50 ms), returning at the first bytes with all
        that has arrived by then; b"" when nothing came."""
        import serial

        try:
            self._set_timeout(round(max(0.0, min(wait_s, 0.05)), 3))
            data = self._serial.read(1)
            if data:
                self._set_timeout(0)
                data += self._serial.read(4096)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"reading from {self.url} failed: {exc}") from None
        return data

    def _set_timeout(self, timeout_s: float) -> None:
        if self._serial.timeout != timeout_s:  # reconfiguring a real tty costs a system call
            self._serial.timeout = timeout_s


def _no_delay(port) -> None:
    """socket:// links (tests, ser2net bridges): send each frame at once. Nagle's algorithm
    would hold a chunk back until the previous one is acknowledged, which stalls a window."""
    import socket

    sock = getattr(port, "_socket", None)
    if isinstance(sock, socket.socket) and sock.family in (socket.AF_INET, socket.AF_INET6):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
