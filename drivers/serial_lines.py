"""Text lines over a serial port as a `Source`: what a microcontroller sketch prints.

Each line is a row of numbers (comma, semicolon, tab or space separated), a MotionCal `Raw:` line
(ax, ay, az, gx, gy, gz, mx, my, mz), or a header of column names that names the rows after it;
or the stream is one of the Adafruit libraries' examples, a line per sensor (`Accl:`, or
`Accelerometer (m/s^2):`) and a row a loop (see `algorithms.sketch_events`), in their m/s^2, uT
and rad/s unless --units says.
A line that is none of these, or has the wrong number of values, is skipped and counted, never
fatal: a boot banner, a half line after a reset or a burst of line noise costs that line only.
"""

import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.sketch_events import (
    EVENT_COUNTS_PER_UNIT,
    EventRows,
    event_format,
    event_sensors,
    marked,
    parse_event,
)
from tumblecal.algorithms.skipped import NOT_A_ROW, PREAMBLE
from tumblecal.algorithms.tables import (
    MOTIONCAL_COLUMNS,
    MOTIONCAL_COUNTS,
    MOTIONCAL_LINES,
    SENSOR_COLUMNS,
    TIME_COLUMNS,
    event_columns,
    motioncal_echo,
    parse_line,
)
from tumblecal.drivers.pipe_stream import KeptFifo, PipeStream
from tumblecal.drivers.serial_port import close_port, open_stream, port_kept
from tumblecal.drivers.source import NINE_AXES, OpeningStopped, SourceError, never

MAX_LINE_BYTES = 4096  # longer without a newline: not a text stream
# \r\n, \n, or a \r alone (some firmware's, and a classic Mac terminal's): a \r the chunk ends
# with waits for the next byte, so one \r\n split across two reads is still one line break
LINE_BREAK = re.compile(rb"\r\n|\n|\r(?=[^\n])")
# how long a stream with no --columns is given to print a header: a board that resets as its
# port opens (an Arduino Uno) prints one after booting, in 1 to 2 s
HEADER_WAIT_S = 3.0
LINES_TIMEOUT_S = 0.05  # a port's read waits this long for bytes
# lines in a row of one other width, before any row: the stream's columns are not the ones asked
MISFIT_LINES = 20
# rows a pipe brings at once, past which its writer's output waits in a buffer: a serial port's
# 50 ms reads bring 5 of 100 a second, a buffered pipe 19 of the Adafruit examples' loops
BURST_ROWS = 10
SENSOR_NAMES = frozenset(name for names in SENSOR_COLUMNS.values() for name in names)


def header_words(text: str) -> tuple[str, ...]:
    """The names a line of words gives, one a value; none for a line of numbers."""
    line = parse_line(text)
    return () if line is None or line.words is None else tuple(line.words)


def header_axes(text: str) -> tuple[str, ...] | None:
    """The sensor axes (and time) a header line names, in its order; None if it is no header."""
    named = tuple(n for n in header_words(text) if n in SENSOR_NAMES or n in TIME_COLUMNS)
    return named if SENSOR_NAMES & set(named) else None


class SerialLines:
    """Rows from text lines; `columns` names the values of a line, a time column among them
    (`t_ms`, `t_s`) becomes `t_s`, else the arrival time is. A header line may reorder the values
    or add others (ignored); the rows keep the columns they started with. Where the sketch's
    time goes back (the board reset, or its counter wrapped), the rows go on from those before
    by the time that passed here, and `clock_restarts` counts it: a rest's times never run
    backwards into its integral.

    Without `columns`, a header the stream prints soon names them (its sensors' axes; other
    names are read past), else they are the nine axes: see `_header_names`. A line of
    `name:value` pairs, as the Arduino Serial Plotter reads them, names its own values.

    Opening may wait seconds: for a program to write to a FIFO, and for a header. `stop()` is
    asked as it waits, and where it says so the opening ends with OpeningStopped (the app's
    space or q is not kept waiting). `stream`, a FIFO the app keeps open from capture to
    capture, is read in place of `port`, and given back as the capture closes; `header`, the
    one the capture before found (`self.header`), names rows as wide as it where the board
    prints none now."""

    def __init__(
        self,
        port: str,
        columns: Sequence[str] | None = None,
        baud: int = 115200,
        rate_hz: float = 100.0,
        clock: Callable[[], float] = time.monotonic,
        counts_per_unit: Mapping[str, float] | None = None,
        stop: Callable[[], bool] = never,
        stream: KeptFifo | None = None,
        header: str | None = None,
    ) -> None:
        self.port = port
        self.rate_hz = rate_hz
        self._counts_per_unit = dict(counts_per_unit or {})  # a sketch's own: m/s^2 is 9.80665
        self._clock = clock
        self.skipped = 0
        self.last_skip = ""
        self.delivered = 0
        self.clock_restarts = 0
        self.burst_rows = 0  # rows a pipe brought BURST_ROWS or more at once
        self._last_arrival = 0.0  # when the last rows timed by arrival came
        self._time_shift = 0.0  # added to the sketch's time, since it last went back
        self._last: tuple[float, float] | None = None  # the last row's t_s, and its arrival
        self._misfits: list[int] = []  # widths of the lines skipped before any row
        self._serial = stream if stream is not None else open_stream(port, baud, LINES_TIMEOUT_S)
        self._pending = bytearray()
        self.header: str | None = None  # the header line that names the rows, for the next
        self._events: EventRows | None = None  # an Adafruit example's rows, where it prints one
        self._motioncal = False  # MotionCal's `Raw:` lines, in its own counts
        self._columns_given = columns is not None
        try:
            if isinstance(self._serial, PipeStream):
                self._serial.wait_for_writer(stop)  # a FIFO's program may start after us
            # rows timed by arrival count from here, and the first that come at once spread back
            self._t0 = self._last_arrival = clock()
            self._names = (
                tuple(columns) if columns is not None else self._header_names(stop, header)
            )
        except BaseException:  # the port went away while the header was waited for
            self.close()
            raise
        self.columns = ("t_s", *(name for name in self._names if name not in TIME_COLUMNS))
        if self._events is not None:
            parts = self._events.parts
            implied = {s: EVENT_COUNTS_PER_UNIT[s] for s in parts if s in SENSOR_COLUMNS}
            self._counts_per_unit = implied | self._counts_per_unit
        elif self._motioncal:
            self._counts_per_unit = MOTIONCAL_COUNTS | self._counts_per_unit

    def _header_names(self, stop: Callable[[], bool], header: str | None) -> tuple[str, ...]:
        """The sensor axes (and time) of a header the stream prints within HEADER_WAIT_S (a sketch
        may repeat it now and then), unless rows of the nine axes come first; else the nine
        axes. What arrives is kept for `read`, the header too, which then names the rows' order.
        `header`, one a capture before found, names rows as wide as it that come first: a board
        that did not reset as its port opened printed it once, at its start. The wait ends
        early, raising OpeningStopped, where `stop()` says so."""
        remembered = None if header is None else header_axes(header)
        header_width = len(header_words(header)) if header is not None else 0
        deadline = self._clock() + HEADER_WAIT_S
        while self._clock() < deadline and len(self._pending) <= MAX_LINE_BYTES:
            if self.finished:
                break
            if stop():
                raise OpeningStopped(f"stopped while waiting for the first lines on {self.port}")
            with port_kept(self.port):
                self._pending += self._serial.read(max(1, self._serial.in_waiting))
            events = self._event_names(final=False)
            if events is not None:
                return events
            for text in self._pending_lines():
                line = parse_line(text)
                if line is None or (line.words is None and line.numbers is None):
                    continue  # a blank line, or noise
                if line.names is not None and SENSOR_NAMES & set(line.names):
                    # a labelled row (`ax:12,ay:-3`, for the Serial Plotter) names itself
                    return tuple(n for n in line.names if n in SENSOR_NAMES or n in TIME_COLUMNS)
                if line.words is None:
                    width = len(line.numbers or ())
                    if remembered and width == header_width:
                        # rows as wide as the header a capture before found: it names them
                        self._pending[:0] = f"{header}\n".encode()
                        self.header = header
                        return remembered
                    if line.motioncal or width == len(NINE_AXES):
                        self._motioncal = line.motioncal
                        return NINE_AXES  # rows of the nine axes, before any header
                    continue  # rows of another width: a header may yet name them
                named = header_axes(text)
                if named:
                    self.header = text
                    return named
        return self._event_names(final=True) or NINE_AXES

    def _pending_lines(self) -> list[str]:
        """The whole lines that have arrived, kept for `read`."""
        return [t.decode("utf-8", errors="replace") for t in LINE_BREAK.split(self._pending)[:-1]]

    def _event_names(self, final: bool) -> tuple[str, ...] | None:
        """The columns of the sensors an Adafruit example's first loops print, once two have
        ended (or at the deadline, `final`), where the stream is one's; else None."""
        texts = self._pending_lines()
        events = event_format(texts)
        sensors = None if events is None else event_sensors(texts, events, final)
        if events is None or sensors is None:
            return None
        self._events = EventRows(events, sensors, marked(texts, events))
        return event_columns(sensors)

    @property
    def _line_format(self) -> str | None:
        if self._events is not None:
            return self._events.format.name
        return MOTIONCAL_LINES if self._motioncal else None

    def device(self) -> dict[str, Any]:
        return {
            "driver": "serial-lines",
            "port": self.port,
            "line_columns": list(self._names),
            **({"line_format": self._line_format} if self._line_format else {}),
            **({"counts_per_unit": self._counts_per_unit} if self._counts_per_unit else {}),
        }

    def read(self, timeout_s: float) -> NDArray[np.float64]:
        deadline = self._clock() + timeout_s
        rows: list[list[float]] = []
        while True:
            with port_kept(self.port):
                chunk = self._serial.read(max(1, self._serial.in_waiting))
            arrived = self._clock()
            self._pending += chunk
            *lines, rest = LINE_BREAK.split(self._pending)
            self._pending = bytearray(rest)
            arrival_timed: list[list[float]] = []  # this chunk's rows timed by their arrival
            for line in lines:
                text = line.decode("utf-8", errors="replace")
                if self._events is not None:
                    looped = self._event_rows(self._events.feed(text), text, arrived)
                    rows += looped
                    arrival_timed += looped
                elif (read := self._row(text, arrived)) is not None:
                    row, by_arrival = read
                    rows.append(row)
                    if by_arrival:
                        arrival_timed.append(row)
            self._spread(arrival_timed, arrived)
            if len(self._pending) > MAX_LINE_BYTES:
                raise SourceError(
                    f"{self.port} sends no line breaks ({MAX_LINE_BYTES} bytes without one): "
                    + (
                        "does the program writing it print text lines?"
                        if isinstance(self._serial, PipeStream)
                        else "is this a binary protocol? Try --driver bno055, or check the baud "
                        "rate"
                    )
                )
            if self.finished:
                rows += self._last_rows(arrived)
                break
            if arrived >= deadline:
                break
        return np.asarray(rows, dtype=np.float64).reshape(-1, len(self.columns))

    @property
    def finished(self) -> bool:
        """Whether the stream ended: a pipe's writer closed it (a serial port never ends)."""
        return self.pipe_ended

    @property
    def pipe_ended(self) -> bool:
        """Whether the program writing to the pipe closed it: said as the capture ends."""
        return isinstance(self._serial, PipeStream) and self._serial.ended

    def _last_rows(self, arrived: float) -> list[list[float]]:
        """At a pipe's end, the rows of a last line printed without its line break, and of the
        sketch's last loop; a pipe that gave no row is said to have ended without one."""
        text = self._pending.decode("utf-8", errors="replace")
        self._pending = bytearray()
        rows = []
        if self._events is not None:
            rows = self._event_rows(self._events.feed(text), text, arrived)
            rows += self._event_rows(self._events.end(), "", arrived)
        elif text.strip() and (read := self._row(text, arrived)) is not None:
            rows = [read[0]]
        if not self.delivered:
            skipped = f" (skipped {self.skipped} line(s), the last {self.last_skip!r})"
            raise SourceError(
                f"the input on {self.port} ended before a row came"
                + (skipped if self.skipped else "")
                + ": check what the program writing it prints"
            )
        return rows

    def _row(self, text: str, arrived: float) -> tuple[list[float], bool] | None:
        """A line's row, and whether its time is its arrival (the line gives none); None for a
        line that is no row."""
        event = parse_event(text)
        if event is not None and event.sensor is not None and not self.delivered:
            late = f"began after the {HEADER_WAIT_S:g} s they were waited for: capture again"
            labels = ", ".join(event.format.labels.values())
            raise SourceError(
                f"{self.port} prints {event.format.name}, a line a sensor ({labels}), which "
                "name their own values: "
                + ("capture without --columns" if self._columns_given else late)
            )
        line = parse_line(text)
        if line is None or motioncal_echo(text):  # MotionCal's readings again, or its calibration
            return None
        if line.words is not None and set(self.columns[1:]) <= set(line.words):
            self._names = tuple(line.words)  # a header: the rows after it follow its order
            return None
        if line.words is not None and SENSOR_NAMES & set(line.words) and not self.delivered:
            absent = ",".join(name for name in self.columns[1:] if name not in line.words)
            raise SourceError(
                f"{self.port}'s header names {','.join(line.words)}, without {absent}: "
                f"capture with --columns {','.join(line.words)}"
            )
        names = MOTIONCAL_COLUMNS if line.motioncal else line.names or self._names
        values = line.numbers
        missing = (line.motioncal or line.names is not None) and not set(self.columns[1:]) <= set(
            names
        )
        # a sketch's `nan`, `inf` (or `ovf`) is a reading that failed: a malformed line, never
        # a row that would leave the step unfittable
        unreadable = values is not None and any(v is None or not math.isfinite(v) for v in values)
        if values is None or len(values) != len(names) or unreadable or missing:
            self.skipped += 1
            self.last_skip = text.strip()[:60]
            if values is not None and not self.delivered:
                self._misfit(len(values), names)
            return None
        self.delivered += 1
        by_name = dict(zip(names, values, strict=True))
        own = next((name for name in TIME_COLUMNS if name in by_name), None)
        if own is None:
            t_s = arrived - self._t0
        else:
            t_s = self._going_on(float(by_name[own] or 0.0) * TIME_COLUMNS[own], arrived)
        return [t_s, *(float(by_name[name] or 0.0) for name in self.columns[1:])], own is None

    def _spread(self, rows: list[list[float]], arrived: float) -> None:
        """Rows whose lines arrived together, timed evenly over the time since the last ones
        did (the last at its arrival): their lines were printed one by one as that time went
        by. A pipe's writer whose output waits in a buffer brings them BURST_ROWS at once."""
        if len(rows) > 1:
            step = (arrived - self._last_arrival) / len(rows)
            for back, row in enumerate(reversed(rows)):
                row[0] -= back * step
        if isinstance(self._serial, PipeStream) and len(rows) >= BURST_ROWS:
            self.burst_rows += len(rows)
        if rows:
            self._last_arrival = arrived

    def _event_rows(
        self, read: tuple[list[list[float]], list[tuple[int, str]]], text: str, arrived: float
    ) -> list[list[float]]:
        """The rows an Adafruit example's line `text` ended a loop with, timed by `arrived`, and
        what it skipped counted; its other lines (an orientation, gravity) are no fault."""
        assert self._events is not None
        rows, skipped = read
        for _, reason in skipped:
            if reason != self._events.other:
                self.skipped += 1
                self.last_skip = text.strip()[:60] if reason in (NOT_A_ROW, PREAMBLE) else reason
        self.delivered += len(rows)
        return [[arrived - self._t0, *row] for row in rows]

    def _going_on(self, sketch_s: float, arrived: float) -> float:
        """The sketch's time as t_s, shifted on past each time it went back."""
        t_s = sketch_s + self._time_shift
        if self._last is not None and t_s < self._last[0]:
            last_s, last_arrived = self._last
            self.clock_restarts += 1
            t_s = last_s + max(arrived - last_arrived, 1.0 / self.rate_hz)
            self._time_shift = t_s - sketch_s
        self._last = (t_s, arrived)
        return t_s

    def _misfit(self, width: int, names: Sequence[str]) -> None:
        """Say at once, not at the end, that every line has another width than `names`."""
        self._misfits = [*self._misfits[-(MISFIT_LINES - 1) :], width]
        if len(self._misfits) == MISFIT_LINES and len(set(self._misfits)) == 1:
            raise SourceError(
                f"{self.port} sends lines of {width} values, and {len(names)} columns are "
                f"asked for ({','.join(names)}): name its {width} with --columns, or print a "
                "header line naming them first"
            )

    def close(self) -> None:
        close_port(self._serial)
