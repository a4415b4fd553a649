"""A device served on a pseudo-terminal, for tests and demos without one: a real pyserial opens
`path` as it would the device's port."""

import contextlib
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from typing import Self

TICK_S = 0.01  # how often the device is given what the host wrote, and the time


class PtyDevice:
    """Serves `exchange(received, now)` on a pseudo-terminal: it is given the bytes the host
    wrote (none, every TICK_S, so a device that talks unasked can) and what it returns is
    written back. Subclasses hold the device; `lock` guards it from the serving thread."""

    def __init__(
        self, name: str, clock: Callable[[], float] = time.monotonic, drop_unread: bool = False
    ) -> None:
        self.clock = clock
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        # a device that talks unasked would block once the unread lines fill the terminal's
        # buffer: it drops them instead, as a board does whose port nothing reads
        os.set_blocking(self._master, not drop_unread)
        self.path = os.ttyname(self._slave)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name=name, daemon=True)
        self._thread.start()

    def exchange(self, received: bytes, now: float) -> bytes:
        raise NotImplementedError

    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], TICK_S)
            try:
                data = os.read(self._master, 256) if ready else b""
            except OSError:
                return
            with self.lock:
                answer = self.exchange(data, self.clock())
            if answer:
                self._write(answer)

    def _write(self, data: bytes) -> None:
        with contextlib.suppress(OSError):  # unplugged meanwhile, or unread and dropped
            os.write(self._master, data)

    def unplug(self) -> None:
        """Pull the cable: the host's next read or write fails."""
        self._stop.set()
        self._thread.join()
        for descriptor in (self._master, self._slave):
            with contextlib.suppress(OSError):  # already closed
                os.close(descriptor)

    def close(self) -> None:
        if not self._stop.is_set():
            self.unplug()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
