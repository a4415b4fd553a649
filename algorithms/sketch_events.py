"""The Adafruit BNO055 libraries' example output: a line per sensor, several lines a sample.

The Arduino library's `read_all_data` sketch, the one most BNO055 breakouts are first run with,
prints each loop `Orient:`, `Gyro:`, `Linear:`, `Mag:`, `Accl:` and `Gravity:` events as
`Accl:<tab>x= 0.12 |<tab>y= -0.30 |<tab>z= 9.79`, then the chip's temperature, its calibration
status, and `--`, which ends the loop. The CircuitPython library's `bno055_simpletest.py` (on a
Raspberry Pi through Blinka too) prints `Accelerometer (m/s^2): (0.12, -0.3, 9.79)`, then the
magnetometer, gyroscope, Euler angle, quaternion, linear acceleration and gravity, and a blank
line. See `Loops` for a stream that prints no end line. Both give the unified sensor units: m/s^2,
uT, and rad/s for the gyro (the Arduino library's `getEvent` since 1.5.0; dps before it).
"""

import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from tumblecal.algorithms.skipped import NOT_A_ROW, PREAMBLE

SENSOR_ORDER = ("accel", "mag", "gyro")
# what one g, uT and dps read as in the events: m/s^2, uT, rad/s
EVENT_COUNTS_PER_UNIT = {"accel": 9.80665, "mag": 1.0, "gyro": math.pi / 180}
EVENT_UNITS = {"accel": "m/s^2", "mag": "uT", "gyro": "rad/s"}
# the sketch's own lines that are not a sensor's: its temperature and calibration status, an
# orientation, gravity (`Gravity (m/s^2): (...)`)
STATUS_LINE = re.compile(r"\s*[A-Za-z][A-Za-z ]*(\([^)]*\))?\s*:.*")
LOOPS_TO_NAME = 2  # loops read before the columns are named: a log may start mid-loop

Values = tuple[float | None, ...]  # a sensor's x, y, z, or one value of the chip's own


def _value(match: re.Match[str]) -> float | None:
    return _number(match[1])


def _calib_stat(match: re.Match[str]) -> float:
    """The CALIB_STAT register the status line reads out: sys, gyro, accel, mag, 2 bits each."""
    system, gyro, accel, mag = (int(match[i]) for i in (1, 2, 3, 4))
    return float(system << 6 | gyro << 4 | accel << 2 | mag)


def calib_stat_said(value: float) -> str:
    """CALIB_STAT as `S3 G3 A2 M1`: sys, gyro, accel and mag, each 0 (none) to 3 (calibrated)."""
    bits = int(value)
    return " ".join(
        f"{name}{bits >> shift & 3}" for name, shift in zip("SGAM", (6, 4, 2, 0), strict=True)
    )


@dataclass(frozen=True)
class ChipLine:
    """A line of the chip's own in a loop, recorded as a column as the BNO055 driver records
    it: its temperature (a gyroscope's bias follows it), its calibration status."""

    line: re.Pattern[str]
    value: Callable[[re.Match[str]], float | None]


EXTRAS = ("temp", "calib_stat")  # their columns, in the order the BNO055 driver's rows have


@dataclass(frozen=True)
class EventFormat:
    """One library's example: how it prints a sensor's reading, the line that ends a loop, and
    its other lines (as a skipped line's reason names them)."""

    name: str
    line: re.Pattern[str]  # its groups: the label, then x, y, z
    labels: Mapping[str, str]  # a sensor's label, as its line begins: accel `Accl:`
    loop_end: str
    others: str
    extras: Mapping[str, ChipLine]
    dps_before: str = ""  # the versions that printed the gyro in dps, where some did

    @property
    def loop_end_said(self) -> str:
        return f"`{self.loop_end}`" if self.loop_end else "blank line"


ARDUINO = EventFormat(
    name="Adafruit_BNO055 events",
    line=re.compile(r"\s*([A-Za-z]+:)\s*x=\s*(\S+)\s*\|\s*y=\s*(\S+)\s*\|\s*z=\s*(\S+)\s*"),
    labels={"accel": "Accl:", "mag": "Mag:", "gyro": "Gyro:"},
    loop_end="--",
    others="Orient:, Linear:, Gravity:",
    extras={
        "temp": ChipLine(re.compile(r"\s*temperature:\s*(\S+)\s*"), _value),
        "calib_stat": ChipLine(
            re.compile(r"\s*Calibration:\s*Sys=(\d)\s*Gyro=(\d)\s*Accel=(\d)\s*Mag=(\d)\s*"),
            _calib_stat,
        ),
    },
    dps_before="Adafruit_BNO055 before 1.5.0",
)
CIRCUITPYTHON = EventFormat(
    name="adafruit_bno055 readings",
    line=re.compile(r"\s*([A-Za-z][A-Za-z ]*?)\s*\([^)]*\):\s*\(([^,]+),([^,]+),([^,)]+)\)\s*"),
    labels={"accel": "Accelerometer", "mag": "Magnetometer", "gyro": "Gyroscope"},
    loop_end="",
    others="Euler angle, Quaternion, Linear acceleration, Gravity",
    extras={"temp": ChipLine(re.compile(r"\s*Temperature:\s*(\S+)\s*degrees C\s*"), _value)},
)
FORMATS = (ARDUINO, CIRCUITPYTHON)


@dataclass(frozen=True)
class Event:
    """One event line: its label (`Accl:`), its x, y, z (None where not a number), the format
    it is of, and its sensor."""

    label: str
    values: Values
    format: EventFormat
    sensor: str | None  # whose reading it is, where a sensor's


def _number(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None  # a failed reading prints nan, ovf, None


def parse_event(text: str, format: EventFormat | None = None) -> Event | None:
    """The event a line is (of `format`, else of any), else None."""
    for candidate in (format,) if format else FORMATS:
        match = candidate.line.fullmatch(text)
        if match is not None:
            x, y, z = (_number(match[i].strip()) for i in (2, 3, 4))
            labelled = (s for s, label in candidate.labels.items() if label == match[1])
            return Event(match[1], (x, y, z), candidate, next(labelled, None))
    return None


def parse_extra(text: str, format: EventFormat) -> tuple[str, float | None] | None:
    """The chip's own value a line of `format` reads, by its column, else None."""
    for name, extra in format.extras.items():
        match = extra.line.fullmatch(text)
        if match is not None:
            return name, extra.value(match)
    return None


def event_format(lines: Iterable[str]) -> EventFormat | None:
    """The format of the first sensor's event among `lines`, if one comes."""
    for text in lines:
        event = parse_event(text)
        if event is not None and event.sensor is not None:
            return event.format
    return None


def is_sketch_line(text: str) -> bool:
    """Whether a line is the sketch's own: an event, an end line, a status line, or blank."""
    line = text.strip()
    return not line or line == ARDUINO.loop_end or bool(STATUS_LINE.fullmatch(line))


@dataclass(frozen=True)
class Loop:
    """One loop's readings by sensor, the line it began on, and why it is no sample, if not."""

    readings: Mapping[str, Values]
    line: int = 0
    broken: str = ""


class Loops:
    """A stream of lines in `format` made into loops, line by line. A stream that prints the
    format's end line (`marked`) ends its loops there, so one joined mid-loop ends that part
    loop before the next begins. Else a loop ends where a sensor it holds prints again: its
    sensors are then paired in the order the stream began in, which may put a loop between two
    sensors' readings of a row."""

    def __init__(self, format: EventFormat, marked: bool) -> None:
        self._format = format
        self._marked = marked
        self._readings: dict[str, Values] = {}
        self._extras: dict[str, Values] = {}
        self._line = 0
        self._broken = ""

    def feed(self, text: str, line: int = 0) -> list[Loop]:
        """The loops this line (numbered `line`) ends."""
        event = parse_event(text, self._format)
        return self.take(text, event, None if event else parse_extra(text, self._format), line)

    def take(
        self,
        text: str,
        event: Event | None,
        extra: tuple[str, float | None] | None,
        line: int = 0,
    ) -> list[Loop]:
        """`feed` of a line already parsed: its event, or the chip's value it reads."""
        if event is not None and event.sensor is not None:
            if event.sensor not in self._readings:
                self._add(event.sensor, event.values, line)
                return []
            if self._marked:  # its end was lost: two loops' lines, of no one moment
                lost = self._format.loop_end_said
                self._broken = (
                    self._broken or f"a loop with two {event.label} lines (its {lost} lost)"
                )
                return []
            ended = self.end()
            self._add(event.sensor, event.values, line)
            return ended
        if extra is not None:
            self._extras[extra[0]] = (extra[1],)
            return []
        if self._marked and text.strip() == self._format.loop_end:
            return self.end()
        return []

    def _add(self, sensor: str, values: Values, line: int) -> None:
        if not self._readings:
            self._line = line
        self._readings[sensor] = values

    def end(self) -> list[Loop]:
        """The loop open, ended: where its end line came, or the lines stop."""
        loop = Loop({**self._readings, **self._extras}, self._line, self._broken)
        ended = [loop] if self._readings else []
        self._readings, self._extras, self._broken = {}, {}, ""
        return ended


def marked(lines: Iterable[str], format: EventFormat) -> bool:
    """Whether the stream ends its loops with the format's end line."""
    return any(text.strip() == format.loop_end for text in lines)


def loop_columns(loops: Iterable[Loop]) -> tuple[str, ...]:
    """The sensors the loops hold between them, in the order ax..az, mx..mz, gx..gz, then the
    chip's own values (`EXTRAS`)."""
    held = {name for loop in loops for name in loop.readings}
    return tuple(name for name in (*SENSOR_ORDER, *EXTRAS) if name in held)


def event_sensors(
    lines: Sequence[str], format: EventFormat, final: bool = False
) -> tuple[str, ...] | None:
    """The sensors (and chip's values) a stream's events name, once LOOPS_TO_NAME loops have
    ended (or where the lines stop, `final`); None where no sensor's event has come, or too
    few loops yet."""
    loops = Loops(format, marked(lines, format))
    ended: list[Loop] = []
    for text in lines:
        ended += loops.feed(text)
        if len(ended) >= LOOPS_TO_NAME:
            return loop_columns(ended)
    if final:
        return loop_columns([*ended, *loops.end()]) or None
    return None


def loop_row(loop: Loop, sensors: Sequence[str]) -> list[float] | None:
    """The loop's values for `sensors` (and chip's values) in order, or None where it is
    broken, or one of them is missing or unreadable."""
    values = [value for sensor in sensors for value in loop.readings.get(sensor, (None,))]
    if loop.broken or any(value is None for value in values):
        return None
    return [float(value) for value in values if value is not None]


def missing_from(loop: Loop, sensors: Sequence[str], format: EventFormat) -> str:
    """Why a loop makes no row: broken, the sensor it lacks, or the one that read no number."""
    if loop.broken:
        return loop.broken
    absent = [format.labels.get(s, s) for s in sensors if s not in loop.readings]
    if absent:
        return f"a loop without its {' or '.join(absent)} line"
    unread = [format.labels.get(s, s) for s in sensors if any(v is None for v in loop.readings[s])]
    return f"a loop whose {' and '.join(unread)} line reads no number"


class EventRows:
    """An example's lines in `format` made into rows of `parts` (its sensors, then the chip's
    values), line by line; each line read into no row is said, with why."""

    def __init__(self, format: EventFormat, parts: Sequence[str], marked: bool) -> None:
        self.format = format
        self.parts = tuple(parts)
        self.other = f"the sketch's other output ({format.others})"
        self._loops = Loops(format, marked)
        self._begun = False  # whether an event has come: the lines before are a preamble

    def feed(self, text: str, line: int = 0) -> tuple[list[list[float]], list[tuple[int, str]]]:
        """The rows of the loops line `line` ends, and the lines skipped, with their reasons:
        a loop's at its first line, and this one where it is no sensor's reading, the chip's
        value, blank or the loop's end."""
        event = parse_event(text, self.format)
        extra = None if event else parse_extra(text, self.format)
        rows, skipped = self._rows(self._loops.take(text, event, extra, line))
        read = event is not None and event.sensor is not None
        if read or extra is not None or text.strip() in ("", self.format.loop_end):
            pass
        elif event is None and not self._begun:
            skipped.append((line, PREAMBLE))
        else:
            skipped.append((line, self.other if is_sketch_line(text) else NOT_A_ROW))
        self._begun = self._begun or event is not None
        return rows, skipped

    def end(self) -> tuple[list[list[float]], list[tuple[int, str]]]:
        """The rows of the loop left open where the lines stop."""
        return self._rows(self._loops.end())

    def _rows(self, loops: list[Loop]) -> tuple[list[list[float]], list[tuple[int, str]]]:
        rows, skipped = [], []
        for loop in loops:
            row = loop_row(loop, self.parts)
            if row is None:
                skipped.append((loop.line, missing_from(loop, self.parts, self.format)))
            else:
                rows.append(row)
        return rows, skipped


def event_units_said(counts: Mapping[str, float], format: EventFormat, again: str) -> str:
    """What the events' values were read as, and, where the gyro's are among them and a version
    of the library printed dps, what to do (`again`) if they were."""
    told = " ".join(f"{sensor}={counts[sensor]:g}" for sensor in counts)
    units = ", ".join(EVENT_UNITS[s] for s in counts)
    said = f"read the values as {format.name} give them: {units} ({told})"
    if "gyro" in counts and format.dps_before:
        said += f"; if its gyro printed dps ({format.dps_before}), {again}"
    return said
