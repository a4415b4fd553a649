"""Opening a serial port, and saying what went wrong with one, for the drivers that use one."""

import contextlib
import errno
import termios
from collections.abc import Iterator

import serial

from tumblecal.drivers.pipe_stream import PipeStream, is_pipe
from tumblecal.drivers.source import PortError

# a vanished port fails in the write, the read or the flush (termios.error is no OSError)
PORT_FAILURES = (serial.SerialException, OSError, termios.error)


def reason(error: BaseException) -> str:
    """An OS error's words without its errno tuple."""
    if isinstance(error, OSError) and error.strerror:
        return error.strerror.lower()
    if isinstance(error, termios.error) and len(error.args) == 2:
        return str(error.args[1]).lower()
    return str(error)


# why the BNO055's driver cannot read a pipe, as `open_port` says it of a pipe given
BOTH_WAYS = (
    "the BNO055's protocol asks the chip for each reading, over a serial port both ways: for "
    "the lines a program prints, --driver lines"
)


def open_port(
    port: str, baud: int, timeout_s: float, both_ways: str = BOTH_WAYS
) -> serial.SerialBase:
    """A path or any pyserial URL (`socket://`, `rfc2217://`, `loop://`), opened, or PortError;
    a pipe is refused, `both_ways` saying why the device needs the port both ways.

    A device is opened exclusively (an flock): two readers of one tty would each get part of its
    bytes, and neither a whole sample."""
    if is_pipe(port):
        raise PortError(f"{port} is a pipe, and {both_ways}")
    try:
        return serial.serial_for_url(port, baudrate=baud, timeout=timeout_s, exclusive=True)
    except (serial.SerialException, OSError, ValueError) as error:
        if isinstance(error, serial.SerialException) and error.errno == errno.EAGAIN:
            raise PortError(  # the lock is held
                f"{port} is in use by another program (another tumblecal capture or app?): "
                "stop it, or give another --port"
            ) from None
        raise PortError(
            f"cannot open {port} ({error}): check the path, that the sensor is plugged in, "
            "and that no other program holds the port"
        ) from None


def open_stream(port: str, baud: int, timeout_s: float) -> serial.SerialBase | PipeStream:
    """A port to read only, as `open_port`, or stdin (`-`) or a FIFO, a program's output."""
    if is_pipe(port):
        return PipeStream(port, timeout_s)
    return open_port(port, baud, timeout_s)


@contextlib.contextmanager
def port_kept(port: str) -> Iterator[None]:
    """Turn a port that vanished mid-use (an unplugged cable) into one PortError."""
    try:
        yield
    except PORT_FAILURES as error:
        raise PortError(f"{port} went away ({reason(error)}): reconnect the sensor") from None


def close_port(handle: serial.SerialBase | PipeStream) -> None:
    with contextlib.suppress(*PORT_FAILURES):  # already gone: nothing left to release
        handle.close()
