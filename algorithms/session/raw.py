"""A step's raw file: appended sample by sample as they arrive, read back whole or as it grows."""

import contextlib
import fcntl
import hashlib
import io
import os
import time
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, BinaryIO, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.session.errors import (
    HashMismatchError,
    MissingRawFileError,
    RawFileError,
    SessionError,
    StorageError,
    being_recorded_error,
    storage_error,
)
from tumblecal.algorithms.tables import format_rows

if TYPE_CHECKING:
    from tumblecal.algorithms.session.directory import Session

FSYNC_INTERVAL_S = 1.0


@dataclass(frozen=True, eq=False)
class RawTable:
    """A step's raw samples: column names, rows (n, k), and what was dropped on reading."""

    columns: tuple[str, ...]
    data: NDArray[np.float64]
    notes: tuple[str, ...] = ()
    end: int = 0  # the bytes of whole lines read: where rows appended since would begin

    def has(self, *names: str) -> bool:
        return all(name in self.columns for name in names)

    def get(self, *names: str) -> NDArray[np.float64]:
        """Columns by name, (n, len(names))."""
        missing = [name for name in names if name not in self.columns]
        if missing:
            raise RawFileError(f"the raw file has no column {', '.join(missing)}")
        return self.data[:, [self.columns.index(name) for name in names]]


def whole_lines(data: bytes) -> bytes:
    """`data` up to the end of its last complete line: a crash or a writer still at work may
    leave the last one half written."""
    return data[: data.rfind(b"\n") + 1]


def is_row(line: str, width: int) -> bool:
    """Whether a raw file's line is a row of `width` finite numbers."""
    values = line.split(",")
    try:
        parsed = [float(v) for v in values]
    except ValueError:
        return False
    return len(parsed) == width and bool(np.isfinite(parsed).all())


def _parse_rows(body: str, width: int, path: Path, first_line: int = 2) -> NDArray[np.float64]:
    """Rows of numbers, the first on line `first_line` of the file; a row that is not (a
    partial line, an edit) names its line."""
    if not body.strip():
        return np.zeros((0, width))
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2, dtype=np.float64)
    except ValueError:
        data = None
    if data is not None and data.shape[1] == width and np.isfinite(data).all():
        return data
    for number, line in enumerate(body.splitlines(), start=first_line):
        if not is_row(line, width):
            raise RawFileError(
                f"{path}:{number}: not a row of {width} numbers ({line[:40]!r}); repair or "
                f"remove that line (the {number - 2} rows before it are intact)"
            )
    raise RawFileError(f"{path}: could not be read as rows of {width} numbers")


def read_raw_file(path: Path, complete: bool, sha256: str | None) -> RawTable:
    """A raw file's rows; a complete one's hash is checked against `sha256`, a malformed row
    names its line. The last line of an incomplete file may be cut short by a crash: it is
    dropped, and said."""
    try:
        content = path.read_bytes()
    except FileNotFoundError:
        raise MissingRawFileError(
            f"{path}: the raw file is missing; restore it from a copy"
        ) from None
    text = content.decode("utf-8", errors="replace")
    header, _, body = text.partition("\n")
    columns = tuple(name.strip() for name in header.split(","))
    notes: list[str] = []
    end = len(content)
    if body and not body.endswith("\n"):
        end = len(whole_lines(content))
        cut = body.count("\n") + 2
        if complete:
            raise RawFileError(
                f"{path}:{cut}: the last line is cut short (the {cut - 2} rows before it are "
                "intact); restore the file from a copy"
            )
        notes.append(f"{path.name}: line {cut} was cut short by an interrupted capture")
        body = body[: body.rfind("\n") + 1]
    data = _parse_rows(body, len(columns), path)
    if complete and sha256:
        digest = hashlib.sha256(content).hexdigest()
        if digest != sha256:
            raise HashMismatchError(
                f"{path}: sha256 {digest[:12]}... does not match the manifest's "
                f"{sha256[:12]}...: the file changed after capture; restore it"
            )
    return RawTable(columns=columns, data=data, notes=tuple(notes), end=end)


@dataclass(eq=False)
class RawTail:
    """The rows another process appends to a raw file, read as they arrive: whole lines only,
    since the last may be half written."""

    path: Path
    width: int
    offset: int  # bytes read, up to the end of a whole line
    rows: int  # rows read, to name a bad line by its number

    def read(self) -> NDArray[np.float64]:
        """The rows appended since the last read, (n, width)."""
        try:
            with self.path.open("rb") as file:
                file.seek(self.offset)
                chunk = file.read()
        except FileNotFoundError:
            raise SessionError(f"{self.path}: the raw file is missing") from None
        whole = whole_lines(chunk)
        text = whole.decode("utf-8", errors="replace")
        data = _parse_rows(text, self.width, self.path, first_line=self.rows + 2)
        self.offset += len(whole)
        self.rows += len(data)
        return data


class RawWriter:
    """Appends a step's samples to its raw file, flushed as they arrive.

    Every `append` reaches the operating system before it returns, so a killed process loses
    nothing written; an fsync at most every FSYNC_INTERVAL_S also covers a power cut.
    """

    def __init__(
        self,
        session: "Session",
        step: str,
        columns: tuple[str, ...],
        kept: NDArray[np.float64] | None = None,
    ) -> None:
        """A new raw file, or with `kept` (the rows `read_raw` gave) the existing one continued
        after them: a cut-short last line is truncated away, the hash covers every row."""
        self.session = session
        self.step = step
        self.columns = columns
        self._digest = hashlib.sha256()
        self._last_sync = time.monotonic()
        self._failed = False  # the disk refused a write: what reached it stays, as after a crash
        path = self.path = session.raw_path(step)
        self._handle: BinaryIO
        self.added = 0  # rows this writer appended
        self._resumed_at = None if kept is None else len(kept)
        if kept is None:
            self.samples, self.last_row = 0, None
            self._handle = open(path, "xb")  # noqa: SIM115 - closed by close()
            self._hold(session)
            self._write((",".join(columns) + "\n").encode())
            return
        self.samples = len(kept)
        self.last_row = kept[-1] if len(kept) else None
        self._handle = open(path, "r+b")  # noqa: SIM115 - closed by close()
        self._hold(session)
        content = self._handle.read()
        whole = whole_lines(content)
        self._handle.seek(len(whole))
        self._handle.truncate()
        self._digest.update(whole)

    def _hold(self, session: "Session") -> None:
        """Lock the raw file while it is written: other processes see it being recorded."""
        try:
            fcntl.flock(self._handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._handle.close()
            raise being_recorded_error(session.id, self.step) from None

    def _write(self, data: bytes) -> None:
        try:
            self._handle.write(data)
            self._handle.flush()
            if time.monotonic() - self._last_sync >= FSYNC_INTERVAL_S:
                os.fsync(self._handle.fileno())
                self._last_sync = time.monotonic()
        except OSError as error:
            self._failed = True
            raise storage_error(self.path, error) from error
        self._digest.update(data)

    def append(self, row: ArrayLike) -> None:
        """One sample: a row of len(columns) numbers."""
        self.append_block(np.asarray(row, dtype=np.float64)[None, :])

    def append_block(self, rows: ArrayLike) -> None:
        """A block of samples (n, len(columns))."""
        block = np.asarray(rows, dtype=np.float64)
        if block.ndim != 2 or block.shape[1] != len(self.columns):
            raise SessionError(
                f"{self.step}: rows need {len(self.columns)} values ({','.join(self.columns)}), "
                f"got shape {block.shape}"
            )
        if self._resumed_at is not None and not self.added and len(block):
            with self.session.changing():
                record = self.session.steps[self.step]
                join = "added_at_rows" if record.get("status") == "complete" else "resumed_at_rows"
                record.setdefault("options", {}).setdefault(join, []).append(self._resumed_at)
                # the hash is of the rows before: a crash from here on leaves a capture to
                # resume, its close a new hash
                record.update(status="incomplete", sha256=None)
        self._write(format_rows(block).encode())
        self.samples += len(block)
        self.added += len(block)

    def close(self, complete: bool = True) -> None:
        """Finish the step: sync the file, record its count and, if complete, its sha256."""
        if self._handle.closed:
            return
        if self._resumed_at is not None and not self.added:
            complete = False  # nothing came to finish it: still the interrupted capture
        if self._failed:  # the rows on disk are read as a crash's are; the manifest if it fits
            with contextlib.suppress(OSError):
                self._handle.close()  # its unwritten rest cannot reach the disk either
            with open(self.path, "rb") as handle:  # the whole rows that did reach it
                self.samples = max(0, handle.read().count(b"\n") - 1)
            with contextlib.suppress(StorageError), self.session.changing():
                self.session.steps[self.step]["samples"] = self.samples
            return
        try:
            os.fsync(self._handle.fileno())
            with self.session.changing():  # recorded while the file is still held
                record = self.session.steps[self.step]
                record["samples"] = self.samples
                if complete:
                    record["status"] = "complete"
                    record["sha256"] = self._digest.hexdigest()
        finally:
            self._handle.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close(complete=kind is None)
