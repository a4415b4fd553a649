"""Reading numeric tables from the logs people actually have.

CSV with or without a header, CoolTerm and PuTTY captures (a preamble, quoted numbers, blank
columns), a spreadsheet's `;`-separated numbers with decimal commas, MotionCal's `Raw:` lines,
the Serial Plotter's `name:value` pairs, the Adafruit BNO055 libraries' examples (a line per
sensor, see `sketch_events`), and `.npy` arrays. Lines that are not data are skipped and
counted, with the line number of each, so nothing is dropped silently.
"""

import codecs
import csv
import io
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.errors import BadSamplesError, CalibrationError
from tumblecal.algorithms.sketch_events import (
    EVENT_COUNTS_PER_UNIT,
    EventFormat,
    EventRows,
    event_format,
    event_sensors,
    marked,
)
from tumblecal.algorithms.skipped import NOT_A_ROW, PREAMBLE

MOTIONCAL_COLUMNS = ("ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz")
# what one g, uT and dps read as in a `Raw:` line: MotionCal's own units, the NXP sensors' counts
# its sketches print (Adafruit's prints m/s^2 * 8192 / 9.8, 0.07% from 8192 per g)
MOTIONCAL_COUNTS = {"accel": 8192.0, "mag": 10.0, "gyro": 16.0}
MOTIONCAL_LINES = "MotionCal's Raw: lines"
SENSOR_COLUMNS = {
    "accel": ("ax", "ay", "az"),
    "mag": ("mx", "my", "mz"),
    "gyro": ("gx", "gy", "gz"),
}
PLANE_COLUMNS = ("x", "y")  # the 2D ellipse's points
TIME_COLUMNS = {"t_s": 1.0, "time_s": 1.0, "t": 1.0, "time": 1.0, "t_ms": 1e-3, "time_ms": 1e-3}
MAX_TABLE_BYTES = 2 * 1024**3
DECIMALS_KEPT = 6  # written numbers keep microseconds of a time in seconds, whatever its size
CHUNK_LINES = 500  # lines numpy's parser reads at once once a log's data starts
MIN_RUN_LINES = 16  # a run it cannot read is halved down to this, then read line by line
EVENT_LOG_LINES = 200  # a log whose first lines hold a sensor's event line is read as events
_RAW_PREFIX = re.compile(r"^\s*Raw:\s*", re.IGNORECASE)
# MotionCal's sketches print each reading twice: `Raw:` counts, then `Uni:` the same in units
# and now and then the calibration they hold, `Cal1:` and `Cal2:`: neither is a reading
_MOTIONCAL_ECHO = re.compile(r"^\s*(Uni|Cal1|Cal2):", re.IGNORECASE)
UNI_LINE = "MotionCal's Uni: line, the Raw: line's readings in units (the counts are read)"
CAL_LINE = "MotionCal's Cal1: or Cal2: line, the calibration its sketch holds"


class TableError(CalibrationError):
    """A file that holds no usable table."""


@dataclass(frozen=True, eq=False)
class Table:
    """Numeric rows (n, k), their column names where a header gave them, skipped lines, and
    what one g, uT or dps reads as where the format says (Adafruit's examples: m/s^2, uT,
    rad/s, `events`)."""

    data: NDArray[np.float64]
    columns: tuple[str, ...] | None
    skipped: tuple[tuple[int, str], ...] = field(default=())
    source: str = ""
    counts_per_unit: Mapping[str, float] = field(default_factory=dict)
    events: EventFormat | None = None  # the library example whose lines these were
    units_from: str = ""  # the format whose units `counts_per_unit` are, where not `events`

    def column(self, spec: str) -> int:
        """Index of a column given by name or by 0-based number."""
        if spec.strip().lstrip("-").isdigit():
            index = int(spec)
            if not 0 <= index < self.data.shape[1]:
                raise TableError(
                    f"{self.source}: column {index} does not exist (the table has "
                    f"{self.data.shape[1]} columns, numbered from 0)"
                )
            return index
        if self.columns and spec.strip() in self.columns:
            return self.columns.index(spec.strip())
        known = ", ".join(self.columns) if self.columns else "none: the file has no header"
        raise TableError(f"{self.source}: no column named {spec!r} (columns: {known})")

    def select(self, spec: str | None, sensor: str | None = None) -> NDArray[np.float64]:
        """A sensor's three columns (n, 3), or the plane's two for `sensor` "xy": by `spec`
        ("0,1,2" or "mx,my,mz"), else by their names, else the first columns that are not
        times."""
        wanted = PLANE_COLUMNS if sensor == "xy" else SENSOR_COLUMNS.get(sensor or "", ())
        count = len(wanted) or 3
        example = "0,1 or x,y" if count == 2 else "0,1,2 or mx,my,mz"
        needed = "the 2D ellipse has two" if count == 2 else "a sensor has three"
        if spec:
            indices = [self.column(part) for part in spec.split(",")]
            if len(indices) != count:
                raise TableError(
                    f"--columns {spec} names {len(indices)} column(s), where {needed}: "
                    f"give e.g. {example}"
                )
        elif wanted and self.columns and all(c in self.columns for c in wanted):
            indices = [self.columns.index(c) for c in wanted]
        elif sensor and self.columns and self._other_sensors(sensor):
            # the header says whose columns these are: another sensor's are never taken for these
            check = "pick two" if count == 2 else "check --sensor, or pick the columns"
            raise TableError(
                f"{self.source}: the columns are {', '.join(self.columns)}, with no "
                f"{', '.join(wanted)}: {check} with --columns"
            )
        else:
            names = self.columns or ()
            indices = [
                i
                for i in range(self.data.shape[1])
                if i >= len(names) or names[i] not in TIME_COLUMNS
            ][:count]
            if len(indices) < count:
                raise TableError(
                    f"{self.source}: {len(indices)} data column(s), where {needed}; "
                    "is this the right file for the step?"
                )
        return self.data[:, indices]

    def _other_sensors(self, sensor: str) -> list[str]:
        """The other sensors whose columns the header names."""
        names = set(self.columns or ())
        return [
            other
            for other, columns in SENSOR_COLUMNS.items()
            if other != sensor and names.issuperset(columns)
        ]

    def times_s(self) -> NDArray[np.float64] | None:
        """Timestamps in seconds from a t_s / t_ms column, or None."""
        for name, scale in TIME_COLUMNS.items():
            if self.columns and name in self.columns:
                return self.data[:, self.columns.index(name)] * scale
        return None


def _delimiter(line: str) -> str | None:
    """A line's field separator: `;` (a spreadsheet's in a locale whose numbers take a decimal
    comma, `17,914;-13,112`), `,`, a tab, else runs of spaces (None)."""
    return next((d for d in ";,\t" if d in line), None)


def _decimal_points(line: str, delimiter: str | None) -> str:
    """The line with a `;`-separated log's decimal commas as points."""
    return line.replace(",", ".") if delimiter == ";" else line


def motioncal_echo(line: str) -> str | None:
    """Why a line of MotionCal's sketches that is no reading is passed over: a `Uni:` line
    (a `Raw:` line's readings in units), or the calibration it holds; None for other lines."""
    match = _MOTIONCAL_ECHO.match(line)
    if match is None:
        return None
    return UNI_LINE if match.group(1).lower() == "uni" else CAL_LINE


def _fields(line: str) -> list[str]:
    delimiter = _delimiter(line)
    if delimiter is None:
        return line.split()
    line = _decimal_points(line, delimiter)
    row = next(csv.reader(io.StringIO(line), delimiter=delimiter, skipinitialspace=True))
    return [value.strip().strip("'\"") for value in row]


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


@dataclass(frozen=True)
class Line:
    """One line of a log: its numbers (None for an empty field), or its words if a header."""

    numbers: list[float | None] | None = None
    words: list[str] | None = None
    motioncal: bool = False  # a MotionCal `Raw:` line: ax, ay, az, gx, gy, gz, mx, my, mz
    names: list[str] | None = None  # a labelled line's (`ax:12,ay:-3`): its numbers' names


# the Arduino IDE's Serial Plotter reads `name:value` pairs, so sketches print `ax:12,ay:-3`
_LABELLED = re.compile(r"([A-Za-z_]\w*)\s*:\s*(\S+)")


def _labelled(values: list[str]) -> Line | None:
    """A line of `name:value` pairs as its numbers and their names, else None."""
    pairs = [_LABELLED.fullmatch(value) for value in values if value]
    if not pairs or not all(pairs):
        return None
    names = [pair[1] for pair in pairs if pair]
    numbers = [_number(pair[2]) for pair in pairs if pair]
    if any(number is None for number in numbers) or len(set(names)) < len(names):
        return None
    return Line(numbers=numbers, names=names)


def parse_line(raw_line: str) -> Line | None:
    """Read one line: numbers, a header of words, or neither (None for a blank line, an empty
    Line for one that is not data)."""
    line = raw_line.strip().lstrip("\ufeff")
    if not line:
        return None
    motioncal = bool(_RAW_PREFIX.match(line))
    if motioncal:
        line = _RAW_PREFIX.sub("", line)
    values = _fields(line)
    if not motioncal and ":" in line and (labelled := _labelled(values)) is not None:
        return labelled
    numbers = [None if v == "" else _number(v) for v in values]
    if all(v == "" or n is not None for v, n in zip(values, numbers, strict=True)) and any(
        n is not None for n in numbers
    ):
        return Line(numbers=numbers, motioncal=motioncal)
    if all(re.fullmatch(r"[A-Za-z_][\w\s\[\]()/.-]*", v) for v in values if v):
        return Line(words=values)
    return Line()


def _named(
    header: list[str] | None,
    header_line: int,
    blank: NDArray[np.bool_],
    skipped: list[tuple[int, str]],
) -> tuple[tuple[str, ...] | None, list[tuple[int, str]]]:
    """The columns' names, where the header has one for each column that is not blank; the
    header is then read, not skipped."""
    if header is None:
        return None, skipped
    names = [
        h for h, is_blank in zip(header + [""] * len(blank), blank, strict=False) if not is_blank
    ]
    if len(names) != int(np.sum(~blank)):
        return None, skipped
    return tuple(name.strip() for name in names), [e for e in skipped if e[0] != header_line]


def parse_table(text: str, source: str = "input") -> Table:
    """Parse text into a Table; see the module docstring for what is tolerated."""
    return read_lines(text.splitlines(), source)


def _plain_block(lines: list[str], delimiter: str | None, width: int) -> NDArray[np.float64] | None:
    """`lines` as rows of `width` plain numbers by numpy's C parser, or None where any line is
    anything else (line noise, quotes, blank fields, NaN, a `Raw:` prefix, another width)."""
    if not any(line.strip() for line in lines):
        return None  # blank lines only: numpy warns of no data, line by line skips them
    if delimiter == ";":
        lines = [_decimal_points(line, delimiter) for line in lines]
    try:
        block = np.loadtxt(lines, delimiter=delimiter, comments=None, ndmin=2)
    except ValueError:
        return None
    if block.shape[1:] != (width,) or not len(block) or not np.isfinite(block).all():
        return None
    return block


@dataclass
class _Scan:
    """What reading a log's lines has found so far, in the order of its lines."""

    lines: list[str]
    pieces: list[list[tuple[int, list[float | None]]] | NDArray[np.float64]] = field(
        default_factory=list
    )  # rows read alone (with their line numbers), or blocks numpy's parser read
    header: list[str] | None = None
    header_line: int = 0
    skipped: list[tuple[int, str]] = field(default_factory=list)
    motioncal: bool = False
    first: tuple[str | None, int] | None = None  # the first data row's delimiter and width

    def one(self, number: int) -> None:
        """Line `number` (from 1) alone."""
        line = parse_line(self.lines[number - 1])
        if line is None:
            return
        self.motioncal = self.motioncal or line.motioncal
        if line.numbers is not None:
            if self.first is None:
                text = self.lines[number - 1]
                self.first = (_delimiter(text), len(line.numbers))
                if line.names is not None:  # the first labelled row names the columns
                    self.header, self.header_line = line.names, 0
            if not self.pieces or isinstance(self.pieces[-1], np.ndarray):
                self.pieces.append([])
            rows = self.pieces[-1]
            assert isinstance(rows, list)
            rows.append((number, line.numbers))
        elif self.first is None and line.words is not None:
            self.header, self.header_line = line.words, number  # the last one before the data
            self.skipped.append((number, PREAMBLE))
        elif echo := motioncal_echo(self.lines[number - 1]):
            self.skipped.append((number, echo))
        else:
            self.skipped.append((number, NOT_A_ROW))

    def run(self, start: int, end: int) -> None:
        """Lines [start, end) whole by numpy's parser, else halved until the few lines it
        cannot read are read alone."""
        assert self.first is not None
        block = _plain_block(self.lines[start:end], *self.first)
        if block is not None:
            self.pieces.append(block)
        elif end - start > MIN_RUN_LINES:
            middle = (start + end) // 2
            self.run(start, middle)
            self.run(middle, end)
        else:
            for number in range(start + 1, end + 1):
                self.one(number)


def read_lines(
    lines: list[str], source: str, chunk: int = CHUNK_LINES, line_offset: int = 0
) -> Table:
    """Read a log's lines, skipping and counting whatever is not data.

    The preamble is read line by line; once the data starts, runs of `chunk` lines go to numpy's
    parser whole, and a run it cannot read as plain numbers is halved until the lines it cannot
    read (line noise, quotes, blank fields) are read alone. The table is the one reading every
    line alone (`chunk=0`) gives, a 1,000,000-line log ten times sooner. Lines are numbered
    from `line_offset` + 1, as a part of a longer log's are (`table_chunks`).
    """
    events = event_format(lines[:EVENT_LOG_LINES])
    if events is not None:
        return _read_events(lines, source, events)
    scan = _Scan(lines)
    position = 0
    while position < len(lines) and scan.first is None:
        position += 1
        scan.one(position)
    if scan.first is None:
        if not any(line.strip() for line in lines):  # a log that was never written to
            raise TableError(f"{source} is empty: record into it, or give the recording's file")
        raise TableError(f"{source}: no rows of numbers found; is this the right file?")
    # lines every one of which needs reading alone (MotionCal's `Raw:` prefix, CoolTerm's trailing
    # commas) would only cost numpy's parser a failed try per run: after two runs it read none
    # of, it tries again only every eighth run
    unread = 0
    for index, start in enumerate(range(position, len(lines), chunk or len(lines))):
        end = min(start + (chunk or len(lines)), len(lines))
        if not chunk or (unread >= 2 and index % 8):
            for number in range(start + 1, end + 1):
                scan.one(number)
            continue
        known = len(scan.pieces)
        scan.run(start, end)
        read = any(isinstance(piece, np.ndarray) for piece in scan.pieces[known:])
        unread = 0 if read else unread + 1
    pieces, skipped, first = scan.pieces, scan.skipped, scan.first
    header, header_line, motioncal = scan.header, scan.header_line, scan.motioncal
    listed = [row for piece in pieces if isinstance(piece, list) for row in piece]
    blocks = [piece for piece in pieces if isinstance(piece, np.ndarray)]
    widths = np.bincount(
        [len(values) for _, values in listed] + [first[1]],
        weights=[1.0] * len(listed) + [float(sum(len(b) for b in blocks))],
    )
    width = int(widths.argmax())
    if blocks and width != first[1]:  # most rows are not as wide as the first: every line alone
        return read_lines(lines, source, chunk=0, line_offset=line_offset)
    parts: list[NDArray[np.float64]] = []
    kept: list[tuple[int, list[float | None]]] = []
    for piece in pieces:
        if isinstance(piece, np.ndarray):
            parts.append(piece)
            continue
        rows = [(n, v) for n, v in piece if len(v) == width]
        skipped += [
            (n, f"{len(v)} values where the rows have {width}") for n, v in piece if len(v) != width
        ]
        kept += rows
        if rows:
            parts.append(np.array([[np.nan if v is None else v for v in r] for _, r in rows]))
    data = np.vstack(parts)
    blank = np.array(
        [not blocks and all(row[i] is None for _, row in kept) for i in range(width)], dtype=bool
    )
    data = data[:, ~blank]
    columns: tuple[str, ...] | None = None
    motioncal = motioncal and data.shape[1] == len(MOTIONCAL_COLUMNS)
    if motioncal:
        columns = MOTIONCAL_COLUMNS
    else:
        columns, skipped = _named(header, header_line, blank, skipped)
    missing = ~np.isfinite(data).all(axis=1)
    if missing.any():  # only rows read line by line can have them
        bad_lines = [
            n
            for n, row in kept
            if any(
                v is None or not np.isfinite(v) for v, keep in zip(row, ~blank, strict=True) if keep
            )
        ]
        raise BadSamplesError(
            f"{source}: {int(missing.sum())} row(s) have empty, NaN or infinite values (first at "
            f"line {bad_lines[0] + line_offset}): repair or remove them"
        )
    skipped = [(number + line_offset, why) for number, why in skipped]
    return Table(
        data=data,
        columns=columns,
        skipped=tuple(sorted(skipped)),
        source=source,
        counts_per_unit=dict(MOTIONCAL_COUNTS) if motioncal else {},
        units_from=MOTIONCAL_LINES if motioncal else "",
    )


def units_read_as(counts: Mapping[str, float], named: str) -> str:
    """What a format that fixes its units (`named`) was read as: its counts per unit."""
    told = " ".join(f"{sensor}={counts[sensor]:g}" for sensor in counts)
    return f"read {named} in their own counts per g, uT and dps ({told})"


def event_columns(parts: Sequence[str]) -> tuple[str, ...]:
    """The columns of an Adafruit example's sensors (ax, ay, az, ...) and the chip's values."""
    return tuple(name for part in parts for name in SENSOR_COLUMNS.get(part, (part,)))


def _read_events(lines: list[str], source: str, events: EventFormat) -> Table:
    """A log of an Adafruit example's event lines: a row a loop, of every sensor (and chip's
    value) its first loops hold (see `sketch_events`)."""
    parts = event_sensors(lines, events, final=True) or ()
    reader = EventRows(events, parts, marked(lines, events))
    rows: list[list[float]] = []
    skipped: list[tuple[int, str]] = []
    for number, text in enumerate(lines, start=1):
        read, passed = reader.feed(text, number)
        rows += read
        skipped += passed
    read, passed = reader.end()
    rows += read
    skipped += passed
    names = event_columns(parts)
    if not rows:
        raise TableError(
            f"{source}: no loop of the sketch's lines holds a number for each of "
            f"{', '.join(names)}; is the sensor connected?"
        )
    return Table(
        data=np.array(rows),
        columns=names,
        skipped=tuple(sorted(skipped)),
        source=source,
        counts_per_unit={s: EVENT_COUNTS_PER_UNIT[s] for s in parts if s in SENSOR_COLUMNS},
        events=events,
    )


def read_table(path: str | Path) -> Table:
    """Read a text table or a `.npy` array from `path`."""
    path = recording_file(path)
    if path.stat().st_size > MAX_TABLE_BYTES:
        raise TableError(f"{path}: larger than {MAX_TABLE_BYTES // 1024**3} GiB; split the file")
    return table_of_bytes(path.read_bytes(), str(path), path.suffix == ".npy")


def recording_file(path: str | Path) -> Path:
    """`path`, where it names a recording's regular file; else what it names instead."""
    path = Path(path)
    if path.is_dir():
        raise TableError(f"{path} is a folder; give the recording's file")
    if not path.exists():
        raise TableError(f"{path}: no such file; check the path")
    if not path.is_file():
        raise TableError(f"{path} is not a regular file; save the recording to a file first")
    return path


NPY_MAGIC = b"\x93NUMPY"  # how every .npy file begins


def table_of_bytes(content: bytes, source: str, npy: bool | None = None) -> Table:
    """A recording's bytes as a table: a `.npy` array where `npy` says so (None: where the
    bytes begin as one does, as a pipe's have no file name), else text."""
    if npy is None:
        npy = content.startswith(NPY_MAGIC)
    if not npy:
        return parse_table(decode_text(content), source=source)
    if not content.startswith(NPY_MAGIC):  # numpy's own error would call it pickled data
        raise TableError(
            f"{source}: named .npy, but not a NumPy array file (it lacks their header); save "
            "the array with numpy.save, or name a text recording .csv"
        )
    try:
        array = np.load(io.BytesIO(content), allow_pickle=False)
    except ValueError as error:
        raise TableError(
            f"{source}: not a whole, plain numeric .npy array ({error}); save it again with "
            "numpy.save"
        ) from error
    if array.ndim != 2 or not np.issubdtype(array.dtype, np.number):
        raise TableError(f"{source}: expected a numeric array of shape (n, 3), got {array.shape}")
    return Table(data=array.astype(np.float64), columns=None, source=source)


def decode_text(content: bytes) -> str:
    """UTF-8, or UTF-16 where a byte-order mark says so: Windows PowerShell's `>` and Notepad's
    "Unicode" save logs that way. Undecodable bytes become U+FFFD and their lines are skipped."""
    if content.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        return content.decode("utf-16", errors="replace")
    return content.decode("utf-8", errors="replace")


FORMAT_ROWS = 20_000  # rows made Python floats at once: a million rows' output costs its text


def format_rows(data: NDArray[np.float64], prefix: str = "") -> str:
    """CSV lines of numeric rows (each after `prefix`): whole-number columns as integers,
    others to 9 significant digits and at least DECIMALS_KEPT decimals, so a log's epoch time
    keeps its milliseconds. One format string per block: no per-value Python work."""
    if len(data) == 0:
        return ""
    pattern = prefix + ",".join(_column_format(column) for column in data.T) + "\n"
    return "".join(
        "".join([pattern % tuple(row) for row in data[start : start + FORMAT_ROWS].tolist()])
        for start in range(0, len(data), FORMAT_ROWS)
    )


def _column_format(column: NDArray[np.float64]) -> str:
    if np.all(np.mod(column, 1) == 0):
        return "%d"
    largest = float(np.max(np.abs(column)))
    integer_digits = int(np.floor(np.log10(largest))) + 1 if largest >= 1 else 0
    return f"%.{min(max(9, integer_digits + DECIMALS_KEPT), 17)}g"
