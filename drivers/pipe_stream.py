"""A pipe or a FIFO read as a port: a program's printed lines, `producer | tumblecal capture
tumble --driver lines --port -`, or `mkfifo` for the app, whose terminal is its stdin.

A sensor on I2C (a Raspberry Pi's BNO055) has no serial port: the script reading it prints its
lines, and this hands them to the lines driver as a port would.
"""

import fcntl
import os
import select
import stat
import struct
import sys
import termios
import time
from collections.abc import Callable

from tumblecal.drivers.source import PortError, Stopped

STDIN_PORT = "-"
# how long a FIFO is waited on for a program to write to it: one started first waits, in its
# open(), for the capture to open the FIFO, then writes within its first loop
WRITER_WAIT_S = 5.0


def is_pipe(port: str | None) -> bool:
    """Whether `port` names stdin (`-`) or a FIFO, which no serial port library opens."""
    if port is None or port == STDIN_PORT:
        return port is not None
    try:
        return stat.S_ISFIFO(os.stat(port).st_mode)
    except (OSError, ValueError):  # a pyserial URL, or no such path: not a pipe
        return False


class PipeStream:
    """The part of pyserial's port the lines driver uses, on a pipe: `read(size)` waits up to
    `timeout` for bytes, `in_waiting`, `close()`. Where the writer closes its end, `ended` is
    set and reads return nothing. A FIFO opened before a program writes to it waits for one."""

    def __init__(self, port: str, timeout_s: float) -> None:
        self.port = port
        self.timeout = timeout_s
        self.ended = False
        self._owned = port != STDIN_PORT
        self._written = not self._owned  # a pipe's writer is there when it starts
        self._closed = False
        if not self._owned and sys.stdin.isatty():
            raise PortError(
                "--port - reads the lines a program pipes in (`producer | tumblecal capture ... "
                "--port -`), and stdin here is the terminal: pipe them in, or give the port"
            )
        if not self._owned:
            self._fd = sys.stdin.fileno()
            return
        try:  # without O_NONBLOCK, opening a FIFO waits for a writer
            self._fd = os.open(port, os.O_RDONLY | os.O_NONBLOCK)
        except OSError as error:
            said = (error.strerror or str(error)).lower()
            raise PortError(f"cannot open {port} ({said}): check its permissions") from None
        flags = fcntl.fcntl(self._fd, fcntl.F_GETFL)
        fcntl.fcntl(self._fd, fcntl.F_SETFL, flags & ~os.O_NONBLOCK)

    def wait_for_writer(self, stop: Callable[[], bool]) -> None:
        """Wait, up to WRITER_WAIT_S or until `stop()`, for a program to write to the FIFO: for
        its first bytes, which stay to be read."""
        deadline = time.monotonic() + WRITER_WAIT_S
        while not self._written:
            if self.in_waiting:
                self._written = True
                return
            if stop():
                raise Stopped(f"stopped while waiting for a program to write to {self.port}")
            if time.monotonic() > deadline:
                raise PortError(
                    f"no program has written to {self.port} in {WRITER_WAIT_S:g} s: start the "
                    f"one that writes its lines to it first (producer > {self.port}), then "
                    "capture"
                )
            time.sleep(self.timeout)

    @property
    def in_waiting(self) -> int:
        waiting = fcntl.ioctl(self._fd, termios.FIONREAD, struct.pack("i", 0))
        return int(struct.unpack("i", waiting)[0])

    def read(self, size: int = 1) -> bytes:
        if self.ended:
            return b""
        ready, _, _ = select.select([self._fd], [], [], self.timeout)
        if not ready:
            return b""
        data = os.read(self._fd, size)
        if data:
            self._written = True
        elif self._written:
            self.ended = True
        else:  # a FIFO no program has opened yet reads as ended at once: wait for one
            time.sleep(self.timeout)
        return data

    def close(self) -> None:
        if self._owned and not self._closed:
            os.close(self._fd)
        self._closed = True
