"""A board running MotionCal's calibration sketch: the emulated sketch, byte by byte, and the
board's driver through pyserial against it on a pty."""

import os
import tty

import numpy as np
import pytest

from tumblecal.algorithms.motioncal import BoardCalibration, echoed_calibration
from tumblecal.drivers.motioncal_board import MotionCalBoard
from tumblecal.drivers.motioncal_sketch import PJRC, CalibrationSketch, PtyCalibrationSketch
from tumblecal.drivers.source import DeviceError, PortError

LYING_FLAT = np.tile([0.0, 0.0, 1.0, 0.5, -0.5, 0.0, 20.0, -5.0, -40.0], (50, 1))
SENT = BoardCalibration(
    np.array([0.12, -0.05, 0.2]),
    np.array([0.01, -0.002, 0.003]),
    np.array([15.5, -22.25, 8.0]),
    47.5,
    np.array([[1.05, 0.02, -0.01], [0.02, 0.97, 0.004], [-0.01, 0.004, 1.01]]),
)


def played(sketch: CalibrationSketch, data: bytes, seconds: float) -> list[str]:
    """The lines the sketch prints over `seconds` of loops, given `data` at the start."""
    printed = sketch.exchange(data, 0.0)
    for step in range(1, round(seconds * 100) + 1):
        printed += sketch.exchange(b"", step / 100)
    return printed.decode().splitlines()


def test_each_loop_prints_the_reading_in_motioncals_counts_and_in_units() -> None:
    lines = played(CalibrationSketch(LYING_FLAT), b"", 0.0)
    # 1 g is 9.80665 m/s^2, printed as the sketch does: * 8192 / 9.8, truncated
    assert lines == [
        "Raw:0,0,8197,8,-8,0,200,-50,-400",
        "Uni:0.00,0.00,9.81,0.0087,-0.0087,0.0000,20.00,-5.00,-40.00",
    ]


def test_a_packet_lands_one_byte_a_loop_and_is_printed_back() -> None:
    sketch = CalibrationSketch(LYING_FLAT)
    lines = played(sketch, b"\x00\x75noise" + SENT.packet(), 2.0)
    assert sketch.stored.echoes(SENT)
    assert sketch.saved is sketch.stored
    landed = lines.index("Wrote calibration")
    # the 7 bytes of noise and the 68 of the packet are read a loop each
    assert sum(line.startswith("Raw:") for line in lines[:landed]) == 7 + 68
    cal1 = next(line for line in lines[landed:] if line.startswith("Cal1:"))
    cal2 = next(line for line in lines[landed:] if line.startswith("Cal2:"))
    echoed = echoed_calibration(cal1, cal2)
    assert echoed is not None
    assert SENT.echoes(echoed)


def test_a_damaged_packet_is_dropped_and_one_after_it_still_lands() -> None:
    damaged = bytearray(SENT.packet())
    damaged[30] ^= 0xFF
    sketch = CalibrationSketch(LYING_FLAT)
    played(sketch, bytes(damaged), 1.0)
    assert sketch.stored.echoes(BoardCalibration.blank())
    # a packet inside the damaged one's bytes: found by its signature, as the sketch does
    sketch = CalibrationSketch(LYING_FLAT)
    played(sketch, bytes(damaged[:20]) + SENT.packet(), 1.5)
    assert sketch.stored.echoes(SENT)


def test_a_board_that_cannot_save_says_so_and_holds_it_until_reset() -> None:
    sketch = CalibrationSketch(LYING_FLAT, saves=False)
    lines = played(sketch, SENT.packet(), 1.0)
    assert "**WARNING** Couldn't save calibration" in lines
    assert sketch.stored.echoes(SENT)
    sketch.reset()
    assert sketch.stored.echoes(BoardCalibration.blank())


@pytest.fixture
def board():
    with PtyCalibrationSketch(CalibrationSketch(LYING_FLAT)) as served:
        yield served


def test_the_driver_reads_what_the_board_holds_and_sends_it_a_calibration(board) -> None:
    link = MotionCalBoard(board.path)
    try:
        assert link.held(5.0).echoes(BoardCalibration.blank())
        landed = link.send(SENT, 5.0)
    finally:
        link.close()
    assert landed.saved is True
    assert landed.held.echoes(SENT)
    assert board.sketch.saved is not None
    assert board.sketch.saved.echoes(SENT)


def test_pjrcs_sketch_prints_no_units_line_and_does_not_say_it_saved() -> None:
    sketch = CalibrationSketch(LYING_FLAT, kind=PJRC)
    lines = played(sketch, b"", 2.0)
    assert all(line.startswith(("Raw:", "Cal1:", "Cal2:")) for line in lines)
    raws = [n for n, line in enumerate(lines) if line.startswith("Raw:")]
    cal1 = next(n for n, line in enumerate(lines) if line.startswith("Cal1:"))
    cal2 = next(n for n, line in enumerate(lines) if line.startswith("Cal2:"))
    assert (raws.index(cal1 - 1), raws.index(cal2 - 1)) == (99, 199)  # after loops 100 and 200
    with PtyCalibrationSketch(CalibrationSketch(LYING_FLAT, kind=PJRC)) as board:
        link = MotionCalBoard(board.path)
        try:
            landed = link.send(SENT, 5.0)
        finally:
            link.close()
    assert landed.saved is None  # it printed the calibration back, and said nothing else
    assert landed.held.echoes(SENT)


def test_a_port_that_prints_no_calibration_is_said_to_run_no_sketch() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        link = MotionCalBoard(os.ttyname(slave))  # opening the port drops what came before
        os.write(master, b"Raw:1,2,3,4,5,6,7,8,9\r\nhello\r\n")
        with pytest.raises(DeviceError, match=r"printed 2 lines, none of them Cal1: and Cal2:"):
            link.held(0.5)
        link.close()
        silent = MotionCalBoard(os.ttyname(slave))
        with pytest.raises(DeviceError, match=r"printed nothing \(check --baud\)"):
            silent.held(0.3)
        silent.close()
    finally:
        os.close(master)
        os.close(slave)


def test_a_board_that_does_not_take_the_packet_is_an_error() -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        cal1, cal2 = BoardCalibration.blank().echo_lines()
        link = MotionCalBoard(os.ttyname(slave))
        os.write(master, f"{cal1}\r\n{cal2}\r\n".encode())  # and never another
        with pytest.raises(DeviceError, match=r"did not print the calibration back in 0\.5 s"):
            link.send(SENT, 0.5)
        link.close()
    finally:
        os.close(master)
        os.close(slave)


def test_an_unplugged_board_is_one_port_error(board) -> None:
    link = MotionCalBoard(board.path)
    link.held(5.0)
    board.unplug()
    with pytest.raises(PortError, match="went away"):
        link.send(SENT, 1.0)
    link.close()


def test_a_pipe_is_refused_for_the_way_back() -> None:
    with pytest.raises(PortError, match="is a pipe"):
        MotionCalBoard("-")
