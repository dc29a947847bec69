"""pyserial URL handler `cm530emu://NAME`: a Board in this process, driven by its host link.

    from cm530emu import inprocess
    inprocess.register("b1", board)                    # board built with pc_link=QueueEndpoint()
    RobotLink("cm530emu://b1")                          # the real host client, no thread, no socket

Reading runs the emulator until the firmware has sent something or the read's timeout (in
emulated time) passes, so a single thread drives both sides and a test is deterministic: the host's
bytes enter USART3 at the emulated time the read that follows them starts.
"""
from __future__ import annotations

from serial.serialutil import SerialBase, SerialException

from . import inprocess

WALL_LIMIT_S = 30.0  # a safety limit on one read, never a speed figure


class Serial(SerialBase):
    def open(self) -> None:
        if not self._port:
            raise SerialException("cm530emu:// needs a board name")
        name = self._port.split("://", 1)[-1]
        try:
            self.board, self.endpoint = inprocess.lookup(name)
        except KeyError:
            raise SerialException(f"no emulated board registered as {name!r}") from None
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def _reconfigure_port(self, *args, **kwargs) -> None:
        pass

    @property
    def in_waiting(self) -> int:
        return len(self.endpoint.outbox)

    def write(self, data) -> int:
        self.endpoint.inbox += bytes(data)
        return len(data)

    def read(self, size: int = 1) -> bytes:
        """The read's timeout counts emulated seconds, not wall seconds: the host then waits as
        long, in the board's time, as it would on a real link, however slowly the emulator runs
        on a loaded machine (the client's own wall-clock deadlines then only see quicker replies)."""
        out = self.endpoint.outbox
        if not out and self._timeout != 0:
            usart = self.board.links[0][0]
            # Like a USB-serial adapter's latency timer: hand over a burst once the UART has
            # gone quiet, not byte by byte (each return costs a trip out of the emulator).
            self.board.run_until(lambda: bool(out) and usart.shifting is None and usart.tdr is None,
                                 timeout_s=self._timeout if self._timeout is not None else 3600.0,
                                 wall_timeout_s=WALL_LIMIT_S, raise_on_timeout=False)
        data = bytes(out[:size])
        del out[:size]
        return data

    def reset_input_buffer(self) -> None:
        self.endpoint.outbox.clear()

    def reset_output_buffer(self) -> None:
        pass

    def flush(self) -> None:
        pass
