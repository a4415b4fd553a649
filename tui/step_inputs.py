"""Foreign log files turned into a step's raw table (the session layout of `algorithms.steps`).

`tumblecal fit STEP FILES` fits the table this builds; `tumblecal import` stores it in a session;
so a file fits the same way whether or not it went through a session first.
"""

import os
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.session.names import check_step
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.sketch_events import event_units_said
from tumblecal.algorithms.steps import SENSOR_COLUMNS, STEP_SENSOR
from tumblecal.algorithms.table_chunks import table_chunks
from tumblecal.algorithms.tables import (
    MAX_TABLE_BYTES,
    NPY_MAGIC,
    PLANE_COLUMNS,
    Table,
    read_table,
    recording_file,
    table_of_bytes,
    units_read_as,
)
from tumblecal.tui.line_chunks import READ_BYTES, line_chunks

TIME_UNITS = {"s": 1.0, "ms": 1e-3}
STDIN = "-"  # a recording's name for standard input: `ssh robot cat imu.log | tumblecal fit ... -`
STDIN_NAME = "stdin"


class _StandardInput:
    """Standard input, which holds one recording and can be read once."""

    taken = False

    def take(self) -> BinaryIO:
        """The stream, the once it may be read."""
        if self.taken:
            raise CalibrationError(
                f"{STDIN} (standard input) is given twice, and it holds one recording: save the "
                "others to files"
            )
        self.taken = True
        if sys.stdin is None:
            raise CalibrationError(f"there is no standard input to read {STDIN} from: give a file")
        if sys.stdin.isatty():
            print(
                "reading the recording from standard input: paste it, then Ctrl-D",
                file=sys.stderr,
            )
        return sys.stdin.buffer

    @staticmethod
    def came(content: bytes) -> bytes:
        """`content`, the first bytes read, where any came."""
        if not content:
            raise CalibrationError(
                f"{STDIN_NAME}: nothing came on standard input; pipe the recording in "
                "(cat imu.log | tumblecal ...), or give its file"
            )
        return content

    def read(self) -> bytes:
        content = self.take().read(MAX_TABLE_BYTES + 1)
        if len(content) > MAX_TABLE_BYTES:
            raise CalibrationError(
                f"{STDIN_NAME}: larger than {MAX_TABLE_BYTES // 1024**3} GiB; split the recording"
            )
        return self.came(content)


_STANDARD_INPUT = _StandardInput()  # one per process, as the process has one stdin


def read_recording(path: Path) -> Table:
    """A recording's table from its file, or from standard input for `-`."""
    if str(path) == STDIN:
        return table_of_bytes(_STANDARD_INPUT.read(), STDIN_NAME)
    return read_table(path)


def recording_tables(path: Path) -> Iterator[Table]:
    """A recording's table a chunk of lines at a time (`table_chunks`), from its file or from
    standard input for `-`, where it arrives as it is written; a `.npy` array whole."""
    if str(path) != STDIN:
        path = recording_file(path)
        if path.suffix == ".npy":
            yield read_table(path)
            return
        with open(path, "rb") as handle:
            yield from table_chunks(line_chunks(handle, str(path)), str(path))
        return
    stream = _STANDARD_INPUT.take()
    head = _STANDARD_INPUT.came(os.read(stream.fileno(), READ_BYTES))
    if head.startswith(NPY_MAGIC):
        yield table_of_bytes(head + stream.read(), STDIN_NAME, npy=True)
        return
    yield from table_chunks(line_chunks(stream, STDIN_NAME, head), STDIN_NAME)


def recording_name(path: Path, short: bool = False) -> str:
    """How a message names a recording: its path (`short`: its file name), or stdin."""
    if str(path) == STDIN:
        return STDIN_NAME
    return path.name if short else str(path)


@dataclass(frozen=True)
class TimeSpec:
    """Where a file's times come from: a named column, a given column and unit, or a rate."""

    column: str | None = None
    unit: str | None = None
    rate_hz: float | None = None


@dataclass(frozen=True, eq=False)
class StepInput:
    """A step's raw table built from files, and the files it came from (for skipped lines)."""

    step: str
    sensor: str
    table: RawTable
    sources: tuple[Table, ...]
    rate_hz: float | None

    @property
    def counts_per_unit(self) -> dict[str, float]:
        """What one g, uT or dps reads as, of the step's sensors, where its files' format says."""
        sensors = self.sensor.split("+")
        return {
            sensor: counts
            for source in self.sources
            for sensor, counts in source.counts_per_unit.items()
            if sensor in sensors
        }

    def units_said(self, again: str, taken: Mapping[str, float] | None = None) -> str | None:
        """What the values were read as, where its files' format implied their units (`taken`:
        those of them that were not given), if it did."""
        events = next((source.events for source in self.sources if source.events), None)
        counts = self.counts_per_unit if taken is None else taken
        if not counts:
            return None
        if events is not None:
            return event_units_said(counts, events, again)
        named = next((source.units_from for source in self.sources if source.units_from), None)
        return None if named is None else units_read_as(counts, named)

    def skipped_warnings(self) -> list[str]:
        """A line a file: how many of its lines were skipped, and why, by reason."""
        warnings = []
        for source in self.sources:
            if source.skipped:
                reasons: dict[str, list[int]] = {}
                for line, reason in source.skipped:
                    reasons.setdefault(reason, []).append(line)
                said = [
                    f"first: line {lines[0]}, {reason}"
                    if len(reasons) == 1
                    else f"{len(lines)} from line {lines[0]}: {reason}"
                    for reason, lines in reasons.items()
                ]
                warnings.append(
                    f"skipped {len(source.skipped)} line(s) of {source.source} ({'; '.join(said)})"
                )
        return warnings


def step_sensor(step: str, sensor: str | None) -> str:
    """The sensor a step records; tumbles need --sensor, other steps know theirs."""
    check_step(step)
    implied = STEP_SENSOR.get(step)
    if implied is None:
        if sensor not in ("accel", "mag"):
            raise CalibrationError(f"{step} needs --sensor accel or --sensor mag")
        return sensor
    if sensor is not None and sensor != implied and implied != "xy":
        raise CalibrationError(f"{step} records the {implied}, not the {sensor}")
    return implied


def one_axis(table: Table) -> bool:
    """A file of one axis's rates: a column alone, or beside a constant (the course's GyroX.csv
    is `rate, 0`)."""
    columns = table.data.shape[1]
    return columns == 1 or (columns == 2 and bool(np.all(table.data[:, 1] == table.data[0, 1])))


def axis_columns(files: Sequence[Path]) -> tuple[str, ...]:
    """The gyro columns of one-axis files: by the axis their names end in (GyroY.csv: gy) when
    each names its own, else x, y, z in the order given."""
    axes = [path.stem[-1:].lower() for path in files]
    if set(axes) <= set("xyz") and len(set(axes)) == len(axes):
        return tuple(f"g{axis}" for axis in axes)
    return SENSOR_COLUMNS["gyro"][: len(files)]


def file_times(table: Table, spec: TimeSpec, rows: int) -> NDArray[np.float64] | None:
    """Seconds per row: --time-column, a t_s/t_ms column, the 4th of four unnamed columns in
    ms (as the course logs), or --rate; None when there is nothing to go by. A --rate beside
    a file's own times is refused: one of the two would be ignored."""
    own, which = _own_times(table, spec)
    if own is not None and spec.rate_hz:
        raise CalibrationError(
            f"--rate {spec.rate_hz:g}: {table.source} gives its own times ({which}), which the "
            "fit goes by: leave --rate out"
        )
    if own is not None:
        return own
    if spec.rate_hz:
        return np.arange(rows) / spec.rate_hz
    return None


def _own_times(table: Table, spec: TimeSpec) -> tuple[NDArray[np.float64] | None, str]:
    """A file's times in seconds, and where they come from."""
    if spec.column:
        times = table.data[:, table.column(spec.column)] * TIME_UNITS[spec.unit or "s"]
        return times, f"--time-column {spec.column}"
    named = table.times_s()
    if named is not None:
        return named, "its time column"
    if table.data.shape[1] == 4 and table.columns is None:
        return table.data[:, 3] * TIME_UNITS[spec.unit or "ms"], "its 4th column, in ms"
    return None, ""


def _with_time(
    names: Sequence[str], values: NDArray[np.float64], times: NDArray[np.float64] | None
) -> RawTable:
    if times is None:
        return RawTable(tuple(names), values)
    return RawTable(("t_s", *names), np.column_stack([times, values]))


def load_step(
    step: str,
    files: Sequence[Path],
    sensor: str | None = None,
    columns: str | None = None,
    time: TimeSpec | None = None,
) -> StepInput:
    """Read `files` as `step` recorded them (see `algorithms.steps` for the layouts)."""
    sensor = step_sensor(step, sensor)
    spec = time or TimeSpec()
    tables = tuple(read_recording(path) for path in files)
    if not tables:
        raise CalibrationError(f"{step} needs at least one file")
    if step == "ellipse2d":
        points = RawTable(PLANE_COLUMNS, tables[0].select(columns, sensor))
        return StepInput(step, sensor, points, tables, None)
    if step == "six-position" and len(tables) == 3 and all(t.data.shape[1] == 2 for t in tables):
        rows = [
            np.column_stack([np.full(len(t.data), axis), t.data[:, :2]])
            for axis, t in enumerate(tables)
        ]
        raw = RawTable(("axis", "reading", "expected"), np.vstack(rows))
        return StepInput(step, sensor, raw, tables, None)
    if step in ("gyro-bias", "gyro-drift") and all(map(one_axis, tables)):
        if len(tables) > 3:
            raise CalibrationError(f"{step} takes a file per axis, at most 3, got {len(tables)}")
        n = min(len(t.data) for t in tables)
        names = axis_columns(files)
        rates = np.column_stack([t.data[:n, 0] for t in tables])
        times = np.arange(n) / spec.rate_hz if spec.rate_hz else None
        return StepInput(step, sensor, _with_time(names, rates, times), tables, spec.rate_hz)
    if len(tables) > 1 and step not in ("minmax", "gyro-bias", "gyro-scale"):
        raise CalibrationError(f"{step} takes one file, got {len(tables)}")
    parts = []
    for number, table in enumerate(tables, start=1):
        values = table.select(columns, sensor)
        times = file_times(table, spec, len(values))
        part = _with_time(SENSOR_COLUMNS[sensor], values, times)
        if step == "gyro-scale":
            part = RawTable(
                (*part.columns, "turn"), np.column_stack([part.data, np.full(len(values), number)])
            )
        parts.append(part)
    if len({p.columns for p in parts}) > 1:
        raise CalibrationError(f"the files of {step} differ in layout: give them all times or none")
    raw = RawTable(parts[0].columns, np.vstack([p.data for p in parts]))
    return StepInput(step, sensor, raw, tables, _rate(parts[0], spec))


def load_tumble(
    step: str, files: Sequence[Path], time: TimeSpec | None = None, fields: bool = True
) -> StepInput:
    """A tumble file whose header names several sensors' columns (`t_s,ax,...,mz` as `simulate
    tumble` writes, MotionCal's `Raw:` lines): every sensor it names, as a session step holds
    them. Its `sensor` is the names joined by "+" ("accel+mag"). With `fields`, one that names
    neither the accelerometer nor the magnetometer is refused; without, the caller says what
    its own fit needs."""
    if len(files) != 1:
        raise CalibrationError(f"{step} takes one file, got {len(files)}")
    (table,) = tables = (read_recording(files[0]),)
    sensors = [
        sensor
        for sensor, names in SENSOR_COLUMNS.items()
        if table.columns and all(name in table.columns for name in names)
    ]
    if fields and not set(sensors) & {"accel", "mag"}:
        raise CalibrationError(
            f"{recording_name(files[0])} names no ax,ay,az or mx,my,mz columns: say whose three "
            "columns these are with --sensor accel or --sensor mag"
        )
    names = [name for sensor in sensors for name in SENSOR_COLUMNS[sensor]]
    values = table.data[:, [table.column(name) for name in names]]
    raw = _with_time(names, values, file_times(table, time or TimeSpec(), len(values)))
    return StepInput(step, "+".join(sensors), raw, tables, _rate(raw, time or TimeSpec()))


def load_side_by_side(
    step: str, files: Sequence[Path], sensors: Sequence[str], time: TimeSpec | None = None
) -> StepInput:
    """One tumble's sensors logged to a file each (`icm_acc.csv icm_mag.csv --sensor
    accel,mag`): row k of every file is the same moment, so the rows are joined side by side,
    as a capture records them, and the dip between gravity and field can be checked."""
    if len(files) != len(sensors):
        raise CalibrationError(
            f"--sensor {','.join(sensors)} names {len(sensors)} sensor(s) for {len(files)} "
            "file(s): name one sensor per file, in their order"
        )
    if len(set(sensors)) < len(sensors):
        raise CalibrationError(f"--sensor {','.join(sensors)} names a sensor twice: one file each")
    tables = tuple(read_recording(path) for path in files)
    lengths = {len(t.data) for t in tables}
    if len(lengths) > 1:
        raise CalibrationError(
            "the files hold "
            + " and ".join(
                f"{len(t.data)} rows ({recording_name(path, short=True)})"
                for t, path in zip(tables, files, strict=True)
            )
            + ": the sensors of one tumble give a row each per moment; a tumble recorded apart "
            "goes into a session of its own"
        )
    spec = time or TimeSpec()
    times_of = [
        (path, file_times(table, spec, len(table.data)))
        for path, table in zip(files, tables, strict=True)
    ]
    timed = [(path, times) for path, times in times_of if times is not None]
    for path, times in timed[1:]:
        if not np.allclose(times, timed[0][1], rtol=0, atol=1e-3):
            raise CalibrationError(
                f"{recording_name(path, short=True)}'s times are not "
                f"{recording_name(timed[0][0], short=True)}'s: the rows of one tumble's "
                "sensors are of the same moments; a tumble recorded apart goes into a session of "
                "its own"
            )
    names = [name for sensor in sensors for name in SENSOR_COLUMNS[sensor]]
    values = np.column_stack(
        [t.select(None, sensor) for t, sensor in zip(tables, sensors, strict=True)]
    )
    raw = _with_time(names, values, timed[0][1] if timed else None)
    return StepInput(step, "+".join(sensors), raw, tables, _rate(raw, spec))


def _rate(raw: RawTable, spec: TimeSpec) -> float | None:
    """The median sample rate of a `t_s` column, else the one given."""
    if "t_s" not in raw.columns or len(raw.data) < 2:
        return spec.rate_hz
    steps_s = np.diff(raw.data[:, 0])
    steps_s = steps_s[steps_s > 0]
    return float(1 / np.median(steps_s)) if len(steps_s) else spec.rate_hz
