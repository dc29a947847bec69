"""Host-link endpoints of the emulated board: where USART3 (PC link) and UART5 (Bluetooth)
bytes go. Each has poll() -> bytes (never blocks), send(bytes), pending() -> bool.

    TcpServer(port)   listens on 127.0.0.1:port, one client at a time: the pyserial URL
                      socket://127.0.0.1:port reaches the board (bipedq upload --port ...)
    TtyEndpoint(path) a tty or pty slave path (the HIL rig's pty, as the native board's --host)
    QueueEndpoint()   in-process: a test feeds .inbox and reads .outbox
"""
from __future__ import annotations

import os
import select
import socket
import termios
import tty


class TcpServer:
    def __init__(self, port: int = 0, host: str = "127.0.0.1"):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, port))
        self.sock.listen(1)
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.url = f"socket://{host}:{self.port}"
        self.client: socket.socket | None = None

    def _accept(self) -> None:
        if self.client is None:
            try:
                self.client, _ = self.sock.accept()
                self.client.setblocking(False)
                self.client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            except BlockingIOError:
                pass

    def pending(self) -> bool:
        self._accept()
        socks = [s for s in (self.client, self.sock) if s is not None]
        return bool(select.select(socks, [], [], 0)[0])

    def poll(self) -> bytes:
        self._accept()
        if self.client is None:
            return b""
        try:
            data = self.client.recv(4096)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:  # the client went away: wait for the next one
            self.client.close()
            self.client = None
        return data

    def send(self, data: bytes) -> None:
        if self.client is None:
            return  # nobody listening: the bytes leave the UART into an open line
        try:
            self.client.sendall(data)
        except OSError:
            self.client.close()
            self.client = None

    def close(self) -> None:
        for s in (self.client, self.sock):
            if s is not None:
                s.close()


class TtyEndpoint:
    def __init__(self, path: str):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        if os.isatty(self.fd):
            tty.setraw(self.fd)
            attrs = termios.tcgetattr(self.fd)
            attrs[1] = 0  # no output processing (see host/bipedq/hil.py Pty)
            termios.tcsetattr(self.fd, termios.TCSANOW, attrs)

    def pending(self) -> bool:
        return bool(select.select([self.fd], [], [], 0)[0])

    def poll(self) -> bytes:
        try:
            return os.read(self.fd, 4096)
        except (BlockingIOError, OSError):
            return b""

    def send(self, data: bytes) -> None:
        while data:
            try:
                n = os.write(self.fd, data)
            except BlockingIOError:
                select.select([], [self.fd], [], 0.1)
                continue
            data = data[n:]

    def close(self) -> None:
        os.close(self.fd)


class QueueEndpoint:
    def __init__(self):
        self.inbox = bytearray()
        self.outbox = bytearray()

    def pending(self) -> bool:
        return bool(self.inbox)

    def poll(self) -> bytes:
        data, self.inbox = bytes(self.inbox), bytearray()
        return data

    def send(self, data: bytes) -> None:
        self.outbox += data

    def close(self) -> None:
        pass
