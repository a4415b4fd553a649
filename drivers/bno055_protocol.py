"""The BNO055's UART protocol as bytes: commands, answers and the registers the drivers use.

Pure: no port, no clock. The driver and the emulator both build on it, so they cannot disagree.

References
----------
.. [1] Bosch BST-BNO055-DS000, section 4.7 (UART protocol) and 4.3 (register map, page 0).
.. [2] Linux drivers/iio/imu/bno055/bno055_ser_core.c: status codes and retry policy.
"""

import struct
from dataclasses import dataclass
from enum import IntEnum

START = 0xAA  # every command
READ_ANSWER = 0xBB  # a successful read's answer
STATUS_ANSWER = 0xEE  # a write's acknowledgement, or a failure
WRITE, READ = 0x00, 0x01
MAX_LENGTH = 128  # data bytes in one transaction

CHIP_ID = 0x00  # 0xA0, then ACC_ID 0xFB, MAG_ID 0x32, GYR_ID 0x0F
SW_REV = 0x04  # LSB, MSB
PAGE_ID = 0x07
ACC_DATA = 0x08  # accel, mag and gyro X, Y, Z: 18 bytes of int16 LE, one consistent burst
DATA_LENGTH = 18
TEMP = 0x34
CALIB_STAT = 0x35
SYS_STATUS = 0x39
SYS_ERR = 0x3A
UNIT_SEL = 0x3B
OPR_MODE = 0x3D
PWR_MODE = 0x3E
SYS_TRIGGER = 0x3F
PROFILE = 0x55  # 22 bytes of offsets and radii, to 0x6A
PROFILE_LENGTH = 22

CHIP_IDS = bytes([0xA0, 0xFB, 0x32, 0x0F])
UNIT_SEL_MG_DPS = 0x01  # accel in mg, gyro in dps, temperature in degC
COUNTS_PER_UNIT = {
    "accel": 1000.0,
    "mag": 16.0,
    "gyro": 16.0,
}  # with UNIT_SEL_MG_DPS: per g, uT, dps


class Mode(IntEnum):
    """OPR_MODE values [1]."""

    CONFIG = 0x00
    ACCONLY = 0x01
    MAGONLY = 0x02
    GYROONLY = 0x03
    ACCMAG = 0x04
    ACCGYRO = 0x05
    MAGGYRO = 0x06
    AMG = 0x07
    IMU = 0x08
    COMPASS = 0x09
    M4G = 0x0A
    NDOF_FMC_OFF = 0x0B
    NDOF = 0x0C


class Status(IntEnum):
    """The status byte after 0xEE [1, 2]."""

    WRITE_SUCCESS = 0x01
    READ_FAIL = 0x02
    WRITE_FAIL = 0x03
    REGMAP_INVALID_ADDRESS = 0x04
    REGMAP_WRITE_DISABLED = 0x05
    WRONG_START_BYTE = 0x06
    BUS_OVER_RUN = 0x07
    MAX_LENGTH = 0x08
    MIN_LENGTH = 0x09
    RECEIVE_CHARACTER_TIMEOUT = 0x0A


def status_name(code: int) -> str:
    try:
        return Status(code).name.lower().replace("_", " ")
    except ValueError:
        return f"unknown status 0x{code:02X}"


def read_command(register: int, length: int) -> bytes:
    """`AA 01 reg len`: read `length` bytes from `register`."""
    _check(register, length)
    return bytes([START, READ, register, length])


def write_command(register: int, data: bytes) -> bytes:
    """`AA 00 reg len data...`: write `data` from `register`."""
    _check(register, len(data))
    return bytes([START, WRITE, register, len(data)]) + bytes(data)


def _check(register: int, length: int) -> None:
    if not 0 <= register <= 0x7F:
        raise ValueError(f"register 0x{register:X} is outside the map (0x00..0x7F)")
    if not 1 <= length <= MAX_LENGTH:
        raise ValueError(f"a transaction carries 1..{MAX_LENGTH} bytes, not {length}")


@dataclass(frozen=True)
class Answer:
    """One answer from the chip: the data of a read, or a status."""

    data: bytes | None = None
    status: int | None = None

    @property
    def ok(self) -> bool:
        return self.data is not None or self.status == Status.WRITE_SUCCESS


def parse_answer(
    buffer: bytes | bytearray, expected_length: int | None = None
) -> tuple[Answer | None, int]:
    """The first whole answer in `buffer`, and how many bytes it (and any garbage before it) used.

    Bytes that cannot start an answer are line noise and are skipped: anything but 0xBB or 0xEE,
    an 0xEE not followed by a known status, and (given `expected_length`, the length asked for)
    an 0xBB followed by another length. Returns (None, n) when no whole answer is there yet, n
    being the garbage that can already be dropped.
    """
    skipped = 0
    while skipped < len(buffer):
        head = buffer[skipped]
        if head not in (READ_ANSWER, STATUS_ANSWER):
            skipped += 1
            continue
        if skipped + 1 >= len(buffer):
            return None, skipped
        second = buffer[skipped + 1]
        if head == STATUS_ANSWER:
            if second in Status._value2member_map_:
                return Answer(status=second), skipped + 2
            skipped += 1
            continue
        if expected_length is not None and second != expected_length:
            skipped += 1
            continue
        if skipped + 2 + second > len(buffer):
            return None, skipped
        return Answer(data=bytes(buffer[skipped + 2 : skipped + 2 + second])), skipped + 2 + second
    return None, skipped


def unpack_data(data: bytes) -> tuple[int, ...]:
    """The nine int16 of an 18-byte ACC_DATA burst: accel, mag, gyro X, Y, Z, in counts."""
    return struct.unpack("<9h", data)


def pack_data(values: tuple[int, ...] | list[int]) -> bytes:
    """The inverse of `unpack_data`, clipped to int16 as the chip saturates."""
    return struct.pack("<9h", *(max(-32768, min(32767, int(v))) for v in values))
