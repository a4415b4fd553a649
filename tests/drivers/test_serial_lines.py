"""Text lines from a serial port: a pty carries what a sketch would print, through pyserial."""

import contextlib
import itertools
import os
import threading
import time
import tty

import numpy as np
import pytest

from tests.sources import adafruit_loop
from tumblecal.drivers import pipe_stream, serial_lines
from tumblecal.drivers.capture import source_notes
from tumblecal.drivers.pipe_stream import KeptFifo
from tumblecal.drivers.serial_lines import MISFIT_LINES, SerialLines
from tumblecal.drivers.source import NINE_AXES, OpeningStopped, PortError, SourceError


@pytest.fixture
def line():
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    yield master, os.ttyname(slave)
    for descriptor in (master, slave):
        with contextlib.suppress(OSError):  # the test may have closed it
            os.close(descriptor)


def test_rows_headers_and_motioncal_lines(line) -> None:
    master, path = line
    source = SerialLines(path, NINE_AXES)
    os.write(master, b"BNO055 bridge v2 booting...\r\n1,2,3,4,5,6,7,8,9\r\n")
    os.write(master, b"Raw:10,20,30,70,80,90,40,50,60\n")  # MotionCal: accel, gyro, mag
    os.write(master, b"Uni:0.01,0.02,0.03,0.07,0.08,0.09,4.0,5.0,6.0\n")  # the same, in units
    os.write(master, b"t_ms gx gy gz ax ay az mx my mz temp\n1500 7 8 9 1 2 3 4 5 6 25\n")
    os.write(master, b"1,2,\xff\xfe garbage\n2000 17 18")  # a broken line, and half of one
    rows = source.read(0.3)
    os.write(master, b" 19 11 12 13 14 15 16 24\n")
    rows = np.vstack([rows, source.read(0.2)])
    source.close()
    assert source.columns == ("t_s", "ax", "ay", "az", "mx", "my", "mz", "gx", "gy", "gz")
    np.testing.assert_array_equal(
        rows[:, 1:],
        [
            [1, 2, 3, 4, 5, 6, 7, 8, 9],
            [10, 20, 30, 40, 50, 60, 70, 80, 90],
            [1, 2, 3, 4, 5, 6, 7, 8, 9],
            [11, 12, 13, 14, 15, 16, 17, 18, 19],
        ],
    )
    np.testing.assert_array_equal(rows[2:, 0], [1.5, 2.0])  # the lines' own t_ms
    assert source.skipped == 2  # the banner and the broken line: the Uni: line is no fault
    assert "garbage" in source.last_skip


def test_a_sketch_whose_time_goes_back_has_its_rows_go_on_in_time(line) -> None:
    """A board that resets mid-capture starts its millis() again: a rest's times must not run
    backwards into its integral, and the rows keep their own spacing."""
    master, path = line
    source = SerialLines(path, ("t_ms", "gx", "gy", "gz"))
    os.write(master, b"1000,1,2,3\n1010,1,2,3\n1020,1,2,3\n")
    os.write(master, b"BNO055 sketch v1\nt_ms,gx,gy,gz\n5,4,5,6\n15,4,5,6\n")  # reset
    rows = source.read(0.3)
    source.close()
    times = rows[:, 0]
    np.testing.assert_allclose(times[:3], [1.0, 1.01, 1.02])
    assert times[2] < times[3] < times[2] + 0.05  # the time that passed here, at least 10 ms
    assert times[4] - times[3] == pytest.approx(0.010)
    np.testing.assert_array_equal(rows[3:, 1:], [[4, 5, 6], [4, 5, 6]])
    assert source.clock_restarts == 1
    assert source_notes(source) == (
        "skipped 1 malformed line(s) or report(s), the last 'BNO055 sketch v1'",
        "the sketch's time went back 1 time(s) (the board reset, or its counter wrapped): the "
        "rows after go on in time from those before",
    )


def test_a_failed_reading_printed_as_nan_or_inf_is_a_skipped_line(line) -> None:
    master, path = line
    source = SerialLines(path, ("mx", "my", "mz"))
    # Arduino's Serial.print of a failed float reading: nan, inf, ovf
    os.write(master, b"1,2,3\nnan,2,3\n4,inf,6\n7,8,-inf\n1,ovf,2\n7,8,9\n")
    rows = source.read(0.3)
    source.close()
    np.testing.assert_array_equal(rows[:, 1:], [[1, 2, 3], [7, 8, 9]])
    assert source.skipped == 4
    assert np.isfinite(rows).all()


def test_a_closed_line_is_a_port_error(line) -> None:
    master, path = line
    source = SerialLines(path, NINE_AXES)
    os.write(master, b"1,2,3,4,5,6,7,8,9\n")
    assert len(source.read(0.1)) == 1
    os.close(master)
    with pytest.raises(PortError, match="went away"):
        source.read(0.2)
    source.close()


def test_a_header_without_the_columns_asked_for_names_the_flag_that_reads_it(line) -> None:
    master, path = line
    source = SerialLines(path, NINE_AXES)  # nine axes asked for; the sketch prints six, and says so
    os.write(master, b"boot v1.2\r\nt_s,ax,ay,az,mx,my,mz\r\n0.01,1,2,3,4,5,6\r\n")
    with pytest.raises(SourceError, match="without gx,gy,gz: capture with --columns t_s,ax,ay,az"):
        source.read(0.2)
    source.close()


def test_with_no_columns_asked_for_a_header_in_the_stream_names_them(line) -> None:
    master, path = line
    # a board that boots as the port opens (opening flushes what came before): a banner, then
    # its header, then rows
    boot = b"boot v1.2\r\n\r\nt_ms,mx,my,mz,temp,ax,ay,az\r\n10,4,5,6,25,1,2,3\r\n"
    threading.Timer(0.5, os.write, (master, boot)).start()
    source = SerialLines(path)
    assert source.columns == ("t_s", "mx", "my", "mz", "ax", "ay", "az")
    os.write(master, b"20,14,15,16,25,11,12,13\r\n")
    rows = source.read(0.2)
    source.close()
    np.testing.assert_array_equal(rows, [[0.01, 4, 5, 6, 1, 2, 3], [0.02, 14, 15, 16, 11, 12, 13]])
    assert source.device()["line_columns"] == ["t_ms", "mx", "my", "mz", "temp", "ax", "ay", "az"]
    assert source.skipped == 1  # the banner
    # a sketch that repeats its header now and then: the rows before it are read by it too
    repeated = b"7,8,9\r\n" * 5 + b"mx,my,mz\r\n" + b"4,5,6\r\n"
    threading.Timer(0.5, os.write, (master, repeated)).start()
    joined = SerialLines(path)
    assert joined.columns == ("t_s", "mx", "my", "mz")
    np.testing.assert_array_equal(joined.read(0.2)[:, 1:], [[7, 8, 9]] * 5 + [[4, 5, 6]])
    joined.close()
    # rows of the nine axes before any header: the nine axes
    threading.Timer(0.5, os.write, (master, b"1,2,3,4,5,6,7,8,9\r\nax,ay,az\r\n")).start()
    again = SerialLines(path)
    again.close()
    assert again.columns == ("t_s", *NINE_AXES)


def test_lines_of_another_width_stop_the_capture_only_before_its_first_row(line) -> None:
    master, path = line
    source = SerialLines(path, ("mx", "my", "mz"))
    os.write(master, b"1,2\r\n" * (MISFIT_LINES - 1) + b"1,2,3\r\n")  # one row, in time
    assert len(source.read(0.2)) == 1
    os.write(master, b"1,2\r\n" * (2 * MISFIT_LINES))  # after a row: line noise, skipped
    assert len(source.read(0.2)) == 0
    assert source.skipped == 3 * MISFIT_LINES - 1
    source.close()
    fresh = SerialLines(path, ("mx", "my", "mz"))
    os.write(master, b"1,2\r\n" * MISFIT_LINES)
    with pytest.raises(SourceError, match="sends lines of 2 values, and 3 columns are asked for"):
        fresh.read(0.2)
    fresh.close()


def test_a_sketch_printing_for_the_serial_plotter_names_its_values(line) -> None:
    # `name:value` pairs, as the Arduino IDE's Serial Plotter reads them: in any order, with
    # values the step does not read (heading) beside them
    master, path = line
    boot = b"BNO055 ready\r\nt_ms:0,heading:12.5,mx:-20,my:15,mz:40\r\n"
    threading.Timer(0.5, os.write, (master, boot)).start()  # once the port is open, as a reset
    source = SerialLines(path)
    assert source.columns == ("t_s", "mx", "my", "mz")
    os.write(master, b"t_ms:10,heading:12.6,my:16,mx:-21,mz:41\r\n")  # another order
    os.write(master, b"t_ms:20,heading:12.7,mx:-22\r\n")  # half a reading: skipped, said
    os.write(master, b"t_ms:30 heading:12.8 mx:-23 my:17 mz:42\r\n")  # spaces between
    rows = source.read(0.3)
    source.close()
    np.testing.assert_array_equal(
        rows, [[0, -20, 15, 40], [0.01, -21, 16, 41], [0.03, -23, 17, 42]]
    )
    assert source.skipped == 2  # the banner, and the half reading
    assert source.last_skip == "t_ms:20,heading:12.7,mx:-22"


def test_the_adafruit_sketchs_lines_are_read_a_row_a_loop_in_its_units(line) -> None:
    master, path = line
    first = adafruit_loop((0.12, -0.3, 9.79), (20.44, -4.56, -45.31), (0.01, 0.0, -0.02))
    boot = "Orientation Sensor Test\r\n\r\n" + first[first.index("Mag:") :]  # joined mid-loop
    boot += adafruit_loop((9.81, 0.0, 0.05), (-30.0, 12.5, 7.25), (0.0, 0.5, 0.25))
    threading.Timer(0.5, os.write, (master, boot.encode())).start()
    source = SerialLines(path, counts_per_unit={"gyro": 1.0})  # a library printing dps
    assert source.columns == ("t_s", *NINE_AXES, "temp", "calib_stat")  # the UART driver's
    loop = adafruit_loop((-9.8, 0.1, 0.2), (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), True, 31, (3,) * 4)
    os.write(master, loop.encode() + b"\x00\xff#noise\r\n" + loop.encode())
    rows = source.read(0.3)
    source.close()
    np.testing.assert_array_equal(
        rows[:, 1:],
        [
            [9.81, 0.0, 0.05, -30.0, 12.5, 7.25, 0.0, 0.5, 0.25, 27, 0b00110001],
            [-9.8, 0.1, 0.2, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 31, 0xFF],
            [-9.8, 0.1, 0.2, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 31, 0xFF],
        ],
    )
    assert source.device()["counts_per_unit"] == {"accel": 9.80665, "mag": 1.0, "gyro": 1.0}
    assert source.device()["line_format"] == "Adafruit_BNO055 events"
    # the banner, the loop joined midway (no Gyro:) and the noise; the sketch's other lines are
    # no fault
    assert source.skipped == 3
    assert source.last_skip == "\x00\ufffd#noise"


def test_columns_asked_of_the_adafruit_sketch_are_refused_for_its_own(line) -> None:
    master, path = line
    source = SerialLines(path, ("mx", "my", "mz"))
    os.write(master, adafruit_loop((0.0,) * 3, (1.0,) * 3, (2.0,) * 3).encode())
    with pytest.raises(SourceError, match="name their own values: capture without --columns"):
        source.read(0.2)
    source.close()


def test_a_fifo_is_waited_on_for_its_writer_and_read_to_its_end(tmp_path) -> None:
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)
    loops = [
        adafruit_loop((0.1 * k, 0.2, 9.8), (20.0, k, -40.0), (0.0, 0.0, 0.01)) for k in range(3)
    ]

    def program() -> None:  # starts after the capture, as a script run in another terminal
        with open(fifo, "w") as out:
            out.write("".join(loops)[: -len("--\r\n")])  # stopped before its last `--`

    threading.Timer(0.5, program).start()
    source = SerialLines(str(fifo))
    assert source.columns == ("t_s", *NINE_AXES, "temp", "calib_stat")
    rows = source.read(0.5)
    while not source.finished:
        rows = np.vstack([rows, source.read(0.5)])
    source.close()
    np.testing.assert_array_equal(rows[:, 5], [0, 1, 2])  # the last loop's too, at the end
    assert source_notes(source) == ("the input on " + str(fifo) + " ended (the program writing "
                                    "it closed it)",)  # fmt: skip


def test_a_fifo_nothing_writes_to_is_said_to_be_one(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(pipe_stream, "WRITER_WAIT_S", 0.3)
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)
    with pytest.raises(PortError, match=f"no program has written to {fifo} in 0.3 s: start"):
        SerialLines(str(fifo))


def test_a_wait_to_open_ends_where_the_capture_is_stopped(line, tmp_path, monkeypatch) -> None:
    """The app's space or q, while a FIFO waits for its program or a port for its first lines,
    ends the wait, and the port is closed."""
    monkeypatch.setattr(pipe_stream, "WRITER_WAIT_S", 60.0)
    monkeypatch.setattr(serial_lines, "HEADER_WAIT_S", 60.0)
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)
    _, silent_port = line
    opened = len(os.listdir("/proc/self/fd"))
    for port, waited_for in [
        (str(fifo), "a program to write to"),
        (silent_port, "the first lines on"),
    ]:
        asked = itertools.count(1)
        with pytest.raises(OpeningStopped, match=f"stopped while waiting for {waited_for} {port}$"):
            SerialLines(
                port, stop=lambda asked=asked: next(asked) >= 3
            )  # asked thrice: a key, mid-wait
        assert next(asked) == 4
        assert len(os.listdir("/proc/self/fd")) == opened


class Program:
    """A program printing numbered lines under a header, into a FIFO, until it is stopped."""

    def __init__(self, fifo, header: str) -> None:
        self.written = -1  # the number of the last line written
        self.broken_pipe = False
        self.done = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(fifo, header), daemon=True)
        self._thread.start()

    def _run(self, fifo, header: str) -> None:
        try:
            with open(fifo, "w") as out:
                out.write(header + "\n")  # once, at its start
                for k in itertools.count():
                    if self.done.is_set():
                        return
                    out.write(f"{5 * k},{k},0,0\n")
                    out.flush()
                    self.written = k
                    time.sleep(0.005)
        except BrokenPipeError:
            self.broken_pipe = True

    def stop(self) -> None:
        self.done.set()
        self._thread.join()


def test_a_fifo_kept_from_capture_to_capture_keeps_its_program_going(tmp_path) -> None:
    """The app keeps its FIFO open: a program writing to it lives through every capture, and
    each capture reads what it writes from the capture's start, every line, under the header
    it printed once. A program started again is waited for, and its own header read."""
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)
    program = Program(fifo, "t_ms,mx,my,mz")
    kept = KeptFifo(str(fifo), 0.05)
    header = None
    for _ in range(2):
        kept.take_up()
        begun = program.written
        source = SerialLines(str(fifo), stream=kept, header=header)
        assert source.columns == ("t_s", "mx", "my", "mz")
        header = source.header  # as the app keeps it for the next capture
        rows = source.read(0.3)
        source.close()
        assert len(rows) > 10
        assert rows[0, 1] > begun  # none the program wrote before the capture began
        np.testing.assert_array_equal(np.diff(rows[:, 1]), 1)  # every line from then on
        np.testing.assert_allclose(np.diff(rows[:, 0]), 0.005)  # timed by its own clock
        before = program.written
        time.sleep(0.3)  # between captures, its lines are dropped: it goes on writing
        assert program.written > before + 10
    program.stop()
    assert not program.broken_pipe
    kept.take_up()  # the program ended: the next capture waits for one, and reads its header
    started: list[Program] = []
    threading.Timer(0.3, lambda: started.append(Program(fifo, "t_ms,ax,ay,az"))).start()
    again = SerialLines(str(fifo), stream=kept, header=header)
    assert again.columns == ("t_s", "ax", "ay", "az")  # its own, first, over the one kept
    assert len(again.read(0.2)) > 5
    again.close()
    started[0].stop()
    kept.shut()


def test_a_header_printed_once_names_the_next_captures_rows_as_wide_as_it(line) -> None:
    """A board that does not reset as its port opens (an ESP32's or a Pico's native USB)
    printed its header at boot, before the first capture's rows; the next capture gets none."""
    master, path = line

    def opened_then_sent(data: bytes, header: str | None = None) -> SerialLines:
        threading.Timer(0.3, os.write, (master, data)).start()  # once the port is open
        return SerialLines(path, header=header)

    first = opened_then_sent(b"t_ms,ax,ay,az,note\r\n0,1,2,3,4\r\n")
    assert first.columns == ("t_s", "ax", "ay", "az")
    assert first.read(0.2)[:, 1:].tolist() == [[1, 2, 3]]
    first.close()
    again = opened_then_sent(b"10,5,6,7,8\r\n20,9,10,11,12\r\n", first.header)  # no header
    assert again.columns == ("t_s", "ax", "ay", "az")
    assert again.read(0.2)[:, 1:].tolist() == [[5, 6, 7], [9, 10, 11]]
    again.close()
    # rows of another width are not the board the header was of: the nine axes, as ever
    other = opened_then_sent(b"%s\r\n" % b",".join(b"%d" % k for k in range(9)), first.header)
    assert other.columns == ("t_s", *NINE_AXES)
    other.close()


def test_a_kept_fifo_is_read_by_one_capture_at_a_time(tmp_path, monkeypatch) -> None:
    """The app's escape then space at once: the capture still ending is waited for, and one
    that never gives the FIFO back is said, not read beside."""
    monkeypatch.setattr(pipe_stream, "HANDOVER_S", 0.5)
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)
    kept = KeptFifo(str(fifo), 0.05)
    kept.take_up()
    given_back: list[bool] = []
    threading.Timer(0.2, lambda: (given_back.append(True), kept.close())).start()
    kept.take_up()  # as the capture before ends
    assert given_back == [True]
    with pytest.raises(PortError, match=f"{fifo} is still read by the capture before: try again"):
        kept.take_up()
    kept.shut()


def test_rows_a_buffered_pipe_brings_at_once_are_spread_over_the_time_between(tmp_path) -> None:
    """A script's prints to a pipe wait in a buffer: its rows come in bursts. Timed by their
    arrival, a burst would be one instant, and a tumble's stillness read off no time at all."""
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)

    def program() -> None:
        with open(fifo, "w") as out:
            for burst in range(2):
                out.write("".join(f"{k},{burst},0\n" for k in range(12)))
                out.flush()
                time.sleep(0.5)

    threading.Thread(target=program).start()
    source = SerialLines(str(fifo), ("mx", "my", "mz"))
    rows = source.read(0.2)
    while not source.finished:
        rows = np.vstack([rows, source.read(0.2)])
    source.close()
    second = rows[rows[:, 2] == 1, 0]
    steps = np.diff(second)
    assert len(second) == 12
    np.testing.assert_allclose(steps, steps.mean(), rtol=1e-9)  # evenly, in order
    assert 0.5 / 12 * 0.8 < steps.mean() < 0.5 / 12 * 1.5  # over the half second between
    assert source.burst_rows == 24
    assert "24 of the 24 rows came 10 or more at once: the program writing them holds its " in (
        " ".join(source_notes(source))
    )


def test_lines_ended_by_a_carriage_return_alone_are_lines(line) -> None:
    """Some firmware ends its lines with \\r alone; a \\r\\n split across two reads is one break,
    so a blank line (the CircuitPython example's loop end) is never made of it."""
    master, path = line
    source = SerialLines(path, ("mx", "my", "mz"))
    os.write(master, b"1,2,3\r4,5,6\r7,8,9\r")
    rows = source.read(0.2)
    os.write(master, b"\n10,11,12\r\n")
    rows = np.vstack([rows, source.read(0.2)])
    source.close()
    np.testing.assert_array_equal(rows[:, 1:], [[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]])
    assert source.skipped == 0
