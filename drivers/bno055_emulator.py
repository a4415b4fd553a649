"""A BNO055 that speaks its UART protocol from a pseudo-terminal, for tests and demos without one.

`BNO055Chip` is the register map and the command handling, byte by byte, clocked from outside so
tests can be exact. `PtyBNO055` serves a chip on a pseudo-terminal that a real pyserial opens like
any port; it can add line noise before an answer, play a busy chip and pull the cable.

What the chip does that a driver must survive, as the datasheet has it: a byte that cannot start
a command is answered `EE 06`; a gap of over 30 ms inside a command resets the receiver with
`EE 0A`; a busy chip (switching modes, or told to be busy) answers `EE 07`; a reset answers
nothing and the chip is back after ~650 ms; in CONFIG mode the data registers read zero.
"""

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from tumblecal.drivers import bno055_protocol as p
from tumblecal.drivers.pty_device import PtyDevice

BYTE_GAP_S = 0.030
RESET_S = 0.65
SW_REV = (0x11, 0x03)  # 3.17, LSB first
WRITABLE = {p.PAGE_ID, p.UNIT_SEL, p.OPR_MODE, p.PWR_MODE, p.SYS_TRIGGER, 0x41, 0x42}
PROFILE = range(p.PROFILE, p.PROFILE + p.PROFILE_LENGTH)
MG_TO_CENTI_MS2 = 0.980665  # 1 mg in units of 0.01 m/s^2
DPS_COUNT_TO_RPS_COUNT = 900 / 16 * np.pi / 180


class BNO055Chip:
    """The chip behind the UART: registers, modes and the command parser.

    `counts` (n, 9) are the samples it measures, in its default units (accel 1 mg, mag 1/16 uT,
    gyro 1/16 dps per count), played in a loop at `rate_hz` while it is out of CONFIG; with
    `resting_rows`, played once, then their last `resting_rows` loop: turns, after which the
    sensor rests where they left it (looped, the turns would add up past their angle). A host
    that sets it up again (CONFIG, then a mode) finds the sensor where it left it, as a resumed
    capture expects: the sides or orientations it had not reached yet, not the start again;
    the turns start again, as a user turns again.
    """

    def __init__(
        self,
        counts: NDArray[np.float64],
        rate_hz: float = 100.0,
        calib_stat: int = 0xFF,
        temp_c: int = 24,
        resting_rows: int | None = None,
    ) -> None:
        self.counts = np.asarray(counts, dtype=np.float64)
        if self.counts.ndim != 2 or self.counts.shape[1] != 9 or not len(self.counts):
            raise ValueError("the emulator plays samples of shape (n, 9): accel, mag, gyro")
        self.rate_hz = rate_hz
        self.resting_rows = None if resting_rows is None else min(resting_rows, len(self.counts))
        self.calib_stat = calib_stat
        self.temp_c = temp_c
        self.busy_until = 0.0
        self._pending = bytearray()
        self._last_byte = 0.0
        self.played_s = 0.0  # of samples out of CONFIG, before the mode set at `started`
        self.page0 = bytearray(0x80)  # CONFIG, until `_reset` fills it in
        self._reset(0.0)

    def _reset(self, now: float) -> None:
        self._pause(now)  # the chip restarts; the sensor's motion does not
        self.page0 = bytearray(0x80)
        self.page0[0:4] = p.CHIP_IDS
        self.page0[p.SW_REV : p.SW_REV + 2] = bytes(SW_REV)
        self.page0[p.UNIT_SEL] = 0x80
        self.page0[0x41], self.page0[0x42] = 0x24, 0x00
        self.page1 = bytearray(0x80)
        self.page1[0x08], self.page1[0x09], self.page1[0x0A] = 0x0D, 0x6B, 0x38
        self.started = now
        self.asleep_until = 0.0

    @property
    def mode(self) -> int:
        return self.page0[p.OPR_MODE] & 0x0F

    def _pause(self, now: float) -> None:
        """Stop the samples where they are, to go on from there out of CONFIG (turns: at
        their start)."""
        if self.resting_rows is not None:
            self.played_s = 0.0
        elif self.mode != p.Mode.CONFIG:
            self.played_s += now - self.started

    def feed(self, data: bytes, now: float) -> bytes:
        """Bytes from the host at time `now`; returns the chip's answers."""
        answers = bytearray()
        for byte in data:
            if now < self.asleep_until:
                continue  # resetting: deaf
            if self._pending and now - self._last_byte > BYTE_GAP_S:
                self._pending.clear()
                answers += bytes([p.STATUS_ANSWER, p.Status.RECEIVE_CHARACTER_TIMEOUT])
            self._last_byte = now
            if not self._pending and byte != p.START:
                answers += bytes([p.STATUS_ANSWER, p.Status.WRONG_START_BYTE])
                continue
            self._pending.append(byte)
            answers += self._complete(now)
        return bytes(answers)

    def _complete(self, now: float) -> bytes:
        command = self._pending
        if len(command) < 4:
            return b""
        kind, register, length = command[1], command[2], command[3]
        if kind == p.WRITE and len(command) < 4 + length:
            return b""
        self._pending = bytearray()
        if now < self.busy_until:
            return bytes([p.STATUS_ANSWER, p.Status.BUS_OVER_RUN])
        if kind not in (p.READ, p.WRITE):
            return bytes([p.STATUS_ANSWER, p.Status.WRONG_START_BYTE])
        if length == 0:
            return bytes([p.STATUS_ANSWER, p.Status.MIN_LENGTH])
        if length > p.MAX_LENGTH:
            return bytes([p.STATUS_ANSWER, p.Status.MAX_LENGTH])
        if register + length > 0x80:
            return bytes([p.STATUS_ANSWER, p.Status.REGMAP_INVALID_ADDRESS])
        if kind == p.READ:
            return bytes([p.READ_ANSWER, length]) + self._read(register, length, now)
        return self._write(register, bytes(command[4:]), now)

    def _page(self) -> bytearray:
        return self.page1 if self.page0[p.PAGE_ID] == 1 else self.page0

    def _read(self, register: int, length: int, now: float) -> bytes:
        page = self._page()
        if page is self.page0:
            self._refresh(now)
        return bytes(page[register : register + length])

    def _refresh(self, now: float) -> None:
        """The data registers: zero in CONFIG, else the sample due at `now`."""
        page = self.page0
        if self.mode == p.Mode.CONFIG:
            page[p.ACC_DATA : p.ACC_DATA + p.DATA_LENGTH] = bytes(p.DATA_LENGTH)
            page[p.TEMP] = 0
            return
        row = self.counts[self._row_due(now)].copy()
        if not page[p.UNIT_SEL] & 0x01:  # m/s^2
            row[0:3] *= MG_TO_CENTI_MS2
        if page[p.UNIT_SEL] & 0x02:  # rad/s
            row[6:9] *= DPS_COUNT_TO_RPS_COUNT
        page[p.ACC_DATA : p.ACC_DATA + p.DATA_LENGTH] = p.pack_data([round(v) for v in row])
        page[p.TEMP] = self.temp_c & 0xFF
        page[p.CALIB_STAT] = self.calib_stat
        page[p.SYS_STATUS] = 6 if self.mode <= p.Mode.AMG else 5

    def _row_due(self, now: float) -> int:
        due, n = int((self.played_s + now - self.started) * self.rate_hz), len(self.counts)
        if self.resting_rows is None or due < n:
            return due % n
        return n - self.resting_rows + (due - n) % self.resting_rows

    def _write(self, register: int, data: bytes, now: float) -> bytes:
        page = self._page()
        span = range(register, register + len(data))
        if page is self.page0:
            allowed = all(
                r in WRITABLE or (r in PROFILE and self.mode == p.Mode.CONFIG) for r in span
            )
        else:
            allowed = register == p.PAGE_ID or all(0x08 <= r <= 0x0A for r in span)
        if not allowed:
            return bytes([p.STATUS_ANSWER, p.Status.REGMAP_WRITE_DISABLED])
        if page is self.page0 and p.SYS_TRIGGER in span and data[p.SYS_TRIGGER - register] & 0x20:
            self._reset(now)
            self.asleep_until = now + RESET_S
            return b""  # a reset answers nothing
        was_config = self.mode == p.Mode.CONFIG
        switches = page is self.page0 and p.OPR_MODE in span
        if switches:
            self._pause(now)
            self.started = now
        page[register : register + len(data)] = data
        if switches:
            # the datasheet's switching times: 7 ms out of CONFIG, 19 ms into it, busy meanwhile
            self.busy_until = now + (0.007 if was_config else 0.019)
        return bytes([p.STATUS_ANSWER, p.Status.WRITE_SUCCESS])


class PtyBNO055(PtyDevice):
    """A chip served on a pseudo-terminal: open `path` with pyserial as if it were the sensor."""

    def __init__(self, chip: BNO055Chip, clock: Callable[[], float] = time.monotonic) -> None:
        self.chip = chip
        self._noise = b""
        super().__init__("bno055-emulator", clock)

    def exchange(self, received: bytes, now: float) -> bytes:
        answer = self.chip.feed(received, now) if received else b""
        if not answer:
            return b""
        noise, self._noise = self._noise, b""
        return noise + answer

    def noise_before_next_answer(self, noise: bytes) -> None:
        """Line noise that arrives after the host's flush, just ahead of the chip's answer."""
        with self.lock:
            self._noise = bytes(noise)

    def busy(self, seconds: float) -> None:
        """Answer every command with `EE 07` for `seconds`, as the chip does while its MCU works."""
        with self.lock:
            self.chip.busy_until = self.clock() + seconds

    def power_glitch(self) -> None:
        """A brown-out: the chip resets, is silent while it boots, and comes back in CONFIG."""
        with self.lock:
            now = self.clock()
            self.chip._reset(now)
            self.chip.asleep_until = now + RESET_S
