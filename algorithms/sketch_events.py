"""The Adafruit BNO055 library's example output: a line per sensor, several lines a sample.

Its `read_all_data` sketch, the one most BNO055 breakouts are first run with, prints each loop
`Orient:`, `Gyro:`, `Linear:`, `Mag:`, `Accl:` and `Gravity:` events as
`Accl:<tab>x= 0.12 |<tab>y= -0.30 |<tab>z= 9.79`, then the chip's temperature, its calibration
status, and `--`, which ends the loop (see `Loops` for a sketch that prints no `--`). Its values
are the unified sensor library's: m/s^2, uT, and rad/s for the gyro (`getEvent` since
Adafruit_BNO055 1.5.0; dps before it, `--units gyro=1`).
"""

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

EVENT_LINE = re.compile(r"\s*([A-Za-z]+):\s*x=\s*(\S+)\s*\|\s*y=\s*(\S+)\s*\|\s*z=\s*(\S+)\s*")
LOOP_END = "--"
EVENT_SENSORS = {"Accl": "accel", "Mag": "mag", "Gyro": "gyro"}
SENSOR_ORDER = ("accel", "mag", "gyro")
# what one g, uT and dps read as in the events: m/s^2, uT, rad/s
EVENT_COUNTS_PER_UNIT = {"accel": 9.80665, "mag": 1.0, "gyro": math.pi / 180}
EVENT_UNITS = {"accel": "m/s^2", "mag": "uT", "gyro": "rad/s"}
# the sketch's own lines that are not events: its temperature and calibration status
STATUS_LINE = re.compile(r"\s*[A-Za-z][A-Za-z ]*:.*")
LOOPS_TO_NAME = 2  # loops read before the columns are named: a log may start mid-loop

Values = tuple[float | None, float | None, float | None]


@dataclass(frozen=True)
class Event:
    """One event line: its label (`Accl`) and its x, y, z (None where not a number)."""

    label: str
    values: Values

    @property
    def sensor(self) -> str | None:
        return EVENT_SENSORS.get(self.label)


def _number(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None  # a failed reading prints nan or ovf


def parse_event(text: str) -> Event | None:
    """The event a line is, else None."""
    match = EVENT_LINE.fullmatch(text)
    if match is None:
        return None
    x, y, z = (_number(match[i]) for i in (2, 3, 4))
    return Event(match[1], (x, y, z))


def is_sketch_line(text: str) -> bool:
    """Whether a line is the sketch's own: an event, `--`, a status line, or blank."""
    line = text.strip()
    return not line or line == LOOP_END or bool(STATUS_LINE.fullmatch(line))


LABELS = {sensor: label for label, sensor in EVENT_SENSORS.items()}


@dataclass(frozen=True)
class Loop:
    """One loop's readings by sensor, the line it began on, and why it is no sample, if not."""

    readings: Mapping[str, Values]
    line: int = 0
    broken: str = ""


class Loops:
    """A stream of lines made into loops, line by line. A stream that prints `--` (`marked`)
    ends its loops there, so one joined mid-loop ends that part loop before the next begins.
    Else a loop ends where a sensor it holds prints again: its sensors are then paired in the
    order the stream began in, which may put a loop between two sensors' readings of a row."""

    def __init__(self, marked: bool) -> None:
        self._marked = marked
        self._readings: dict[str, Values] = {}
        self._line = 0
        self._broken = ""

    def feed(self, text: str, line: int = 0) -> list[Loop]:
        """The loops this line (numbered `line`) ends."""
        event = parse_event(text)
        if event is not None and event.sensor is not None:
            if event.sensor not in self._readings:
                self._add(event.sensor, event.values, line)
                return []
            if self._marked:  # its `--` was lost: two loops' lines, no one moment's
                self._broken = self._broken or f"a loop with two {event.label}: lines (a lost --)"
                return []
            ended = self.end()
            self._add(event.sensor, event.values, line)
            return ended
        if self._marked and text.strip() == LOOP_END:
            return self.end()
        return []

    def _add(self, sensor: str, values: Values, line: int) -> None:
        if not self._readings:
            self._line = line
        self._readings[sensor] = values

    def end(self) -> list[Loop]:
        """The loop open, ended: where its `--` came, or the lines stop."""
        if not self._readings:
            return []
        loop = Loop(dict(self._readings), self._line, self._broken)
        self._readings, self._broken = {}, ""
        return [loop]


def marked(lines: Iterable[str]) -> bool:
    """Whether the stream ends its loops with `--`."""
    return any(text.strip() == LOOP_END for text in lines)


def loop_columns(loops: Iterable[Loop]) -> tuple[str, ...]:
    """The sensors the loops hold between them, in the order ax..az, mx..mz, gx..gz."""
    held = {sensor for loop in loops for sensor in loop.readings}
    return tuple(sensor for sensor in SENSOR_ORDER if sensor in held)


def event_sensors(lines: Sequence[str], final: bool = False) -> tuple[str, ...] | None:
    """The sensors a stream's events name, once LOOPS_TO_NAME loops have ended (or where the
    lines stop, `final`); None where no sensor's event has come, or too few loops yet."""
    loops = Loops(marked(lines))
    ended: list[Loop] = []
    for text in lines:
        ended += loops.feed(text)
        if len(ended) >= LOOPS_TO_NAME:
            return loop_columns(ended)
    if final:
        return loop_columns([*ended, *loops.end()]) or None
    return None


def loop_row(loop: Loop, sensors: Sequence[str]) -> list[float] | None:
    """The loop's values for `sensors` in order, or None where it is broken, or one of them is
    missing or unreadable."""
    values = [value for sensor in sensors for value in loop.readings.get(sensor, (None,) * 3)]
    if loop.broken or any(value is None for value in values):
        return None
    return [float(value) for value in values if value is not None]


def missing_from(loop: Loop, sensors: Sequence[str]) -> str:
    """Why a loop makes no row: broken, the sensor it lacks, or the one that read no number."""
    if loop.broken:
        return loop.broken
    absent = [f"{LABELS[s]}:" for s in sensors if s not in loop.readings]
    if absent:
        return f"a loop without its {' or '.join(absent)} line"
    unread = [f"{LABELS[s]}:" for s in sensors if any(v is None for v in loop.readings[s])]
    return f"a loop whose {' and '.join(unread)} line reads no number"


def event_units_said(counts: Mapping[str, float], again: str) -> str:
    """What the events' values were read as, and, where the gyro's are among them, what to do
    (`again`) if they were dps."""
    told = " ".join(f"{sensor}={counts[sensor]:g}" for sensor in counts)
    said = f"read the sketch's values as {', '.join(EVENT_UNITS[s] for s in counts)} ({told})"
    if "gyro" in counts:
        said += f"; if its gyro printed dps (Adafruit_BNO055 before 1.5.0), {again}"
    return said
