"""MotionCal's calibration packet: what its "Send Cal" writes to a board, and what the board's
sketch prints back.

The sketches MotionCal reads print `Raw:` lines of nine integers (accelerometer, gyroscope,
magnetometer) and take a 68-byte packet back [1] [2]: the signature 117, 84; sixteen float32,
little-endian (accelerometer zero-g, gyroscope zero-rate, magnetometer hard iron, the field's
strength, the six entries of the symmetric soft-iron matrix); and a CRC-16 (poly 0xA001, start
0xFFFF) of the first 66 bytes, least significant byte first, so that the CRC of all 68 is 0.
The board stores it and prints it back now and then, `Cal1:` (the first ten floats, 3 decimals)
and `Cal2:` (the soft iron's nine entries, 4 decimals), which is how a sender knows it landed.

The board corrects its readings as `mag = softiron @ (mag_ut - hardiron)`, `accel - zerog`,
`gyro - zerorate`: an offset alone for the accelerometer and gyroscope, in the units of its
library (`LIBRARIES`).

References
----------
.. [1] P. Stoffregen, MotionCal `send_calibration` and NXPMotionSense `CalibrateSensors`;
   `readMotionSensor` subtracts offsets in g and dps, then applies the soft iron in uT.
.. [2] Adafruit_Sensor_Calibration `calibrate()` and Adafruit AHRS `calibration.ino`: the
   same packet, offsets in m/s^2 and rad/s.
"""

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.onboard import (
    firmware_gain,
    fit_of,
    refuse_turned_axes,
    symmetric_gain,
    zero_reading,
)
from tumblecal.algorithms.simulate import device_counts
from tumblecal.algorithms.sketch_events import EVENT_COUNTS_PER_UNIT, EVENT_UNITS
from tumblecal.algorithms.tables import MOTIONCAL_COUNTS

SIGNATURE = bytes([117, 84])
PACKET_BYTES = 68
FLOATS = 16
# the soft iron's six entries in packet order, as (row, column)
SOFT_IRON_ENTRIES = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
ECHO_DECIMALS = (3, 4)  # of the `Cal1:` and `Cal2:` lines
SOFT_IRON = "MotionCal's soft iron"
RAW_LINES_SAY = {
    sensor: f"MotionCal's Raw: lines are {counts:g}" for sensor, counts in MOTIONCAL_COUNTS.items()
}
NO_FIELD_UT = 50.0  # what a board's sketch holds before any calibration (NXPMotionSense)


@dataclass(frozen=True)
class Library:
    """The units a board's library takes the accelerometer's and gyroscope's offsets in."""

    name: str
    accel_unit: str
    accel_per_g: float
    gyro_unit: str
    gyro_per_dps: float


LIBRARIES = {
    # the unified sensor units Adafruit's events give: m/s^2, rad/s
    "adafruit": Library(
        "Adafruit_Sensor_Calibration",
        EVENT_UNITS["accel"],
        EVENT_COUNTS_PER_UNIT["accel"],
        EVENT_UNITS["gyro"],
        EVENT_COUNTS_PER_UNIT["gyro"],
    ),
    "pjrc": Library("NXPMotionSense", "g", 1.0, "dps", 1.0),
}


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """The sketches' `crc16_update` over `data`: CRC-16/MODBUS."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


@dataclass(frozen=True, eq=False)
class BoardCalibration:
    """What a MotionCal sketch stores: offsets in its library's units, the soft iron in uT."""

    accel_zerog: NDArray[np.float64]  # (3,)
    gyro_zerorate: NDArray[np.float64]  # (3,)
    mag_hardiron_ut: NDArray[np.float64]  # (3,)
    mag_field_ut: float
    mag_softiron: NDArray[np.float64]  # (3, 3), symmetric

    @classmethod
    def blank(cls) -> "BoardCalibration":
        """A board's before any calibration: no offsets, an identity soft iron."""
        return cls(np.zeros(3), np.zeros(3), np.zeros(3), NO_FIELD_UT, np.eye(3))

    def floats(self) -> NDArray[np.float64]:
        """The packet's sixteen values, in its order."""
        soft = [self.mag_softiron[i, j] for i, j in SOFT_IRON_ENTRIES]
        return np.array(
            [
                *self.accel_zerog,
                *self.gyro_zerorate,
                *self.mag_hardiron_ut,
                self.mag_field_ut,
                *soft,
            ]
        )

    @classmethod
    def of_floats(cls, values: NDArray[np.float64]) -> "BoardCalibration":
        soft = np.zeros((3, 3))
        for (i, j), value in zip(SOFT_IRON_ENTRIES, values[10:16], strict=True):
            soft[i, j] = soft[j, i] = value
        return cls(values[0:3], values[3:6], values[6:9], float(values[9]), soft)

    def packet(self) -> bytes:
        body = SIGNATURE + struct.pack("<16f", *self.floats())
        return body + crc16(body).to_bytes(2, "little")

    @classmethod
    def of_packet(cls, packet: bytes) -> "BoardCalibration":
        """The calibration a whole packet carries; ValueError for one a sketch would drop."""
        if len(packet) != PACKET_BYTES or packet[:2] != SIGNATURE or crc16(packet) != 0:
            raise ValueError("not a MotionCal calibration packet (signature, length or CRC)")
        floats = np.array(struct.unpack("<16f", packet[2:66]), dtype=np.float64)
        return cls.of_floats(floats)

    def echo_lines(self) -> tuple[str, str]:
        """The `Cal1:` and `Cal2:` lines a sketch prints of it."""
        cal1, cal2 = ECHO_DECIMALS
        first = self.floats()[:10]
        return (
            "Cal1:" + ",".join(arduino_float(v, cal1) for v in first),
            "Cal2:" + ",".join(arduino_float(v, cal2) for v in self.mag_softiron.ravel()),
        )

    def echoes(self, echoed: "BoardCalibration") -> bool:
        """Whether `echoed`, read from a board's lines, is this calibration at their decimals."""
        cal1, cal2 = ECHO_DECIMALS
        sent = self.floats().astype(np.float32).astype(np.float64)  # as the packet holds them
        # half the last digit printed, and the board's own float32 arithmetic as it rounds
        near_first = np.abs(sent[:10] - echoed.floats()[:10]) <= 0.5 * 10.0**-cal1 + 1e-5
        near_soft = (
            np.abs(self.of_floats(sent).mag_softiron - echoed.mag_softiron)
            <= 0.5 * 10.0**-cal2 + 1e-5
        )
        return bool(near_first.all() and near_soft.all())

    def to_dict(self, library: Library) -> dict[str, Any]:
        return {
            "accel_zerog": {"value": self.accel_zerog.tolist(), "unit": library.accel_unit},
            "gyro_zerorate": {"value": self.gyro_zerorate.tolist(), "unit": library.gyro_unit},
            "mag_hardiron": {"value": self.mag_hardiron_ut.tolist(), "unit": "uT"},
            "mag_field": {"value": self.mag_field_ut, "unit": "uT"},
            "mag_softiron": self.mag_softiron.tolist(),
        }


def arduino_float(value: float, decimals: int) -> str:
    """`Serial.print(value, decimals)`: the magnitude rounded half up, then its sign."""
    scaled = math.floor(abs(value) * 10**decimals + 0.5)
    text = f"{scaled // 10**decimals}.{scaled % 10**decimals:0{decimals}d}"
    return f"-{text}" if value < 0 else text


def echoed_calibration(cal1: str, cal2: str) -> BoardCalibration | None:
    """The calibration a board's `Cal1:` and `Cal2:` lines say it holds; None for lines that
    are not whole (a line cut by a reset, noise)."""
    try:
        first = [float(v) for v in cal1.split(":", 1)[1].split(",")]
        soft = [float(v) for v in cal2.split(":", 1)[1].split(",")]
    except (IndexError, ValueError):
        return None
    if len(first) != 10 or len(soft) != 9 or not np.isfinite(first + soft).all():
        return None
    values = np.array(first)
    return BoardCalibration(
        values[0:3], values[3:6], values[6:9], float(values[9]), np.reshape(soft, (3, 3))
    )


@dataclass(frozen=True)
class BoardPacket:
    """A calibration file's sensors as a MotionCal sketch takes them, and what could not go."""

    calibration: BoardCalibration
    library: Library
    kept: tuple[str, ...]  # sensors the calibration lacks: the board's own values, or zero
    notes: tuple[str, ...]  # what the packet leaves out of the fit


def board_packet(
    calibration: Mapping[str, Any], library: Library, board: BoardCalibration | None = None
) -> BoardPacket:
    """The packet of `calibration` (the calibration file's dict) for a board whose library is
    `library`; the fields of a sensor it lacks are `board`'s (what the board holds), else blank.

    Each sensor's counts are taken to the board's units at the counts per unit the calibration
    states (`device.counts_per_unit`); the magnetometer's soft iron is `counts_per_ut * A`
    without the turn a fit may hold, and each offset the raw value that corrects to zero,
    `-inv(A) b`."""
    counts = device_counts(calibration.get("device", {}))
    sensors = calibration.get("sensors", {})
    ours = board or BoardCalibration.blank()
    if "mag" not in sensors:
        raise CalibrationError(
            "MotionCal's packet is a magnetometer's calibration, and this one has none: record "
            "a tumble or minmax step into the session, then replay it"
        )
    notes: list[str] = []
    mag = sensors["mag"]
    refuse_turned_axes(mag, SOFT_IRON, "turn them in the board's code")
    A, b = fit_of(mag)
    gain = firmware_gain(A, counts["mag"], "mag", RAW_LINES_SAY["mag"])
    soft = symmetric_gain(gain, SOFT_IRON, notes)
    hardiron = zero_reading(gain, b)
    zerog, zerorate, kept = ours.accel_zerog, ours.gyro_zerorate, []
    for sensor, per_unit in (("accel", library.accel_per_g), ("gyro", library.gyro_per_dps)):
        if sensor not in sensors:
            kept.append(sensor)
            continue
        A, b = fit_of(sensors[sensor])
        firmware_gain(A, counts[sensor], sensor, RAW_LINES_SAY[sensor])
        offset = zero_reading(A, b) / counts[sensor] * per_unit
        zerog, zerorate = (offset, zerorate) if sensor == "accel" else (zerog, offset)
        spread = 100 * float(np.max(np.abs(A * counts[sensor] - np.eye(3))))
        notes.append(
            f"the board corrects the {sensor}'s offset alone: its scale and cross-axis terms "
            f"(up to {spread:.2f}% here) stay in the calibration file"
        )
    packet = BoardCalibration(zerog, zerorate, hardiron, float(mag["reference_magnitude"]), soft)
    return BoardPacket(packet, library, tuple(kept), tuple(notes))


def board_maps(
    held: BoardCalibration, library: Library, counts: Mapping[str, float]
) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """What a board holds as `corrected = A @ raw + b` of raw counts (`counts` per g, uT, dps,
    a session's), in g, uT and dps: its `softiron @ (mag_uT - hardiron)`, `accel - zerog` and
    `gyro - zerorate`, the offsets in `library`'s units."""
    eye = np.eye(3)
    return {
        "mag": (held.mag_softiron / counts["mag"], -held.mag_softiron @ held.mag_hardiron_ut),
        "accel": (eye / counts["accel"], -held.accel_zerog / library.accel_per_g),
        "gyro": (eye / counts["gyro"], -held.gyro_zerorate / library.gyro_per_dps),
    }


def motioncal_document(calibration: Mapping[str, Any], library: Library) -> dict[str, Any]:
    """`export --format motioncal`: the packet, its values in the board's units, and what it
    leaves out; a sensor the calibration lacks goes as a blank board's (zero)."""
    sent = board_packet(calibration, library)
    return {
        "format": "tumblecal-motioncal",
        "format_version": 1,
        "session": calibration["session"],
        "revision": calibration["revision"],
        "library": library.name,
        "model": "mag = softiron @ (mag_uT - hardiron); accel - zerog; gyro - zerorate",
        "values": sent.calibration.to_dict(library),
        "zero_for": list(sent.kept),
        "bytes": list(sent.calibration.packet()),
        "hex": sent.calibration.packet().hex(" ").upper(),
        "notes": list(sent.notes),
    }
