"""A pipe or a FIFO read as a port: a program's printed lines, `producer | tumblecal capture
tumble --driver lines --port -`, or `mkfifo` for the app, whose terminal is its stdin.

A sensor on I2C (a Raspberry Pi's BNO055) has no serial port: the script reading it prints its
lines, and this hands them to the lines driver as a port would.
"""

import fcntl
import os
import re
import select
import stat
import struct
import sys
import termios
import threading
import time
from collections.abc import Callable

from tumblecal.drivers.source import OpeningStopped, PortError

STDIN_PORT = "-"
LAST_BREAK = re.compile(rb"[\r\n]")  # any line break, for what follows the last
MAX_CARRIED = 4096  # bytes of a line being written, as the lines driver's longest
HANDOVER_S = 2.0  # a capture ends within a block, or a wait to open within its next check
PIPE_READS = 64  # of MAX_CARRIED each, to empty a full pipe (64 KiB on Linux) four times over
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
                raise OpeningStopped(f"stopped while waiting for a program to write to {self.port}")
            if time.monotonic() > deadline:
                raise PortError(
                    f"no program has written to {self.port} in {WRITER_WAIT_S:g} s: start the "
                    f"one that writes its lines to it first (producer > {self.port}), then "
                    "capture"
                )
            time.sleep(self.timeout)

    @property
    def in_waiting(self) -> int:
        return self._unread()

    def _unread(self) -> int:
        """The bytes in the pipe."""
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


class KeptFifo(PipeStream):
    """A FIFO held open from one capture to the next, as the app holds it: a program writing
    to it would die of a closed pipe (BrokenPipeError) as each capture ended, and need starting
    again. Between captures (after `close()`) its lines are read and dropped, so the program
    never blocks on a full pipe, and the next capture (`take_up()`) reads what it writes from
    then on; `shut()` closes it. A program that ends and is started again writes to the same
    FIFO, and the next capture waits for it as the first did."""

    def __init__(self, port: str, timeout_s: float) -> None:
        super().__init__(port, timeout_s)
        self._carry = b""  # the line being written as the dropping stopped: it is of now
        self._dropping = threading.Event()
        self._reading = threading.Lock()  # one reader at a time: the dropping, or a capture
        self._dropper: threading.Thread | None = None
        self._free = threading.Event()  # no capture reads it
        self._free.set()

    def take_up(self) -> None:
        """For the next capture: stop dropping lines, and read on from here: what the program
        wrote before, up to the line it is writing, is dropped. A capture that is still
        ending (the app's escape, then space at once) is waited for: two would split the rows."""
        if not self._free.wait(HANDOVER_S):
            raise PortError(
                f"{self.port} is still read by the capture before: try again in a moment"
            )
        self._free.clear()
        self._dropping.clear()
        with self._reading:  # the dropping's last read is over
            for _ in range(PIPE_READS):
                if self.ended or not self._unread():
                    break
                self._drop_read()
            self.ended = False

    @property
    def in_waiting(self) -> int:
        return len(self._carry) + self._unread()

    def read(self, size: int = 1) -> bytes:
        if self._carry:
            data, self._carry = self._carry[:size], self._carry[size:]
            return data
        with self._reading:
            return super().read(size)

    def close(self) -> None:
        """The capture is over: drop the lines until the next takes the FIFO up."""
        if self._closed:
            return
        self._dropping.set()
        self._free.set()
        if self._dropper is None:
            self._dropper = threading.Thread(target=self._drop, daemon=True)
            self._dropper.start()

    def shut(self) -> None:
        self._closed = True
        self._dropping.clear()
        with self._reading:
            os.close(self._fd)

    def _drop(self) -> None:
        while not self._closed:
            if not self._dropping.wait(self.timeout):
                continue
            with self._reading:
                if self._dropping.is_set():
                    self._drop_read()

    def _drop_read(self) -> None:
        """One read, dropped but for the line being written, which the next capture may take."""
        data = PipeStream.read(self, MAX_CARRIED)
        if data:
            self._carry = LAST_BREAK.split(self._carry + data)[-1][-MAX_CARRIED:]
        elif self.ended:  # the program went: one started again writes to the FIFO
            self.ended = False
            self._written = False  # and the next capture waits for it
            self._carry = b""
