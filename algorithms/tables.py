"""Reading numeric tables from the logs people actually have.

CSV with or without a header, CoolTerm and PuTTY captures (a preamble, quoted numbers, blank
columns), MotionCal's `Raw:` lines, and `.npy` arrays. Lines that are not data are skipped and
counted, with the line number of each, so nothing is dropped silently.
"""

import codecs
import csv
import io
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.errors import BadSamplesError, CalibrationError

MOTIONCAL_COLUMNS = ("ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz")
SENSOR_COLUMNS = {
    "accel": ("ax", "ay", "az"),
    "mag": ("mx", "my", "mz"),
    "gyro": ("gx", "gy", "gz"),
}
TIME_COLUMNS = {"t_s": 1.0, "time_s": 1.0, "t": 1.0, "time": 1.0, "t_ms": 1e-3, "time_ms": 1e-3}
MAX_TABLE_BYTES = 2 * 1024**3
PLAIN_PREAMBLE_LINES = 100  # a plain log's data starts within its first lines
_RAW_PREFIX = re.compile(r"^\s*Raw:\s*", re.IGNORECASE)


class TableError(CalibrationError):
    """A file that holds no usable table."""


@dataclass(frozen=True, eq=False)
class Table:
    """Numeric rows (n, k), their column names where a header gave them, and skipped lines."""

    data: NDArray[np.float64]
    columns: tuple[str, ...] | None
    skipped: tuple[tuple[int, str], ...] = field(default=())
    source: str = ""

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
        """Three columns (n, 3): by `spec` ("0,1,2" or "mx,my,mz"), else the sensor's names,
        else the first three columns."""
        if spec:
            indices = [self.column(part) for part in spec.split(",")]
            if len(indices) != 3:
                raise TableError(
                    f"--columns {spec} names {len(indices)} column(s), where a sensor has three: "
                    "give e.g. 0,1,2 or mx,my,mz"
                )
        elif sensor and self.columns and all(c in self.columns for c in SENSOR_COLUMNS[sensor]):
            indices = [self.columns.index(c) for c in SENSOR_COLUMNS[sensor]]
        elif sensor and self.columns and self._other_sensors(sensor):
            # the header says whose columns these are: another sensor's are never taken for these
            raise TableError(
                f"{self.source}: the columns are {', '.join(self.columns)}, with no "
                f"{', '.join(SENSOR_COLUMNS[sensor])}: check --sensor, or pick the columns "
                "with --columns"
            )
        else:
            names = self.columns or ()
            indices = [
                i
                for i in range(self.data.shape[1])
                if i >= len(names) or names[i] not in TIME_COLUMNS
            ][:3]
            if len(indices) < 3:
                raise TableError(
                    f"{self.source}: {len(indices)} data column(s), where a sensor has three; "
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


def _fields(line: str) -> list[str]:
    if "," in line:
        delimiter = ","
    elif ";" in line:
        delimiter = ";"
    elif "\t" in line:
        delimiter = "\t"
    else:
        return line.split()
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


def plain_table(lines: list[str], source: str) -> Table | None:
    """A preamble, then rows of plain numbers alike, as loggers and `simulate` write them, read
    by numpy's C parser: ten times faster than line by line on a long recording. None where a
    data line needs the tolerant reader (quotes, blank fields, line noise, NaN, `Raw:` lines);
    that reader then reads the whole text, so the result does not depend on which one did."""
    header, header_line = None, 0
    skipped: list[tuple[int, str]] = []
    for number, raw_line in enumerate(lines[:PLAIN_PREAMBLE_LINES], start=1):
        line = parse_line(raw_line)
        if line is None:
            continue
        if line.numbers is not None:
            break
        if line.words is not None:
            header, header_line = line.words, number
            skipped.append((number, "header or preamble"))
        else:
            skipped.append((number, "not a row of numbers"))
    else:
        return None
    if line.motioncal or None in line.numbers:
        return None
    first = raw_line.strip()
    delimiter = next((d for d in ",;\t" if d in first), None)
    try:
        data = np.loadtxt(lines[number - 1 :], delimiter=delimiter, comments=None, ndmin=2)
    except ValueError:
        return None
    if data.shape[1] != len(line.numbers) or not np.isfinite(data).all():
        return None
    columns, skipped = _named(header, header_line, np.zeros(data.shape[1], dtype=bool), skipped)
    return Table(data=data, columns=columns, skipped=tuple(skipped), source=source)


def parse_table(text: str, source: str = "input") -> Table:
    """Parse text into a Table; see the module docstring for what is tolerated."""
    lines = text.splitlines()
    return plain_table(lines, source) or tolerant_table(lines, source)


def tolerant_table(lines: list[str], source: str) -> Table:
    """Read line by line, skipping and counting whatever is not data."""
    rows: list[tuple[int, list[float | None]]] = []
    header: list[str] | None = None
    header_line = 0
    skipped: list[tuple[int, str]] = []
    motioncal = False
    for number, raw_line in enumerate(lines, start=1):
        line = parse_line(raw_line)
        if line is None:
            continue
        motioncal = motioncal or line.motioncal
        if line.numbers is not None:
            rows.append((number, line.numbers))
        elif not rows and line.words is not None:
            header, header_line = line.words, number  # the last word-only line before the data
            skipped.append((number, "header or preamble"))
        else:
            skipped.append((number, "not a row of numbers"))
    if not rows:
        raise TableError(f"{source}: no rows of numbers found; is this the right file?")
    widths = np.array([len(values) for _, values in rows])
    width = int(np.bincount(widths).argmax())
    kept: list[list[float | None]] = []
    for number, row in rows:
        if len(row) != width:
            skipped.append((number, f"{len(row)} values where the rows have {width}"))
        else:
            kept.append(row)
    data = np.array([[np.nan if v is None else v for v in row] for row in kept])
    blank = np.array([all(row[i] is None for row in kept) for i in range(width)])
    data = data[:, ~blank]
    columns: tuple[str, ...] | None = None
    if motioncal and data.shape[1] == len(MOTIONCAL_COLUMNS):
        columns = MOTIONCAL_COLUMNS
    else:
        columns, skipped = _named(header, header_line, blank, skipped)
    missing = np.isnan(data).any(axis=1)
    if missing.any():
        bad_lines = [
            n
            for (n, v), bad in zip(
                ((n, v) for n, v in rows if len(v) == width), missing, strict=True
            )
            if bad
        ]
        raise BadSamplesError(
            f"{source}: {int(missing.sum())} row(s) have empty or NaN values (first at line "
            f"{bad_lines[0]}): repair or remove them"
        )
    return Table(data=data, columns=columns, skipped=tuple(sorted(skipped)), source=source)


def read_table(path: str | Path) -> Table:
    """Read a text table or a `.npy` array from `path`."""
    path = Path(path)
    if path.is_dir():
        raise TableError(f"{path} is a folder; give the recording's file")
    if not path.exists():
        raise TableError(f"{path}: no such file; check the path")
    if not path.is_file():
        raise TableError(f"{path} is not a regular file; save the recording to a file first")
    if path.stat().st_size > MAX_TABLE_BYTES:
        raise TableError(f"{path}: larger than {MAX_TABLE_BYTES // 1024**3} GiB; split the file")
    if path.suffix == ".npy":
        try:
            array = np.load(path, allow_pickle=False)
        except ValueError as error:
            raise TableError(f"{path}: not a plain numeric .npy array ({error})") from error
        if array.ndim != 2 or not np.issubdtype(array.dtype, np.number):
            raise TableError(f"{path}: expected a numeric array of shape (n, 3), got {array.shape}")
        return Table(data=array.astype(np.float64), columns=None, source=str(path))
    return parse_table(decode_text(path.read_bytes()), source=str(path))


def decode_text(content: bytes) -> str:
    """UTF-8, or UTF-16 where a byte-order mark says so: Windows PowerShell's `>` and Notepad's
    "Unicode" save logs that way. Undecodable bytes become U+FFFD and their lines are skipped."""
    if content.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        return content.decode("utf-16", errors="replace")
    return content.decode("utf-8", errors="replace")


def format_rows(data: NDArray[np.float64], prefix: str = "") -> str:
    """CSV lines of numeric rows (each after `prefix`): whole-number columns as integers,
    others to 9 significant digits. One format string per block: no per-value Python work."""
    if len(data) == 0:
        return ""
    whole = [bool(np.all(np.mod(column, 1) == 0)) for column in data.T]
    pattern = prefix + ",".join("%d" if is_whole else "%.9g" for is_whole in whole)
    return "\n".join([pattern % tuple(row) for row in data.tolist()]) + "\n"
