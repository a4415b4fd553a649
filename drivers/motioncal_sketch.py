"""A board running MotionCal's calibration sketch, served on a pseudo-terminal, for tests and
demos without one.

`CalibrationSketch` is the sketch's loop, clocked from outside so tests can be exact: each loop
prints a `Raw:` line of the next reading, takes at most one byte of an incoming calibration
packet (the sketches read one a loop, so a packet takes 68 loops), and now and then prints what
it holds, `Cal1:` then, as many loops on, `Cal2:`. Adafruit AHRS's `calibration.ino` (`ADAFRUIT`)
also prints a `Uni:` line a loop, and answers a packet that lands `Wrote calibration`, or
`**WARNING** Couldn't save calibration` where its flash cannot be written (`saves=False`),
keeping it until a reset; PJRC's `CalibrateSensors` (`PJRC`) says neither.
"""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.motioncal import (
    PACKET_BYTES,
    SIGNATURE,
    BoardCalibration,
    crc16,
)
from tumblecal.algorithms.simulate import BNO055_COUNTS
from tumblecal.algorithms.sketch_events import EVENT_COUNTS_PER_UNIT
from tumblecal.algorithms.tables import MOTIONCAL_COLUMNS
from tumblecal.drivers.pty_device import PtyDevice
from tumblecal.drivers.source import NINE_AXES

LOOP_HZ = 100.0  # the sketch's `delay(10)` a loop, its prints aside


@dataclass(frozen=True)
class SketchKind:
    """How one of MotionCal's sketches talks, besides its `Raw:` lines."""

    cal_every: int  # loops from one `Cal2:` line to the next, the `Cal1:` halfway
    units_line: bool  # a `Uni:` line a loop, the reading in units
    says_saved: bool  # a line for a packet that lands


ADAFRUIT = SketchKind(cal_every=100, units_line=True, says_saved=True)
PJRC = SketchKind(cal_every=200, units_line=False, says_saved=False)


class CalibrationSketch:
    """The sketch's loop over `readings` (n, 9): accelerometer g, gyroscope dps, magnetometer
    uT, as MotionCal's `Raw:` lines order them, played in a loop at `rate_hz`."""

    def __init__(
        self,
        readings: NDArray[np.float64],
        rate_hz: float = LOOP_HZ,
        saves: bool = True,
        kind: SketchKind = ADAFRUIT,
    ) -> None:
        self.readings = np.asarray(readings, dtype=np.float64)
        if self.readings.ndim != 2 or self.readings.shape[1] != 9 or not len(self.readings):
            raise ValueError("the sketch plays readings of shape (n, 9): accel, gyro, mag")
        self.rate_hz = rate_hz
        self.saves = saves
        self.kind = kind
        self.stored = BoardCalibration.blank()
        self.saved: BoardCalibration | None = None  # what its flash holds
        self.loops = 0
        self._loop_count = 0  # the sketch's `loopcount`, which times the Cal lines
        self._started: float | None = None
        self._inbox = bytearray()  # what the host sent, waiting for the sketch to read it
        self._packet = bytearray()  # the sketch's `caldata[0:calcount]`

    def exchange(self, received: bytes, now: float) -> bytes:
        """Take the host's bytes; the lines of the loops due by `now`."""
        self._inbox += received
        if self._started is None:
            self._started = now
        due = math.floor((now - self._started) * self.rate_hz) + 1
        printed = []
        while self.loops < due:
            printed.append(self._loop())
        return "".join(printed).encode()

    def _loop(self) -> str:
        reading = self.readings[self.loops % len(self.readings)]
        self.loops += 1
        accel_mps2 = reading[:3] * EVENT_COUNTS_PER_UNIT["accel"]  # as Adafruit events give it
        gyro_rps = np.radians(reading[3:6])
        mag_ut = reading[6:]
        raw = [
            *(int(v * 8192 / 9.8) for v in accel_mps2),  # the sketch's own factors, truncated
            *(int(math.degrees(v) * 16) for v in gyro_rps),
            *(int(v * 10) for v in mag_ut),
        ]
        lines = ["Raw:" + ",".join(str(v) for v in raw)]
        if self.kind.units_line:
            units = [*(f"{v:.2f}" for v in accel_mps2), *(f"{v:.4f}" for v in gyro_rps)]
            lines.append("Uni:" + ",".join(units + [f"{v:.2f}" for v in mag_ut]))
        self._loop_count += 1
        lines += self._receive()
        if self._loop_count == self.kind.cal_every // 2:
            lines.append(self.stored.echo_lines()[0])
        if self._loop_count >= self.kind.cal_every:
            lines.append(self.stored.echo_lines()[1])
            self._loop_count = 0
        return "".join(f"{line}\r\n" for line in lines)

    def _receive(self) -> list[str]:
        """The sketch's `receiveCalibration`: one byte of the inbox a loop."""
        if not self._inbox:
            return []
        byte = self._inbox.pop(0)
        if not self._packet and byte != SIGNATURE[0]:
            return []
        if len(self._packet) == 1 and byte != SIGNATURE[1]:
            self._packet.clear()
            return []
        self._packet.append(byte)
        if len(self._packet) < PACKET_BYTES:
            return []
        if crc16(bytes(self._packet)) == 0:
            self.stored = BoardCalibration.of_packet(bytes(self._packet))
            self._packet.clear()
            if self.saves:
                self.saved = self.stored
            if not self.kind.says_saved:
                return []
            return ["Wrote calibration" if self.saves else "**WARNING** Couldn't save calibration"]
        # a bad packet: resynchronise on a signature inside it, as the sketch does
        for start in range(2, PACKET_BYTES - 1):
            if self._packet[start : start + 2] == SIGNATURE:
                del self._packet[:start]
                return []
        self._packet = bytearray(SIGNATURE[:1]) if self._packet[-1] == SIGNATURE[0] else bytearray()
        return []

    def reset(self) -> None:
        """The board restarts: it loads what its flash holds."""
        self.stored = self.saved or BoardCalibration.blank()
        self._loop_count = 0
        self._inbox.clear()
        self._packet.clear()


def sketch_readings(counts: NDArray[np.float64]) -> NDArray[np.float64]:
    """A BNO055's counts (n, 9) in `NINE_AXES` order as the readings (n, 9) the sketch plays:
    accelerometer g, gyroscope dps, magnetometer uT, in MotionCal's order."""
    order = [NINE_AXES.index(name) for name in MOTIONCAL_COLUMNS]
    per_unit = np.repeat([BNO055_COUNTS[sensor] for sensor in ("accel", "gyro", "mag")], 3)
    return np.asarray(counts, dtype=np.float64)[:, order] / per_unit


class PtyCalibrationSketch(PtyDevice):
    """A board running the sketch, on a pseudo-terminal. Lines the host does not read in time
    are lost, as a board's are when nothing reads its port."""

    def __init__(
        self, sketch: CalibrationSketch, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.sketch = sketch
        super().__init__("motioncal-sketch", clock, drop_unread=True)

    def exchange(self, received: bytes, now: float) -> bytes:
        return self.sketch.exchange(received, now)
