"""The BNO055 over its own UART protocol (PS1 high, PS0 low): raw accel, mag and gyro counts.

The chip is put in AMG mode (all three sensors, no fusion) with accel in mg and gyro in dps, so a
count is 1 mg, 1/16 uT and 1/16 dps: the units every session step records. Each sample is one
burst read of 0x08..0x35, which carries the nine axes, the temperature and CALIB_STAT at once.

The link is fragile [1, 2]: input is flushed before each command, an answer is awaited for at most
100 ms, a failure (any `EE` but 01, or silence) is retried after 40 ms, five attempts in all, and
line noise before an answer is skipped. A chip that resets mid-capture (a brown-out: silence while
it boots, then CONFIG mode with zeroed data and default units) is set up again and counted in
`resets`; no row comes from it meanwhile.

References
----------
.. [1] Linux drivers/iio/imu/bno055/bno055_ser_core.c: timeouts, pauses and retries.
.. [2] Adafruit_BNO055 (UART variant): a throw-away PAGE_ID write first, retry on `EE 07`.
"""

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.drivers import bno055_protocol as p
from tumblecal.drivers.serial_port import close_port, open_port, port_kept
from tumblecal.drivers.source import NINE_AXES, DeviceError, LinkError, SourceError

BAUD = 115200
ANSWER_TIMEOUT_S = 0.1
RETRY_PAUSE_S = 0.04
ATTEMPTS = 5
MODE_SWITCH_S = 0.03  # datasheet 7 ms from CONFIG and 19 ms to it; drivers wait 20-30 ms
BOOT_S = 0.65  # datasheet: from a reset to CONFIG mode
SAMPLE_START, SAMPLE_LENGTH = p.ACC_DATA, p.CALIB_STAT - p.ACC_DATA + 1  # 0x08..0x35
COLUMNS = ("t_s", *NINE_AXES, "temp", "calib_stat")
HEARD_KEPT = 512  # line noise kept while an answer is awaited, to tell a text stream by


def text_line(noise: bytes | bytearray) -> str | None:
    """The first whole line of `noise` when it is text (a board printing readings), else None."""
    lines = bytes(noise).replace(b"\r", b"\n").split(b"\n")
    whole = [line for line in lines[1:-1] if line.strip()]  # the first and last may be cut
    if len(whole) < 2:
        return None
    sample = b"".join(whole)
    if any(not (32 <= byte < 127 or byte == 9) for byte in sample):
        return None
    return whole[0].decode("ascii")[:60]


class BNO055Uart:
    """A `Source`: samples from a BNO055 on a serial port (a path, or any pyserial URL)."""

    columns = COLUMNS

    def __init__(
        self,
        port: str,
        rate_hz: float = 100.0,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not 0 < rate_hz <= 200:
            raise SourceError(
                f"--rate {rate_hz:g}: the BNO055's UART carries 1 to 200 samples/s at 115200 "
                "baud (52 bytes each)"
            )
        self.port = port
        self.rate_hz = rate_hz
        self.resets = 0  # times the chip reset during the capture and was set up again
        self._clock = clock
        self._sleep = sleep
        self._heard = bytearray()  # what came instead of answers, in the current exchange
        self._serial = open_port(port, BAUD, ANSWER_TIMEOUT_S)
        try:
            self._ids, self._sw_rev = self._start()
        except BaseException:
            self.close()
            raise
        self._t0 = self._clock()
        self._next = self._t0

    def _start(self) -> tuple[bytes, int]:
        with contextlib.suppress(LinkError):  # a throw-away write, after a hard power-down [2]
            self._transact(p.write_command(p.PAGE_ID, b"\x00"), None, "select page 0", attempts=1)
        ids = self.read_registers(p.CHIP_ID, 4, "read the chip ids")
        if ids[0] != p.CHIP_IDS[0]:
            raise DeviceError(
                f"the device on {self.port} answers, but its chip id is 0x{ids[0]:02X}, not a "
                "BNO055's 0xA0: check that this is the right port"
            )
        revision = self.read_registers(p.SW_REV, 2, "read the firmware revision")
        self._set_up_amg()
        return ids, revision[0] | revision[1] << 8

    def _set_up_amg(self) -> None:
        """Normal power, mg and dps, AMG mode: what every sample assumes."""
        self.write_register(p.OPR_MODE, p.Mode.CONFIG, "enter CONFIG mode")
        self._sleep(MODE_SWITCH_S)
        self.write_register(p.PWR_MODE, 0x00, "select normal power")
        self.write_register(p.UNIT_SEL, p.UNIT_SEL_MG_DPS, "select mg and dps")
        self.write_register(p.OPR_MODE, p.Mode.AMG, "enter AMG mode")
        self._sleep(MODE_SWITCH_S)

    def _was_reset(self) -> bool:
        """After silence through every retry, or nine exact zeros, which no sensor reads: did
        the chip reset (a power glitch)? It comes back in CONFIG mode with zeroed data and its
        default units, so it is set up again; every row after is in the units the session
        states."""
        mode = self.read_registers(p.OPR_MODE, 1, "read the operating mode")[0] & 0x0F
        if mode == p.Mode.AMG:
            return False
        self._set_up_amg()
        self.resets += 1
        return True

    def device(self) -> dict[str, Any]:
        return {
            "driver": "bno055-uart",
            "port": self.port,
            "chip": "BNO055",
            "chip_ids": {
                name: f"0x{value:02X}"
                for name, value in zip(("chip", "accel", "mag", "gyro"), self._ids, strict=True)
            },
            "sw_rev": f"{self._sw_rev >> 8}.{self._sw_rev & 0xFF:02d}",
            "mode": "AMG",
            "counts_per_unit": dict(p.COUNTS_PER_UNIT),
        }

    def read(self, timeout_s: float) -> NDArray[np.float64]:
        """The samples due within `timeout_s`, paced at the rate; (n, 12) rows in COLUMNS order."""
        rows: list[list[float]] = []
        deadline = self._clock() + timeout_s
        while True:
            wait = self._next - self._clock()
            if self._next > deadline:
                # one look at the clock: a busy machine (the app drawing) moves it on between two
                self._sleep(max(0.0, deadline - self._clock()))
                break
            if wait > 0:
                self._sleep(wait)
            started = self._clock()
            try:
                data = self.read_registers(SAMPLE_START, SAMPLE_LENGTH, "read a sample")
            except LinkError as silent:
                # silent for all the retries: perhaps booting after a reset (650 ms)
                self._sleep(BOOT_S)
                try:
                    reset = self._was_reset()
                except LinkError:
                    raise silent from None
                if not reset:
                    raise
                self._next = self._clock()
                continue
            axes = p.unpack_data(data[: p.DATA_LENGTH])
            if not any(axes) and self._was_reset():
                self._next = self._clock()  # no row from a chip that was not measuring
                continue
            temp = int.from_bytes(
                data[p.TEMP - SAMPLE_START : p.CALIB_STAT - SAMPLE_START], signed=True
            )
            rows.append([started - self._t0, *axes, temp, data[p.CALIB_STAT - SAMPLE_START]])
            # a late read (a stall) moves the schedule: missed samples are not made up for, and
            # the next read is still a period on, so the chip has a fresh sample for it
            self._next = max(self._next, started) + 1 / self.rate_hz
        return np.asarray(rows, dtype=np.float64).reshape(-1, len(COLUMNS))

    def read_profile(self) -> bytes:
        """The chip's own calibration profile, registers 0x55..0x6A (readable in CONFIG only)."""
        with self._config_mode():
            return self.read_registers(p.PROFILE, p.PROFILE_LENGTH, "read the calibration profile")

    def write_profile(self, profile: bytes) -> None:
        """Write a 22-byte calibration profile in CONFIG mode, and check it reads back."""
        if len(profile) != p.PROFILE_LENGTH:
            raise ValueError(f"a profile is {p.PROFILE_LENGTH} bytes, not {len(profile)}")
        with self._config_mode():
            what = "write the calibration profile"
            self._transact(p.write_command(p.PROFILE, profile), None, what)
            back = self.read_registers(p.PROFILE, p.PROFILE_LENGTH, "read the profile back")
        if back != profile:
            raise DeviceError(
                f"the BNO055 on {self.port} kept {back.hex(' ')} of the profile "
                f"{profile.hex(' ')}: write it again"
            )

    @contextlib.contextmanager
    def _config_mode(self) -> Iterator[None]:
        """CONFIG mode for the duration, then AMG again with the sample clock restarted."""
        self.write_register(p.OPR_MODE, p.Mode.CONFIG, "enter CONFIG mode")
        self._sleep(MODE_SWITCH_S)
        try:
            yield
        finally:
            self.write_register(p.OPR_MODE, p.Mode.AMG, "enter AMG mode")
            self._sleep(MODE_SWITCH_S)
            self._next = self._clock()

    def read_registers(self, register: int, length: int, what: str) -> bytes:
        answer = self._transact(p.read_command(register, length), length, what)
        assert answer.data is not None  # _transact returns only good answers
        return answer.data

    def write_register(self, register: int, value: int, what: str) -> None:
        self._transact(p.write_command(register, bytes([value])), None, what)

    def _transact(
        self, command: bytes, length: int | None, what: str, attempts: int = ATTEMPTS
    ) -> p.Answer:
        """Send `command` and return its good answer, retrying as the chip needs [1, 2]."""
        problem = "no answer"
        self._heard = bytearray()
        for attempt in range(attempts):
            if attempt:
                self._sleep(RETRY_PAUSE_S)
            with port_kept(self.port):
                self._serial.reset_input_buffer()
                self._serial.write(command)
                answer = self._await_answer(length)
            if answer is None:
                problem = "no answer within 100 ms"
                text = text_line(self._heard)
                if text is not None:  # a sketch that prints values, on the default driver
                    raise LinkError(
                        f"{self.port} sends text lines ({text!r}), not the BNO055's UART "
                        "answers: for a board that prints its readings, capture with "
                        "--driver lines"
                    )
            elif (answer.data is not None) if length is not None else answer.ok:
                return answer
            elif answer.status is not None:
                problem = f"status 0x{answer.status:02X}, {p.status_name(answer.status)}"
            else:
                problem = "data where an acknowledgement was due"
        raise LinkError(
            f"the BNO055 on {self.port} failed to {what} after {attempts} tries ({problem}): "
            "check the wiring (TX to RX, PS1 high for UART) and the power"
        )

    def _await_answer(self, length: int | None) -> p.Answer | None:
        buffer = bytearray()
        deadline = self._clock() + ANSWER_TIMEOUT_S
        while self._clock() < deadline:
            chunk = self._serial.read(max(1, self._serial.in_waiting))
            buffer += chunk
            answer, used = p.parse_answer(buffer, length)
            if answer is not None:
                return answer
            if len(self._heard) < HEARD_KEPT:
                self._heard += buffer[:used]
            del buffer[:used]
        return None

    def close(self) -> None:
        close_port(self._serial)
