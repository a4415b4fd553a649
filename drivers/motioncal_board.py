"""A board running MotionCal's calibration sketch, over its serial port: what calibration it
holds, read from the `Cal1:` and `Cal2:` lines it prints, and a calibration sent to it as
MotionCal's "Send Cal" does, checked by the lines it prints back (`algorithms.motioncal`)."""

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from tumblecal.algorithms.motioncal import BoardCalibration, echoed_calibration
from tumblecal.drivers.serial_lines import LINE_BREAK
from tumblecal.drivers.serial_port import close_port, open_port, port_kept
from tumblecal.drivers.source import DeviceError

READ_TIMEOUT_S = 0.05
SAVED = "Wrote calibration"
NOT_SAVED = "Couldn't save calibration"  # after `**WARNING** `
SKETCHES = "MotionCal's calibration sketch (Adafruit AHRS `calibration`, PJRC `CalibrateSensors`)"


@dataclass(frozen=True)
class Landed:
    """A sent calibration the board printed back: whether it said it saved it (None: it said
    neither way, as PJRC's sketch does not)."""

    held: BoardCalibration
    saved: bool | None


class MotionCalBoard:
    """The sketch's board on `port`; `clock` times the waits."""

    def __init__(
        self, port: str, baud: int = 115200, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.port = port
        self._clock = clock
        self._serial = open_port(
            port,
            baud,
            READ_TIMEOUT_S,
            "a calibration goes to the board over its serial port, which the board's lines come "
            "back on: give the port",
        )
        self._pending = bytearray()
        self.lines_read = 0

    def _lines(self, wait_s: float) -> Iterator[str]:
        """The board's lines as they come, for `wait_s`."""
        deadline = self._clock() + wait_s
        while self._clock() < deadline:
            with port_kept(self.port):
                self._pending += self._serial.read(max(1, self._serial.in_waiting))
            *whole, rest = LINE_BREAK.split(self._pending)
            self._pending = bytearray(rest)
            for line in whole:
                self.lines_read += 1
                yield line.decode("utf-8", errors="replace").strip()

    def _echoes(self, wait_s: float) -> Iterator[tuple[str, BoardCalibration | None]]:
        """Each line, with the calibration a `Cal2:` line and the `Cal1:` before it echo."""
        cal1 = None
        for line in self._lines(wait_s):
            if line.startswith("Cal1:"):
                cal1 = line
            held = echoed_calibration(cal1, line) if cal1 and line.startswith("Cal2:") else None
            yield line, held

    def held(self, wait_s: float) -> BoardCalibration:
        """The calibration the board prints that it holds, within `wait_s`."""
        for _, held in self._echoes(wait_s):
            if held is not None:
                return held
        heard = (
            f"{self.lines_read} lines, none of them Cal1: and Cal2:"
            if self.lines_read
            else "nothing (check --baud)"
        )
        raise DeviceError(
            f"{self.port} printed {heard} in {wait_s:g} s: is the board running {SKETCHES}?"
        )

    def send(self, calibration: BoardCalibration, wait_s: float) -> Landed:
        """Send the packet, and wait `wait_s` for the board to print it back."""
        with port_kept(self.port):
            self._serial.write(calibration.packet())
            self._serial.flush()
        saved: bool | None = None
        last = None
        for line, held in self._echoes(wait_s):
            if line.endswith(SAVED):
                saved = True
            elif line.endswith(NOT_SAVED):
                saved = False
            if held is not None and calibration.echoes(held):
                return Landed(held, saved)
            last = held or last
        said = "" if last is None else f"; it holds another (hard iron {_ut(last)} uT)"
        raise DeviceError(
            f"{self.port} did not print the calibration back in {wait_s:g} s{said}: send it "
            f"again, or wait longer (--wait); does the board run {SKETCHES}, which takes it?"
        )

    def close(self) -> None:
        close_port(self._serial)


def _ut(calibration: BoardCalibration) -> str:
    return " ".join(f"{v:.2f}" for v in calibration.mag_hardiron_ut)
