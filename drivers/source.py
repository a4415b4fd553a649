"""The one protocol every sample source follows, and the errors sources raise.

A source hands out blocks of rows in the session layout (`t_s`, then counts such as
`ax, ay, az, mx, my, mz, gx, gy, gz`, and extras such as `temp` or `calib_stat`), so a capture
appends what it reads straight to a session's raw file, and the math takes the same blocks.
"""

from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray


class SourceError(Exception):
    """A source failed in a way the user can act on; the message says how."""


class PortError(SourceError):
    """The port cannot be opened, or went away (an unplugged cable)."""


class DeviceError(SourceError):
    """Something answers, but it is not the expected device, or it refuses to work."""


class LinkError(SourceError):
    """The device stopped answering sensibly: timeouts or garbage beyond the retries."""


class OpeningStopped(SourceError):
    """The capture was stopped while its source still waited to open (for a header, or for a
    program to write to a FIFO): nothing was read."""


def never() -> bool:
    """A `stop` for a source opened where an interrupt stops it (a command's Ctrl-C)."""
    return False


class Source(Protocol):
    """Where samples come from: the BNO055 over UART, serial text lines, USB-HID, a replayed
    session or the simulator.

    A source that plays faster than real time (the simulator, a replay) says how much faster
    in `pace`, and one that ends says so in `finished`; one that plays a recording goes on,
    for a resumed capture, after the rows the step kept (`go_on_after(samples)`), where a
    sensor goes on by itself. A sensor has none of the three.
    """

    @property
    def columns(self) -> tuple[str, ...]:
        """The names of a row's values, `t_s` first."""
        ...

    @property
    def rate_hz(self) -> float:
        """The nominal sample rate."""
        ...

    def device(self) -> dict[str, Any]:
        """What the session manifest records: driver, port, chip ids, counts per unit."""
        ...

    def read(self, timeout_s: float) -> NDArray[np.float64]:
        """The rows that arrived within `timeout_s`, shape (n, len(columns)); n may be 0.

        Raises SourceError when the source cannot go on; rows already returned stay valid.
        """
        ...

    def close(self) -> None:
        """Release the port or file; safe to call twice."""
        ...


NINE_AXES = ("ax", "ay", "az", "mx", "my", "mz", "gx", "gy", "gz")
