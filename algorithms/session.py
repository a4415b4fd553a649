"""Session directories: the one home of session file I/O (format version 1).

    <sessions dir>/<id>/
      session.json                 the manifest (written atomically)
      raw/<step>.csv               samples, appended and flushed as they arrive
      fits/<NNNN>/<step>.json      fit revisions 0001, 0002, ...: never overwritten
      fits/<NNNN>/residuals/<step>-train.csv, <step>-validation.csv
      calibration.json             the newest combined calibration (written atomically)

A process killed mid-capture leaves the step `incomplete` with every flushed row intact; a step
that completes records the sha256 of its raw file, checked on every read. Nothing here unpickles.

Several processes may record into one session at once (a capture in each SSH tab, the app beside
a script): the manifest is re-read and written back under a lock on the session's folder, and a
step being recorded holds a lock on its raw file, so no process drops another's step or writes
into it. Both are `flock` locks, which the OS releases when a process dies.
"""

import contextlib
import errno
import fcntl
import hashlib
import io
import json
import os
import re
import secrets
import shutil
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from functools import cache
from importlib import metadata, resources
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO, Self

import numpy as np
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match
from numpy.typing import ArrayLike, NDArray

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.tables import format_rows

SESSION_FORMAT = "tumblecal-session"
FORMAT_VERSION = 1
MAX_MANIFEST_BYTES = 1024 * 1024
STEPS = (
    "ellipse2d",
    "six-position",
    "minmax",
    "gyro-bias",
    "gyro-drift",
    "gyro-scale",
    "tumble",
    "tumble-validation",
)
SIDE_CODES = ("+x", "-x", "+y", "-y", "+z", "-z")  # the six-position `side` column: 1..6, 0 moving
FSYNC_INTERVAL_S = 1.0
SAME_SECOND_TRIES = 60
_LABEL = r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}"
_SESSION_ID = re.compile(r"\d{8}T\d{6}Z(-" + _LABEL + r")?")
_REVISION = re.compile(r"\d{4}")
SUMS_FILE = "SHA256SUMS"  # in each revision: its files' sha256, as `sha256sum` writes them
_SUMS_NAME = re.compile(r"(residuals/)?[a-z0-9-]+\.(json|csv)")


class SessionError(CalibrationError):
    """A session that cannot be read or written as asked."""


class UnsafeSessionIdError(SessionError):
    """A session id or label with characters that could leave the sessions directory."""


class ManifestError(SessionError):
    """A session.json that is not a valid manifest."""


class FormatVersionError(ManifestError):
    """A file written by a newer tumblecal."""


class UnknownStepError(SessionError):
    """A step name tumblecal does not know."""


class RawFileError(SessionError):
    """A raw file with a row that is not data."""


class HashMismatchError(SessionError):
    """A completed raw file that changed after capture."""


class StorageError(SessionError):
    """The disk refused a write: full, read-only, or gone."""


class BeingRecordedError(SessionError):
    """A step another process is recording right now."""


def storage_error(path: Path, error: OSError) -> StorageError:
    if error.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        advice = "free space on its disk, or use another sessions folder"
    elif error.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        advice = "it may not be written here: use another sessions folder"
    else:
        advice = "check the disk, or use another sessions folder"
    return StorageError(f"{path}: cannot be written ({error.strerror}): {advice}")


def tool_version() -> str:
    try:
        return metadata.version("tumblecal")
    except metadata.PackageNotFoundError:
        return "unknown"


def utc_now() -> datetime:
    return datetime.now(UTC)


def iso_utc(moment: datetime) -> str:
    return moment.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def new_session_id(label: str = "", now: datetime | None = None) -> str:
    """`20261213T101500Z-label`: UTC time, then a label of safe characters."""
    stamp = (now or utc_now()).astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
    if label and not re.fullmatch(_LABEL, label):
        raise UnsafeSessionIdError(
            f"label {label!r} is not allowed: use up to 64 letters, digits, '.', '_' or '-', "
            "starting with a letter or digit"
        )
    return f"{stamp}-{label}" if label else stamp


def check_session_id(session_id: str) -> str:
    """Return the id if it is safe (UTC stamp plus optional label), else raise."""
    if not _SESSION_ID.fullmatch(session_id):
        raise UnsafeSessionIdError(
            f"{session_id!r} is not a session id: ids look like 20261213T101500Z-label (letters, "
            "digits, '.', '_' and '-' only)"
        )
    return session_id


def check_step(step: str) -> str:
    if step not in STEPS:
        raise UnknownStepError(f"unknown step {step!r}: use one of {', '.join(STEPS)}")
    return step


def column_unit(column: str) -> str:
    """The unit of a raw column in the session layout, for the manifest."""
    if column == "t_s":
        return "s"
    if column in ("side", "turn", "axis"):
        return "index"
    if column[:1] in "amg" and column[1:] in ("x", "y", "z"):
        return "counts"
    return {"temp": "degC", "calib_stat": "bits"}.get(column, "input")


SENSOR_STEPS = STEPS[1:]  # what the calibration is made of; the 2D ellipse is simulated points
# what tells one source from another: a port may be renamed, a replay names its origin step
SOURCE_IDENTITY = ("driver", "chip_ids", "chip_id", "seed", "counts_per_unit", "reference")


def same_source(device: Mapping[str, Any], other: Mapping[str, Any]) -> bool:
    """Whether two device records are one sensor as far as a calibration is concerned: the same
    driver and chip, read in the same units (the port it sits on may change)."""
    return all(device.get(key) == other.get(key) for key in SOURCE_IDENTITY)


def being_recorded_error(session_id: str, step: str) -> BeingRecordedError:
    return BeingRecordedError(
        f"{step} in {session_id} is being recorded by another tumblecal right now: let that "
        "capture end (or stop it), or record into another session"
    )


def checked_raw_path(session_path: Path, relative: str, step: str) -> Path:
    """A step's raw file, refusing a manifest that points outside the session's raw/."""
    candidate = Path(relative)
    if candidate.is_absolute() or ".." in candidate.parts or candidate.parts[:1] != ("raw",):
        raise ManifestError(
            f"{session_path / 'session.json'}: step {step!r} points to {relative!r}, outside "
            "the session's raw/ folder; a manifest may only name raw/<file>"
        )
    resolved = (session_path / candidate).resolve()
    if not resolved.is_relative_to((session_path / "raw").resolve()):
        raise ManifestError(f"{session_path}: raw file of {step!r} leads outside the session")
    return session_path / candidate


def atomic_write_text(path: Path, text: str) -> None:
    """Write via a temporary file, fsync, rename and fsync the folder: all or nothing."""
    temporary = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        with open(temporary, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
        _fsync_dir(path.parent)
    except OSError as error:  # a full disk: the old file stays whole, and no half copy lingers
        temporary.unlink(missing_ok=True)
        raise storage_error(path, error) from error


def _fsync_dir(folder: Path) -> None:
    """Make a rename in `folder` durable. Some network and FUSE mounts cannot sync a folder
    (EINVAL); the rename has happened all the same, so that is no failure."""
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    except OSError as error:
        if error.errno not in (errno.EINVAL, errno.ENOTSUP):
            raise
    finally:
        os.close(descriptor)


def _json_text(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def _no_constant(name: str) -> Any:
    """Python's json reads NaN and Infinity; JSON has no such numbers, and tumblecal never
    writes them."""
    raise ValueError(f"{name} is not a JSON number")


def read_json_file(path: Path, what: str, max_bytes: int = MAX_MANIFEST_BYTES) -> dict[str, Any]:
    """A JSON object from `path`, refusing oversized or malformed files with a clear message."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ManifestError(f"{path}: no such file (looked for a {what})") from None
    if size > max_bytes:
        raise ManifestError(
            f"{path}: {size} bytes is too large for a {what} (at most {max_bytes}); "
            "it is not one tumblecal wrote"
        )
    try:
        data = json.loads(path.read_bytes().decode("utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError) as error:  # JSONDecodeError is a ValueError
        raise ManifestError(
            f"{path}: not valid JSON ({error}): is this the {what}? If so, restore it from a copy"
        ) from None
    if not isinstance(data, dict):
        raise ManifestError(f"{path}: a {what} must be a JSON object")
    return data


def check_format(data: Mapping[str, Any], expected: str, path: Path) -> int:
    """The file's format version, or raise if it is another format or a newer version."""
    if data.get("format") != expected:
        raise ManifestError(
            f"{path}: not a {expected} file (its format is {data.get('format')!r}); check the path"
        )
    version = data.get("format_version")
    if not isinstance(version, int) or version < 0:
        raise ManifestError(f"{path}: format_version must be a whole number, got {version!r}")
    if version > FORMAT_VERSION:
        raise FormatVersionError(
            f"{path}: {expected} format version {version} is newer than this tumblecal reads "
            f"(version {FORMAT_VERSION}); upgrade tumblecal"
        )
    return version


def _migrate_from_0(manifest: dict[str, Any]) -> dict[str, Any]:
    """Version 0 (pre-release builds) listed each step as a bare raw path, with no status."""
    steps = {}
    for step, raw in manifest.get("steps", {}).items():
        steps[step] = (
            {"raw": raw, "status": "incomplete", "units": {}} if isinstance(raw, str) else raw
        )
    return {**manifest, "steps": steps, "format_version": 1, "migrated_from": 0}


MIGRATIONS = {0: _migrate_from_0}  # version -> function giving the next version, in memory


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


class Session:
    """One session directory: its manifest, raw files, fit revisions and calibration."""

    def __init__(self, path: Path, manifest: dict[str, Any]) -> None:
        self.path = path
        self.manifest = manifest
        self._lock: int | None = None  # the folder's descriptor while `_locked` holds it
        # threads of one process (the app's capture worker, its screens) take turns too
        self._threads = threading.RLock()

    @property
    def id(self) -> str:
        return str(self.manifest["id"])

    @property
    def steps(self) -> dict[str, dict[str, Any]]:
        return self.manifest["steps"]

    @property
    def device(self) -> dict[str, Any]:
        return self.manifest.get("device", {})

    @classmethod
    def create(
        cls,
        sessions_dir: Path,
        label: str = "",
        device: Mapping[str, Any] | None = None,
        notes: str = "",
        now: datetime | None = None,
    ) -> Self:
        """Make a new, empty session directory under `sessions_dir`."""
        moment = now or utc_now()
        # ids tell the second: a second session within it (a script, `n` in the app) takes the
        # next free second's stamp, so ids stay unique and in the order they were made
        for later in range(SAME_SECOND_TRIES):
            session_id = new_session_id(label, moment + timedelta(seconds=later))
            path = Path(sessions_dir) / session_id
            try:
                (path / "raw").mkdir(parents=True, exist_ok=False)
                break
            except FileExistsError:
                continue
        else:
            raise SessionError(f"{path} already exists: choose another label")
        manifest = {
            "format": SESSION_FORMAT,
            "format_version": FORMAT_VERSION,
            "id": session_id,
            "created_utc": iso_utc(moment),
            "tool_version": tool_version(),
            "device": dict(device or {}),
            "steps": {},
            "notes": notes,
        }
        session = cls(path, manifest)
        session.save_manifest()
        return session

    def remove_if_empty(self) -> bool:
        """Remove a session that holds nothing (no step, no fit), as one made for a capture that
        got no row; whether it was removed. Anything else in its folder keeps it."""
        if self.steps or not (self.path / "session.json").is_file():
            return False
        with self._locked():  # another process may have begun a step in it since
            if self.steps:
                return False
            try:
                (self.path / "session.json").unlink()
                (self.path / "raw").rmdir()
                self.path.rmdir()
            except OSError:  # something else was put there: leave it, and the manifest with it
                if not (self.path / "session.json").exists():
                    self.save_manifest()
                return False
        return True

    @classmethod
    def open(cls, path: Path) -> Self:
        """Read and check a session's manifest, migrating older versions in memory."""
        path = Path(path)
        if path.is_dir() and not (path / "session.json").exists():
            raise ManifestError(f"{path}: not a session folder (it has no session.json)")
        check_session_id(Path(os.path.abspath(path)).name)  # `.` from inside names its folder
        session = cls(path, {})
        session.manifest = session._read_manifest()
        return session

    def _read_manifest(self) -> dict[str, Any]:
        """The manifest on disk, checked and migrated to the current version in memory."""
        manifest = read_json_file(self.path / "session.json", "session manifest")
        version = check_format(manifest, SESSION_FORMAT, self.path / "session.json")
        while version < FORMAT_VERSION:
            manifest = MIGRATIONS[version](manifest)
            version = manifest["format_version"]
        check_session_id(str(manifest.get("id", "")))
        steps = manifest.get("steps")
        if not isinstance(steps, dict):
            raise ManifestError(f"{self.path / 'session.json'}: 'steps' must be an object")
        for step, record in steps.items():
            check_step(step)
            if not isinstance(record, dict) or not isinstance(record.get("raw"), str):
                raise ManifestError(f"{self.path / 'session.json'}: step {step!r} has no raw path")
            checked_raw_path(self.path, record["raw"], step)
        return manifest

    def reload(self) -> None:
        """Take up what other processes recorded since; a manifest that cannot be read now
        leaves this one as it was."""
        with self._threads, contextlib.suppress(SessionError):
            self.manifest = self._read_manifest()

    def save_manifest(self) -> None:
        atomic_write_text(self.path / "session.json", _json_text(self.manifest))

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """Hold the session's lock, with the manifest re-read as it is now; nested uses share
        the outer one's lock and its manifest."""
        with self._threads:
            if self._lock is not None:
                yield
                return
            self._lock = os.open(self.path, os.O_RDONLY)
            try:
                fcntl.flock(self._lock, fcntl.LOCK_EX)
                self.reload()
                yield
            finally:
                os.close(self._lock)  # the lock goes with it
                self._lock = None

    @contextlib.contextmanager
    def _changing(self) -> Iterator[None]:
        """Change the manifest as another process may be changing it too: under the session's
        lock, re-read it (other steps as they are now), let the caller change it, write it back.
        A change that raises writes nothing. (Where a change may turn out to be none, the
        caller holds `_locked` and writes only when it changed something.)"""
        with self._locked():
            yield
            self.save_manifest()

    def being_recorded(self, step: str) -> bool:
        """Whether another writer holds the step's raw file now: a capture still running."""
        try:
            handle = open(self.raw_path(step), "rb")  # noqa: SIM115 - closed below
        except (OSError, KeyError):  # absent or unreadable: nobody writes it from here
            return False
        with handle:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
        return False

    def refuse_if_recorded_now(self, step: str) -> None:
        if self.being_recorded(step):
            raise being_recorded_error(self.id, step)

    def raw_path(self, step: str) -> Path:
        """The step's raw file, refusing a manifest that points outside the session."""
        return checked_raw_path(self.path, self.steps[step]["raw"], step)

    def step_device(self, step: str) -> dict[str, Any]:
        """The sensor a step was recorded from: its own, where it came from another source
        than the session's, else the session's."""
        return self.steps[step].get("options", {}).get("device") or self.device

    def take_device(self, device: Mapping[str, Any]) -> bool:
        """Make `device` the session's, when no sensor step is recorded yet (a session begun
        with the simulated 2D ellipse, then a real chip); the steps already in it keep their
        own device in their options. Whether it did."""
        with self._locked():
            if any(step in self.steps for step in SENSOR_STEPS):
                return False
            for record in self.steps.values():
                record.setdefault("options", {}).setdefault("device", dict(self.device))
            self.manifest["device"] = dict(device)
            self.save_manifest()
            return True

    def begin_step(
        self,
        step: str,
        columns: Sequence[str],
        rate_hz: float | None,
        units: Mapping[str, str],
        options: Mapping[str, Any] | None = None,
    ) -> "RawWriter":
        """Start recording a step: the manifest marks it incomplete until the writer completes."""
        check_step(step)
        with self._locked():  # the check and the claim at once: no other process between
            self.refuse_if_recorded_now(step)
            self.discard_empty_step(step)
            if step in self.steps:
                raise SessionError(
                    f"step {step!r} already holds data in {self.path}: record it in a new session"
                )
            unlisted = self.path / "raw" / f"{step}.csv"
            if unlisted.exists():  # rows the manifest lost track of: never written over
                raise SessionError(
                    f"{unlisted} is not in {self.id}'s manifest but holds a file: move it aside "
                    "(`tumblecal import` reads it into a session), then record again"
                )
            self.steps[step] = {
                "raw": f"raw/{step}.csv",
                "columns": list(columns),
                "rate_hz": rate_hz,
                "units": dict(units),
                "status": "incomplete",
                "samples": 0,
                "sha256": None,
                "options": dict(options or {}),
            }
            self.save_manifest()  # listed before its file is made: a crash between holds nothing
            return RawWriter(self, step, tuple(columns))

    def resumable(self, step: str) -> bool:
        """Whether the step holds an interrupted capture that `resume_step` can continue; a
        gyro-scale turn cut short cannot be (its integral runs turn by turn)."""
        return (
            step != "gyro-scale"
            and self.holds(step)
            and self.steps[step].get("status") != "complete"
            and not self.being_recorded(step)
        )

    def resume_step(self, step: str, columns: Sequence[str]) -> "RawWriter":
        """Continue an interrupted capture of `step` (an unplugged cable, a killed process).

        The rows kept stay as they are; a last line cut short by a crash (no sample: its values
        are partial) is dropped, and said in the step's options. The new rows must have the
        recorded columns; the first of them records the join (`resumed_at_rows`), and a resumed
        capture that adds none leaves the step as it was, incomplete.
        """
        check_step(step)
        if step == "gyro-scale":
            raise SessionError(
                "a gyro-scale turn cut short cannot be continued: capture gyro-scale into a new "
                "session"
            )
        with self._locked():
            self.refuse_if_recorded_now(step)
            if not self.resumable(step):
                raise SessionError(
                    f"{self.id} holds no interrupted {step} capture to continue"
                    + (": it is complete; capture into a new session" if self.holds(step) else "")
                )
            table = self.read_raw(step)
            if table.columns != tuple(columns):
                raise SessionError(
                    f"{step} in {self.id} was recorded with columns {','.join(table.columns)}, "
                    f"this source gives {','.join(columns)}: continue it with the same driver, "
                    "or capture into a new session"
                )
            if table.notes:  # said before the writer truncates that line away
                options = self.steps[step].setdefault("options", {})
                options.setdefault("dropped", []).extend(table.notes)
                self.save_manifest()
            return RawWriter(self, step, table.columns, kept=table.data)

    def restate_units(
        self,
        step: str,
        columns: Sequence[str],
        data: NDArray[np.float64],
        units: Mapping[str, Mapping[str, float]],
    ) -> dict[str, Any]:
        """Record the units an imported step's rows are in (`counts_per_unit`, `reference`),
        when the same rows are imported again to correct them: the rows are never rewritten,
        what they mean may be. The options replaced are kept in `restated`; returns them."""
        with self._changing():
            self.refuse_if_recorded_now(step)
            record = self.steps[step]
            options = record.setdefault("options", {})
            if "source_files" not in options or record.get("status") != "complete":
                raise SessionError(
                    f"{self.id} already holds a {step} step; import into another session "
                    "(a recorded step is never rewritten)"
                )
            recorded = self.read_raw(step)
            if recorded.columns != tuple(columns) or not (
                recorded.data.shape == data.shape and np.allclose(recorded.data, data, rtol=1e-8)
            ):
                raise SessionError(
                    f"{self.id} already holds a {step} step of other rows; import these into "
                    "another session (a recorded step is never rewritten)"
                )
            before = {key: options.get(key) for key in units}
            after = {key: {**(before[key] or {}), **value} for key, value in units.items()}
            if before == after:
                raise SessionError(
                    f"{self.id}'s {step} already holds these rows in these units: nothing to do"
                )
            options.setdefault("restated", []).append({"at_utc": iso_utc(utc_now()), **before})
            options.update(after)
            return before

    def holds(self, step: str) -> bool:
        """Whether the step is recorded: complete, or with a row past its raw file's header (a
        killed capture's rows are in the file before they are in the manifest). A step begun
        that never got a row holds nothing and may be recorded again."""
        if step not in self.steps:
            return False
        if self.steps[step].get("status") == "complete":
            return True
        raw = self.raw_path(step)
        if not raw.exists():
            return False
        with open(raw, "rb") as handle:
            return len(handle.read(1 << 16).splitlines()) > 1

    def discard_empty_step(self, step: str) -> None:
        """Forget a step begun that never got a row, so it can be recorded again (not one
        another process has just begun)."""
        with self._locked():
            if step in self.steps and not self.holds(step) and not self.being_recorded(step):
                self._forget_step(step)

    def drop_partial_step(self, step: str) -> None:
        """Forget an incomplete step whose rows are all in a file elsewhere (an import the disk
        cut short): its part copy would only stand in the way of importing it whole."""
        with self._locked():
            if (
                step in self.steps
                and self.steps[step].get("status") != "complete"
                and not self.being_recorded(step)
            ):
                self._forget_step(step)

    def _forget_step(self, step: str) -> None:
        self.raw_path(step).unlink(missing_ok=True)
        del self.steps[step]
        self.save_manifest()

    def read_raw(self, step: str) -> RawTable:
        """A step's rows; a completed step's hash is checked, a malformed row names its line.

        The last line of an incomplete step may be cut short by a crash: it is dropped, and said.
        """
        check_step(step)
        if step not in self.steps:
            raise SessionError(f"{self.path}: no {step!r} step recorded")
        record = self.steps[step]
        path = self.raw_path(step)
        try:
            content = path.read_bytes()
        except FileNotFoundError:
            raise SessionError(f"{path}: the raw file is missing") from None
        complete = record.get("status") == "complete"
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
        if complete and record.get("sha256"):
            digest = hashlib.sha256(content).hexdigest()
            if digest != record["sha256"]:
                raise HashMismatchError(
                    f"{path}: sha256 {digest[:12]}... does not match the manifest's "
                    f"{record['sha256'][:12]}...: the file changed after capture; restore it"
                )
        return RawTable(columns=columns, data=data, notes=tuple(notes), end=end)

    def tail_raw(self, step: str, table: RawTable) -> "RawTail":
        """What another process appends to a step's raw file after `table` (read_raw's)."""
        return RawTail(self.raw_path(step), len(table.columns), table.end, len(table.data))

    def verify(self) -> tuple[list[str], list[str]]:
        """Problems of structure and hashes, and notes (an interrupted capture's cut line):
        both as messages, problems empty when all is well."""
        problems: list[str] = []
        notes: list[str] = []
        for step in self.steps:
            try:
                table = self.read_raw(step)
            except SessionError as error:
                problems.append(str(error))
                continue
            record = self.steps[step]
            if record.get("status") == "complete" and record.get("samples") != len(table.data):
                problems.append(
                    f"{step}: the manifest says {record.get('samples')} samples, the file holds "
                    f"{len(table.data)}"
                )
            notes += list(table.notes)
            if self.being_recorded(step):
                notes.append(f"{step} is being recorded now: its last rows are still coming")
        listed = {self.raw_path(step).resolve() for step in self.steps}
        for unlisted in sorted(
            p for p in (self.path / "raw").glob("*") if p.resolve() not in listed
        ):
            notes.append(
                f"raw/{unlisted.name} is in no step of the manifest: its rows are not used; "
                "`tumblecal import` reads them into a session"
            )
        for revision in self.revisions():
            for fit_file in sorted((self.path / "fits" / revision).glob("*.json")):
                try:
                    check_format(read_json_file(fit_file, "fit"), "tumblecal-fit", fit_file)
                except SessionError as error:
                    problems.append(str(error))
            problems += self.revision_problems(revision)
        if (self.path / "calibration.json").exists():
            try:
                read_calibration_file(self.path / "calibration.json")
            except SessionError as error:
                problems.append(str(error))
        return problems, notes

    def revision_problems(self, revision: str) -> list[str]:
        """Each file of a revision against the SHA256SUMS written with it (`sha256sum -c`
        reads it too); revisions from before it was written have none to check."""
        folder = self.path / "fits" / revision
        listed = folder / SUMS_FILE
        if not listed.exists():
            return []
        fix = (
            f"after the replay that wrote it; restore it from a copy (`tumblecal replay {self.id}` "
            "fits the raw data again as a new revision)"
        )
        try:
            sums = _read_sums(listed)
        except (UnicodeDecodeError, ValueError) as error:
            return [f"{listed}: not a list of sha256 sums ({error}); restore it from a copy"]
        problems = []
        for name, digest in sums.items():
            path = folder / name
            if not path.is_file():
                problems.append(f"{path}: removed from revision {revision} {fix}")
            elif hashlib.sha256(path.read_bytes()).hexdigest() != digest:
                problems.append(f"{path}: not the file {SUMS_FILE} names: it changed {fix}")
        return problems

    def revisions(self) -> list[str]:
        folder = self.path / "fits"
        if not folder.is_dir():
            return []
        return sorted(
            p.name for p in folder.iterdir() if p.is_dir() and _REVISION.fullmatch(p.name)
        )

    def write_revision(
        self,
        fits: Mapping[str, Mapping[str, Any]],
        residuals: Mapping[str, tuple[Sequence[str], Sequence[tuple[str, NDArray[np.float64]]]]],
    ) -> str:
        """Add fit revision NNNN (all of it or none): fits by step, residual tables by name.

        A residual table is its columns and blocks of rows, each block after a text label
        (the sensor) in the first column.
        """
        fits_dir = self.path / "fits"
        fits_dir.mkdir(exist_ok=True)
        staging = fits_dir / f".incoming-{secrets.token_hex(4)}"
        (staging / "residuals").mkdir(parents=True)
        texts = {f"{check_step(step)}.json": _json_text(fit) for step, fit in fits.items()}
        for name, (columns, blocks) in residuals.items():
            texts[f"residuals/{name}.csv"] = (
                ",".join(columns)
                + "\n"
                + "".join(format_rows(rows, prefix=f"{label},") for label, rows in blocks)
            )
        sums = "".join(
            f"{hashlib.sha256(text.encode()).hexdigest()}  {name}\n" for name, text in texts.items()
        )
        try:
            for name, text in {**texts, SUMS_FILE: sums}.items():
                atomic_write_text(staging / name, text)
        except BaseException as error:  # a full disk, a Ctrl-C: no half revision stays behind
            shutil.rmtree(staging, ignore_errors=True)
            if isinstance(error, StorageError):
                raise StorageError(
                    f"{self.id}: no new revision, fits/ is as it was: {error}"
                ) from error
            raise
        while True:
            existing = self.revisions()
            revision = f"{int(existing[-1]) + 1 if existing else 1:04d}"
            try:
                os.rename(staging, fits_dir / revision)  # never onto an existing revision
            except OSError:
                if (fits_dir / revision).exists():
                    continue
                raise
            _fsync_dir(fits_dir)
            return revision

    def write_calibration(self, calibration: Mapping[str, Any]) -> None:
        """Write calibration.json, only ever one its schema accepts: the file other tools read
        is never one `tumblecal` itself would refuse."""
        problem = schema_problem(calibration)
        if problem is not None:
            raise SessionError(
                f"{self.id}: the calibration would not be a valid file ({problem}), so "
                "calibration.json is left as it was; the fits are in the new revision"
            )
        atomic_write_text(self.path / "calibration.json", _json_text(calibration))

    def read_calibration(self) -> dict[str, Any]:
        path = self.path / "calibration.json"
        if not path.exists():
            raise SessionError(
                f"{self.id} has no calibration yet: run `tumblecal replay {self.id}`"
            )
        return read_calibration_file(path)


@cache
def calibration_schema() -> Draft202012Validator:
    """The calibration file's JSON Schema, shipped in the package beside this module."""
    text = resources.files("tumblecal.algorithms").joinpath("calibration.schema.json").read_text()
    return Draft202012Validator(json.loads(text))


def read_calibration_file(path: Path) -> dict[str, Any]:
    """A calibration file, checked against its schema: a hand edit that broke its shape is said
    here, where the file is named, not as a failure wherever A or b is used."""
    data = read_json_file(Path(path), "calibration file", max_bytes=16 * MAX_MANIFEST_BYTES)
    check_format(data, "tumblecal-calibration", Path(path))
    problem = schema_problem(data)
    if problem is not None:
        raise ManifestError(
            f"{path}: not a valid calibration file ({problem}); export it again with "
            "`tumblecal export`"
        )
    return data


def schema_problem(calibration: Mapping[str, Any]) -> str | None:
    """Where a calibration breaks its schema, and how; None when it is valid."""
    error = best_match(calibration_schema().iter_errors(calibration))
    if error is None:
        return None
    where = "/".join(str(part) for part in error.absolute_path) or "the top level"
    return f"{where}: {error.message}"


def _read_sums(path: Path) -> dict[str, str]:
    """`sha256sum`'s lines, `<64 hex>  <name>`, as name -> digest; names stay in their folder."""
    sums = {}
    for number, line in enumerate(path.read_bytes().decode("utf-8").splitlines(), start=1):
        digest, _, name = line.partition("  ")
        if not re.fullmatch(r"[0-9a-f]{64}", digest) or not _SUMS_NAME.fullmatch(name):
            raise ValueError(f"line {number}: {line[:40]!r}")
        sums[name] = digest
    return sums


def whole_lines(data: bytes) -> bytes:
    """`data` up to the end of its last complete line: a crash or a writer still at work may
    leave the last one half written."""
    return data[: data.rfind(b"\n") + 1]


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
        values = line.split(",")
        try:
            parsed = [float(v) for v in values]
        except ValueError:
            parsed = []
        if len(values) != width or len(parsed) != width or not np.isfinite(parsed).all():
            raise RawFileError(
                f"{path}:{number}: not a row of {width} numbers ({line[:40]!r}); repair or "
                f"remove that line (the {number - 2} rows before it are intact)"
            )
    raise RawFileError(f"{path}: could not be read as rows of {width} numbers")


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
        session: Session,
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

    def _hold(self, session: Session) -> None:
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
            with self.session._changing():
                options = self.session.steps[self.step].setdefault("options", {})
                options.setdefault("resumed_at_rows", []).append(self._resumed_at)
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
            with contextlib.suppress(StorageError), self.session._changing():
                self.session.steps[self.step]["samples"] = self.samples
            return
        try:
            os.fsync(self._handle.fileno())
            with self.session._changing():  # recorded while the file is still held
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


def is_label(text: str) -> bool:
    """Whether `text` can label a session (see `new_session_id`)."""
    return re.fullmatch(_LABEL, text) is not None


def labelled_sessions(sessions_dir: Path, label: str) -> list[Path]:
    """The sessions under `sessions_dir` labelled `label`, oldest first; none for a text that
    cannot be a label."""
    if not is_label(label):
        return []
    return [path for path in find_sessions(sessions_dir) if path.name.endswith(f"Z-{label}")]


def find_sessions(sessions_dir: Path) -> Iterator[Path]:
    """Session directories under `sessions_dir` (by their safe ids), oldest first."""
    folder = Path(sessions_dir)
    if not folder.is_dir():
        return
    for path in sorted(folder.iterdir()):
        if path.is_dir() and _SESSION_ID.fullmatch(path.name) and (path / "session.json").exists():
            yield path
