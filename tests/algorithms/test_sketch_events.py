"""The Adafruit library's example output, a line per sensor, read as a table of a row a loop."""

import math

import numpy as np
import pytest

from tests.sources import adafruit_loop, circuitpython_loop
from tumblecal.algorithms.sketch_events import (
    ARDUINO,
    CIRCUITPYTHON,
    Loops,
    calib_stat_said,
    event_sensors,
    loop_row,
    marked,
    parse_event,
    parse_extra,
)
from tumblecal.algorithms.skipped import NOT_A_ROW
from tumblecal.algorithms.tables import TableError, parse_table

NINE = ("ax", "ay", "az", "mx", "my", "mz", "gx", "gy", "gz")


def test_event_lines_are_read_with_their_label_and_values() -> None:
    event = parse_event("Accl:\tx= 0.12 |\ty= -0.30 |\tz= 9.79")
    assert event is not None
    assert (event.sensor, event.values) == ("accel", (0.12, -0.3, 9.79))
    assert parse_event("Mag:\tx= nan |\ty= 1.00 |\tz= ovf").values == (None, 1.0, None)
    assert parse_event("Orient:\tx= 359.94 |\ty= -1.94 |\tz= 0.12").sensor is None
    assert parse_event("Calibration: Sys=0 Gyro=3 Accel=0 Mag=1") is None


def test_a_log_of_the_sketch_reads_as_a_row_a_whole_loop() -> None:
    joined_mid_loop = adafruit_loop((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0))
    joined_mid_loop = joined_mid_loop[joined_mid_loop.index("Accl:") :]  # no Gyro:, no Mag:
    text = (
        "Orientation Sensor Test\r\n\r\n"
        + joined_mid_loop
        + adafruit_loop((0.12, -0.3, 9.79), (20.44, -4.56, -45.31), (0.01, 0.0, -0.02))
        + adafruit_loop((0.1, 0.2, 0.3), ("nan", 1.0, 2.0), (0.0, 0.0, 0.0))
        + "\x00\xff#!\r\n"
        + adafruit_loop(
            (-9.81, 0.0, 0.05), (-30.0, 12.5, 7.25), (0.0, 0.5, 0.25), False, 28, (3, 3, 2, 1)
        )
    )
    table = parse_table(text, "ada.log")
    assert table.columns == (*NINE, "temp", "calib_stat")  # the chip's own, as the UART's
    np.testing.assert_array_equal(
        table.data,
        [
            [0.12, -0.3, 9.79, 20.44, -4.56, -45.31, 0.01, 0.0, -0.02, 27, 0b00110001],
            # ended by the lines' end; CALIB_STAT's sys, gyro, accel and mag, 2 bits each
            [-9.81, 0.0, 0.05, -30.0, 12.5, 7.25, 0.0, 0.5, 0.25, 28, 0b11111001],
        ],
    )
    assert table.counts_per_unit == {"accel": 9.80665, "mag": 1.0, "gyro": math.pi / 180}
    skipped = dict(table.skipped)
    assert skipped[1] == "header or preamble"
    assert skipped[3] == "a loop without its Mag: or Gyro: line"  # its Accl: line
    loop = 3 + joined_mid_loop.count("\n")  # where the first whole loop starts
    assert skipped[loop] == f"the sketch's other output ({ARDUINO.others})"  # its Orient: line
    assert skipped[loop + 12] == "a loop whose Mag: line reads no number"  # its Gyro: line
    assert skipped[loop + 22] == NOT_A_ROW  # the line noise
    # every line but a sensor's reading, the chip's own, a blank and `--` is said
    silent = [
        number
        for number, line in enumerate(text.splitlines(), start=1)
        if number not in skipped
        and line.strip() not in ("", "--")
        and getattr(parse_event(line), "sensor", None) is None
        and parse_extra(line, ARDUINO) is None
    ]
    assert silent == []


def test_a_sketch_that_prints_one_sensor_and_no_end_line_gives_a_row_a_line() -> None:
    text = "".join(f"Mag:\tx= {i}.00 |\ty= 1.00 |\tz= 2.00\n" for i in range(5))
    table = parse_table(text)
    assert table.columns == ("mx", "my", "mz")
    np.testing.assert_array_equal(table.data[:, 0], [0, 1, 2, 3, 4])
    assert table.counts_per_unit == {"mag": 1.0}
    assert event_sensors(text.splitlines(), ARDUINO) == ("mag",)  # two loops ended: named


def test_a_sketch_whose_readings_all_fail_is_refused() -> None:
    text = adafruit_loop(("nan",) * 3, ("nan",) * 3, ("ovf",) * 3) * 3
    with pytest.raises(TableError, match="no loop of the sketch's lines holds a number"):
        parse_table(text, "ada.log")


def test_a_stream_joined_mid_loop_pairs_the_readings_of_one_loop() -> None:
    """Its `--` ends the part loop the stream was joined in: the next loop's Gyro: and Mag: are
    never put with the Accl: before them."""
    part = adafruit_loop((1.0,) * 3, (2.0,) * 3, (3.0,) * 3)
    lines = part[part.index("Accl:") :] + adafruit_loop((4.0,) * 3, (5.0,) * 3, (6.0,) * 3)
    lines = lines.splitlines()
    assert event_sensors(lines, ARDUINO) == ("accel", "mag", "gyro", "temp", "calib_stat")
    loops = Loops(ARDUINO, marked(lines, ARDUINO))
    ended = [loop for number, text in enumerate(lines, 1) for loop in loops.feed(text, number)]
    chip = {"temp": (27.0,), "calib_stat": (49.0,)}
    assert [(loop.line, dict(loop.readings)) for loop in ended] == [
        (1, {"accel": (1.0,) * 3, **chip}),
        (9, {"gyro": (6.0,) * 3, "mag": (5.0,) * 3, "accel": (4.0,) * 3, **chip}),
    ]
    assert event_sensors(lines[:7], ARDUINO) is None  # one loop has ended: not named yet
    assert event_sensors(lines[:7], ARDUINO, final=True) == ("accel", "temp", "calib_stat")


def test_a_lost_end_line_breaks_the_loop_it_joined() -> None:
    loops = Loops(ARDUINO, marked=True)
    text = adafruit_loop((1.0,) * 3, (2.0,) * 3, (3.0,) * 3).replace("--\r\n", "") * 2 + "--\n"
    (loop,) = [loop for line in text.splitlines() for loop in loops.feed(line)]
    assert loop.broken == "a loop with two Gyro: lines (its `--` lost)"
    assert loop_row(loop, ("accel", "mag", "gyro")) is None


def test_the_circuitpython_librarys_readings_read_a_row_a_loop_to_its_blank_line() -> None:
    """adafruit_bno055's simpletest, as a Raspberry Pi prints it: a failed reading is None."""
    text = (
        circuitpython_loop((0.12, -0.3, 9.79), (20.44, -4.56, -45.31), (0.001, 0.0, -0.002))
        + circuitpython_loop((0.1, 0.2, 0.3), (None, None, None), (0.0, 0.0, 0.0))
        + circuitpython_loop((-9.81, 0.0, 0.05), (-30.0, 12.5, 7.25), (0.0, 0.5, 0.25), 29)
    )
    table = parse_table(text, "simpletest.log")
    assert table.columns == (*NINE, "temp")
    assert table.events is CIRCUITPYTHON
    np.testing.assert_array_equal(
        table.data,
        [
            [0.12, -0.3, 9.79, 20.44, -4.56, -45.31, 0.001, 0.0, -0.002, 27],
            [-9.81, 0.0, 0.05, -30.0, 12.5, 7.25, 0.0, 0.5, 0.25, 29],
        ],
    )
    assert table.counts_per_unit == {"accel": 9.80665, "mag": 1.0, "gyro": math.pi / 180}
    other = f"the sketch's other output ({CIRCUITPYTHON.others})"
    assert dict(table.skipped) == {
        11: "a loop whose Magnetometer line reads no number",  # its Accelerometer line
        **{n: other for n in (5, 6, 7, 8, 14, 15, 16, 17, 23, 24, 25, 26)},
    }


def test_the_chips_calibration_status_reads_back_as_the_sketch_printed_it() -> None:
    """CALIB_STAT's 2-bit fields, sys from bit 6 down to mag at bit 0 (the datasheet's 4.3.54)."""
    assert calib_stat_said(0b11111001) == "S3 G3 A2 M1"  # Sys=3 Gyro=3 Accel=2 Mag=1
    assert calib_stat_said(0b00110001) == "S0 G3 A0 M1"
    table = parse_table(adafruit_loop((0.0,) * 3, (1.0,) * 3, (2.0,) * 3, status=(1, 0, 3, 2)))
    assert calib_stat_said(table.data[0, table.columns.index("calib_stat")]) == "S1 G0 A3 M2"
