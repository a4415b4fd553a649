"""The UART driver against the emulated chip on a pseudo-terminal, through real pyserial."""

import os
import threading
import time
import tty

import numpy as np
import pytest

from tumblecal.drivers.bno055_emulator import BNO055Chip, PtyBNO055
from tumblecal.drivers.bno055_uart import COLUMNS, BNO055Uart
from tumblecal.drivers.source import DeviceError, LinkError, PortError

COUNTS = (np.arange(50 * 9).reshape(50, 9) * 13) % 4001 - 2000  # fifty distinct samples


@pytest.fixture
def emulator():
    with PtyBNO055(BNO055Chip(COUNTS, rate_hz=100.0, calib_stat=0x3F)) as served:
        yield served


def sample_indices(rows: np.ndarray) -> list[int]:
    """Which emulated sample each row is; fails on a row the chip never measured."""
    indices = []
    for row in rows[:, 1:10]:
        match = np.flatnonzero(np.all(row == COUNTS, axis=1))
        assert len(match) == 1, row
        indices.append(int(match[0]))
    return indices


def test_opens_the_chip_and_reads_paced_samples(emulator) -> None:
    source = BNO055Uart(emulator.path, rate_hz=50.0)
    device = source.device()
    assert device["chip_ids"] == {"chip": "0xA0", "accel": "0xFB", "mag": "0x32", "gyro": "0x0F"}
    assert device["sw_rev"] == "3.17"
    assert emulator.chip.mode == 0x07  # AMG
    assert emulator.chip.page0[0x3B] == 0x01  # mg and dps
    rows = np.vstack([source.read(0.2) for _ in range(3)])
    source.close()
    assert rows.shape[1] == len(COLUMNS)
    assert 3 <= len(rows) <= 32  # 0.6 s at 50 Hz: paced, never faster (a busy machine: slower)
    assert np.all(np.diff(rows[:, 0]) > 0)
    steps = np.diff(sample_indices(rows)) % len(COUNTS)
    # rows 20 ms apart on a 100 Hz chip: in order, and fresh samples (a stall may repeat one)
    assert np.all(steps < len(COUNTS) // 2)
    assert np.mean(steps >= 1) > 0.5
    assert np.all(rows[:, COLUMNS.index("calib_stat")] == 0x3F)
    assert np.all(rows[:, COLUMNS.index("temp")] == 24)


def test_a_late_read_is_still_a_period_before_the_next(emulator) -> None:
    """A sleep that overshoots (a loaded machine) makes one read late. The one after it waits a
    whole period, not only until the late read's slot ends, so a 100 Hz chip has a fresh sample
    for it: a hurried read would record the late one's sample twice."""
    now = [0.0]
    sleeps = [0]

    def sleep(seconds: float) -> None:
        sleeps[0] += 1
        time.sleep(max(seconds, 0.0))  # the chip's own mode switches take real time
        overshoot = 0.008 if sleeps[0] % 7 == 0 else 0.0  # most of a 10 ms period
        now[0] += max(seconds, 0.0) + overshoot

    source = BNO055Uart(emulator.path, rate_hz=100.0, clock=lambda: now[0], sleep=sleep)
    rows = source.read(0.5)
    source.close()
    assert len(rows) >= 30
    spacing = np.diff(rows[:, 0])
    assert np.any(spacing > 0.017)  # the late reads happened
    assert np.all(spacing >= 0.01 - 1e-9)


def test_a_machine_busy_between_the_drivers_steps_never_makes_it_sleep_backwards(
    emulator,
) -> None:
    """Time moves on between any two looks at the clock (the app drawing in another thread):
    a read that ends past its deadline ends, where it asked to sleep a negative time, which
    time.sleep refuses, and the app's capture stopped at 4 s without a word."""
    now = [0.0]
    busy = np.random.default_rng(0)

    def clock() -> float:
        now[0] += busy.uniform(0.0, 0.004)
        return now[0]

    def sleep(seconds: float) -> None:
        if seconds < 0:
            raise ValueError("sleep length must be non-negative")  # as time.sleep has it
        time.sleep(seconds)
        now[0] += seconds

    source = BNO055Uart(emulator.path, rate_hz=100.0, clock=clock, sleep=sleep)
    blocks = [source.read(0.015) for _ in range(300)]
    source.close()
    sample_indices(np.vstack(blocks))
    assert sum(map(len, blocks)) >= 300


def test_line_noise_and_a_busy_chip_are_ridden_out(emulator) -> None:
    source = BNO055Uart(emulator.path)
    emulator.noise_before_next_answer(b"\x13\xbb\x05\xee\xfe\x00")
    first = source.read(0.1)
    emulator.busy(0.15)  # answers EE 07 for 150 ms: retried every 40 ms
    second = source.read(0.3)
    source.close()
    sample_indices(first)
    sample_indices(second)
    assert len(first) >= 1
    assert len(second) >= 1  # the samples after the busy spell still come


def test_a_chip_that_resets_mid_capture_is_set_up_again(emulator) -> None:
    source = BNO055Uart(emulator.path)
    before = source.read(0.1)
    emulator.power_glitch()  # silent while it boots, then CONFIG mode, zeroed data, m/s^2
    after = np.vstack([source.read(0.2) for _ in range(8)])
    source.close()
    assert source.resets == 1
    assert emulator.chip.mode == 0x07  # AMG again
    assert emulator.chip.page0[0x3B] == 0x01  # mg and dps again
    sample_indices(before)
    sample_indices(after)  # no zero rows, none in the wrong units: every row a real sample
    assert len(after) > 10


def test_an_unplugged_cable_is_a_port_error(emulator) -> None:
    source = BNO055Uart(emulator.path)
    assert len(source.read(0.05))
    emulator.unplug()
    with pytest.raises(PortError, match=r"went away.*reconnect"):
        source.read(0.1)
    source.close()
    source.close()  # twice is fine


def test_a_port_another_reader_holds_is_refused_and_said(emulator) -> None:
    first = BNO055Uart(emulator.path)
    try:  # a second reader would take half of each answer: it is refused before it reads
        with pytest.raises(PortError, match=f"^{emulator.path} is in use by another program"):
            BNO055Uart(emulator.path)
        assert len(first.read(0.2)) > 0  # the first goes on undisturbed
    finally:
        first.close()
    BNO055Uart(emulator.path).close()  # free again once the first lets go


def test_another_chip_is_refused(emulator) -> None:
    emulator.chip.page0[0] = 0x42
    with pytest.raises(DeviceError, match="0x42, not a BNO055's 0xA0"):
        BNO055Uart(emulator.path)


def test_a_silent_port_and_a_missing_one() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        with pytest.raises(LinkError, match=r"after 5 tries \(no answer within 100 ms\).*wiring"):
            BNO055Uart(os.ttyname(slave))
    finally:
        os.close(master)
        os.close(slave)
    with pytest.raises(PortError, match="cannot open /dev/tumblecal-absent"):
        BNO055Uart("/dev/tumblecal-absent")


def test_a_board_printing_text_lines_is_told_to_use_the_lines_driver() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    printing = threading.Event()
    printing.set()

    def sketch() -> None:  # a board that prints its readings, 100 lines a second
        while printing.is_set():
            os.write(master, b"12,-5,1003,210,-33,400,1,0,-2\r\n")
            time.sleep(0.01)

    thread = threading.Thread(target=sketch, daemon=True)
    thread.start()
    name = os.ttyname(slave)
    try:
        with pytest.raises(LinkError) as refused:
            BNO055Uart(name)
    finally:
        printing.clear()
        thread.join()
        os.close(master)
        os.close(slave)
    assert str(refused.value) == (
        f"{name} sends text lines ('12,-5,1003,210,-33,400,1,0,-2'), not the BNO055's UART "
        "answers: for a board that prints its readings, capture with --driver lines"
    )


def test_the_calibration_profile_is_written_in_config_mode_and_read_back(emulator) -> None:
    source = BNO055Uart(emulator.path)
    assert source.read_profile() == bytes(22)
    profile = bytes(range(1, 23))
    source.write_profile(profile)
    assert bytes(emulator.chip.page0[0x55:0x6B]) == profile
    assert source.read_profile() == profile
    assert emulator.chip.mode == 0x07  # back in AMG, sampling again
    assert len(source.read(0.1)) >= 1
    with pytest.raises(ValueError, match="22 bytes"):
        source.write_profile(b"\x00")
    source.close()
