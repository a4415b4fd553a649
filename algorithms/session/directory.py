"""One session directory: its manifest, steps, fit revisions and calibration."""

import contextlib
import csv
import fcntl
import hashlib
import os
import re
import secrets
import shutil
import threading
from collections.abc import Iterator, Mapping, Sequence
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.session.errors import (
    FormatVersionError,
    HashMismatchError,
    ManifestError,
    MissingRawFileError,
    RawFileError,
    SessionError,
    StorageError,
    UnsafeSessionIdError,
    being_recorded_error,
)
from tumblecal.algorithms.session.files import (
    FORMAT_VERSION,
    SUMS_FILE,
    atomic_write_text,
    check_format,
    fsync_dir,
    json_text,
    read_calibration_file,
    read_json_file,
    read_sums,
    schema_problem,
)
from tumblecal.algorithms.session.names import (
    ADDABLE_STEPS,
    SENSOR_STEPS,
    check_session_id,
    check_step,
    is_label,
    is_session_id,
    iso_utc,
    new_session_id,
    path_argument,
    raw_recordings,
    tool_version,
    utc_now,
)
from tumblecal.algorithms.session.raw import RawTable, RawTail, RawWriter, read_raw_file
from tumblecal.algorithms.tables import format_rows

SESSION_FORMAT = "tumblecal-session"
SAME_SECOND_TRIES = 60
_REVISION = re.compile(r"\d{4}")
# what tells one source from another: a port may be renamed, a replay names its origin step
SOURCE_IDENTITY = ("driver", "chip_ids", "chip_id", "seed", "counts_per_unit", "reference")


def same_source(device: Mapping[str, Any], other: Mapping[str, Any]) -> bool:
    """Whether two device records are one sensor as far as a calibration is concerned: the same
    driver and chip, read in the same units (the port it sits on may change)."""
    return all(device.get(key) == other.get(key) for key in SOURCE_IDENTITY)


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


def _migrate_from_0(manifest: dict[str, Any]) -> dict[str, Any]:
    """Version 0 (pre-release builds) listed each step as a bare raw path, with no status."""
    steps = {}
    for step, raw in manifest.get("steps", {}).items():
        steps[step] = (
            {"raw": raw, "status": "incomplete", "units": {}} if isinstance(raw, str) else raw
        )
    return {**manifest, "steps": steps, "format_version": 1, "migrated_from": 0}


@contextlib.contextmanager
def folder_lock(path: Path) -> Iterator[int]:
    """Hold the lock on a session's folder that every change of its manifest takes; yields the
    folder's descriptor, whose closing releases it."""
    descriptor = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX)
        yield descriptor
    finally:
        os.close(descriptor)


def being_written(raw: Path) -> bool:
    """Whether a writer holds `raw`'s lock now (see `RawWriter`); an absent or unreadable file
    is written by nobody."""
    try:
        handle = open(raw, "rb")  # noqa: SIM115 - closed below
    except OSError:
        return False
    with handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
    return False


def revisions_in(path: Path) -> list[str]:
    """The fit revisions in a session's folder, oldest first: fits/NNNN."""
    folder = path / "fits"
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.is_dir() and _REVISION.fullmatch(p.name))


MIGRATIONS = {0: _migrate_from_0}  # version -> function giving the next version, in memory


def readable_manifest(path: Path) -> dict[str, Any]:
    """What a session folder's session.json says where it is JSON at all, else nothing: a
    damaged one (a hand edit that broke one step) still names its id, device and notes."""
    try:
        return read_json_file(path / "session.json", "session manifest")
    except SessionError:
        return {}


def folder_session_id(path: Path) -> str:
    """A session folder's id, its name (`.` from inside names its folder), or why it is none."""
    name = Path(os.path.abspath(path)).name
    if not is_session_id(name):
        raise UnsafeSessionIdError(
            f"{path}: a session's folder is named as a session id is (20261213T101500Z-label), "
            f"and {name!r} is not: rename it ({_id_for(path, name)}, say)"
        )
    return name


def _id_for(path: Path, name: str) -> str:
    """An id to rename the folder `name` to: its session.json's time stamp (or an example's)
    with the folder's name as the label."""
    stamp = "20261213T101500Z"
    recorded = str(readable_manifest(path).get("id"))
    if is_session_id(recorded):
        stamp = recorded[: len(stamp)]
    return f"{stamp}-{name}" if is_label(name) else f"{stamp}-label"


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
        """Its folder's name, by which every command finds it: a copy (`cp -r ID ID-before`)
        keeps the original's id in session.json, which would name the original instead."""
        return Path(os.path.abspath(self.path)).name

    @property
    def steps(self) -> dict[str, dict[str, Any]]:
        return self.manifest["steps"]

    @property
    def device(self) -> dict[str, Any]:
        return self.manifest.get("device", {})

    @property
    def created(self) -> datetime | None:
        """When the session was made, as its manifest says (None where it cannot be read)."""
        try:
            return datetime.strptime(self.manifest["created_utc"], "%Y-%m-%dT%H:%M:%SZ").replace(
                tzinfo=UTC
            )
        except (KeyError, TypeError, ValueError):
            return None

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
            if raw_recordings(path):
                raise ManifestError(
                    f"{path}: its session.json is gone, but raw/ holds recordings: "
                    f"`tumblecal recover {path_argument(path)}` rebuilds the manifest from them"
                )
            raise ManifestError(f"{path}: not a session folder (it has no session.json)")
        folder_session_id(path)
        session = cls(path, {})
        try:
            session.manifest = session._read_manifest()
        except FormatVersionError:
            raise
        except SessionError as error:  # damaged: by hand, a sync tool, a failing disk
            raise type(error)(
                f"{error}; or `tumblecal recover {path_argument(path)}` rebuilds session.json "
                "from the files beside it"
            ) from None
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
        atomic_write_text(self.path / "session.json", json_text(self.manifest))

    @contextlib.contextmanager
    def _locked(self) -> Iterator[None]:
        """Hold the session's lock, with the manifest re-read as it is now; nested uses share
        the outer one's lock and its manifest."""
        with self._threads:
            if self._lock is not None:
                yield
                return
            with folder_lock(self.path) as self._lock:
                try:
                    self.reload()
                    yield
                finally:
                    self._lock = None

    @contextlib.contextmanager
    def changing(self) -> Iterator[None]:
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
            return being_written(self.raw_path(step))
        except KeyError:
            return False

    def refuse_if_recorded_now(self, step: str) -> None:
        if self.being_recorded(step):
            raise being_recorded_error(self.id, step)

    def raw_path(self, step: str) -> Path:
        """The step's raw file, refusing a manifest that points outside the session."""
        return checked_raw_path(self.path, self.steps[step]["raw"], step)

    def raw_damage(self, step: str) -> str | None:
        """`missing` where a step's raw file is not there, `damaged` where a complete one no
        longer hashes as the manifest says (an incomplete one has no hash to check), else
        None; the rows are not parsed."""
        try:
            path = self.raw_path(step)
        except SessionError:  # a manifest naming a file outside the session: none is there
            return "missing"
        if not path.is_file():
            return "missing"
        record = self.steps[step]
        if record.get("status") != "complete" or not record.get("sha256"):
            return None
        try:
            with open(path, "rb") as handle:
                intact = hashlib.file_digest(handle, "sha256").hexdigest() == record["sha256"]
        except OSError:
            intact = False
        return None if intact else "damaged"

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
    ) -> RawWriter:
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

    def can_add_to(self, step: str) -> bool:
        """Whether the step holds a complete capture that `resume_step` can add rows to (one of
        ADDABLE_STEPS: a side missed, a gap in the coverage, a turn); an imported log takes no
        rows from a sensor."""
        return (
            step in ADDABLE_STEPS
            and self.holds(step)
            and self.steps[step].get("status") == "complete"
            and "source_files" not in self.steps[step].get("options", {})
            and not self.being_recorded(step)
        )

    def resume_step(self, step: str, columns: Sequence[str]) -> RawWriter:
        """Continue an interrupted capture of `step` (an unplugged cable, a killed process), or
        add to a complete recording of one of ADDABLE_STEPS.

        The rows kept stay as they are; a last line cut short by a crash (no sample: its values
        are partial) is dropped, and said in the step's options. The new rows must have the
        recorded columns; the first of them records the join (`resumed_at_rows`, or
        `added_at_rows` for a complete step, which is incomplete from then until the capture
        ends), and a capture that adds none leaves the step as it was.
        """
        check_step(step)
        if step == "gyro-scale" and not self.can_add_to(step):
            raise SessionError(
                "a gyro-scale turn cut short cannot be continued: capture gyro-scale into a new "
                "session"
            )
        with self._locked():
            self.refuse_if_recorded_now(step)
            if not self.resumable(step) and not self.can_add_to(step):
                raise SessionError(
                    f"{self.id} holds no interrupted {step} capture to continue"
                    + (
                        f": it is complete, and a {step} continued after a pause would not be "
                        "one recording; capture into a new session"
                        if self.holds(step)
                        else ""
                    )
                )
            table = self.read_raw(step)
            if table.columns != tuple(columns):
                how = "continue it with the same driver"
                if set(table.columns) ^ set(columns) == {"turn"}:  # the app marks turns with t
                    how = (
                        "its turns were marked with t in the app: add to them there"
                        if "turn" in table.columns
                        else "it was captured headless, its turns found at the rests, where the "
                        f"app marks them: add to it headless (`tumblecal capture {step} --into "
                        f"{self.id} --resume`)"
                    )
                raise SessionError(
                    f"{step} in {self.id} was recorded with columns {','.join(table.columns)}, "
                    f"this source gives {','.join(columns)}: {how}, or capture into a new "
                    "session"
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
        units: Mapping[str, Any],
    ) -> dict[str, Any]:
        """Record the units an imported step's rows are in (`counts_per_unit`, `reference`;
        a tumble's `mag_axes`), when the same rows are imported again to correct them: the
        rows are never rewritten, what they mean may be. The options replaced are kept in
        `restated`; returns them."""
        with self.changing():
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
            after = {
                key: {**(before[key] or {}), **value} if isinstance(value, Mapping) else value
                for key, value in units.items()
            }
            if before == after:
                raise SessionError(
                    f"{self.id}'s {step} already holds these rows in these units: nothing to do"
                )
            _restate(options, before, after)
            return before

    def restate_option(self, step: str, key: str, value: Any) -> Any:
        """Record one of a step's options anew (`StepOptions.mag_axes`): what its rows mean,
        never the rows. The value replaced is kept in `restated`; returns it."""
        with self._locked():
            self.refuse_if_recorded_now(step)
            options = self.steps[step].setdefault("options", {})
            before = options.get(key)
            if before != value:  # the same again changes nothing, and writes nothing
                _restate(options, {key: before}, {key: value})
                self.save_manifest()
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
        try:
            return read_raw_file(
                self.raw_path(step),
                complete=record.get("status") == "complete",
                sha256=record.get("sha256"),
            )
        except MissingRawFileError as error:
            raise MissingRawFileError(f"{error}, or record {step} again in a new session") from None
        except (RawFileError, HashMismatchError) as error:  # with no copy, the rest is the data
            raise type(error)(
                f"{error}; or keep its readable rows as they are: `tumblecal recover "
                f"{self.path} --step {step}`"
            ) from None

    def tail_raw(self, step: str, table: RawTable) -> RawTail:
        """What another process appends to a step's raw file after `table` (read_raw's)."""
        return RawTail(self.raw_path(step), len(table.columns), table.end, len(table.data))

    def verify(self) -> tuple[list[str], list[str]]:
        """Problems of structure and hashes, and notes (an interrupted capture's cut line):
        both as messages, problems empty when all is well."""
        problems: list[str] = []
        notes: list[str] = []
        if self.manifest["id"] != self.id:
            notes.append(
                f"session.json names it {self.manifest['id']}: a copy or a renamed folder, "
                f"known by its folder's name {self.id} from here on"
            )
        recovered = self.manifest.get("recovered")
        if isinstance(recovered, dict):
            notes.append(
                f"this manifest was rebuilt by `tumblecal recover` at {recovered.get('at_utc')}: "
                "session.json's `recovered` says where each step came from"
            )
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
            for salvage in record.get("salvaged", []):
                notes.append(
                    f"{step}: `tumblecal recover --step` kept its readable rows at "
                    f"{salvage.get('at_utc')}, {len(salvage.get('left_out_lines', []))} line(s) "
                    f"left out; the file as it was is {salvage.get('kept_as')}"
                )
            if self.being_recorded(step):
                notes.append(f"{step} is being recorded now: its last rows are still coming")
        listed = {self.raw_path(step).resolve() for step in self.steps} | {
            (self.path / salvage["kept_as"]).resolve()
            for record in self.steps.values()
            for salvage in record.get("salvaged", [])
        }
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
            sums = read_sums(listed)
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
        return revisions_in(self.path)

    def write_revision(
        self,
        fits: Mapping[str, Mapping[str, Any]],
        residuals: Mapping[str, tuple[Sequence[str], Sequence[tuple[str, NDArray[np.float64]]]]],
    ) -> str:
        """Add fit revision NNNN (all of it or none): fits by step, residual tables by name.

        A residual table is its columns and blocks of rows, each block after a text label
        (the sensor) in the first column.
        """
        texts = {f"{check_step(step)}.json": json_text(fit) for step, fit in fits.items()}
        for name, (columns, blocks) in residuals.items():
            texts[f"residuals/{name}.csv"] = (
                ",".join(columns)
                + "\n"
                + "".join(format_rows(rows, prefix=f"{label},") for label, rows in blocks)
            )
        sums = "".join(
            f"{hashlib.sha256(text.encode()).hexdigest()}  {name}\n" for name, text in texts.items()
        )
        fits_dir = self.path / "fits"
        fits_dir.mkdir(exist_ok=True)
        staging = fits_dir / f".incoming-{secrets.token_hex(4)}"
        try:
            (staging / "residuals").mkdir(parents=True)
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
            fsync_dir(fits_dir)
            return revision

    def residual_rows(self, revision: str, step: str, kind: str) -> dict[str, NDArray[np.intp]]:
        """The rows of `step`'s raw file that revision `revision`'s fit of each sensor trained
        on (`kind` "train") or validated on ("validation"), from its residual table, whose hash
        is checked first."""
        problems = self.revision_problems(revision)
        if problems:
            raise SessionError(problems[0])
        path = self.path / "fits" / revision / "residuals" / f"{check_step(step)}-{kind}.csv"
        if not path.is_file():
            raise SessionError(
                f"{self.id}: revision {revision} has no {kind} residuals of {step}: replay "
                "the session"
            )
        rows: dict[str, list[int]] = {}
        with path.open(newline="") as handle:
            lines = csv.reader(handle)
            at = next(lines).index("row")
            for line in lines:
                if line:
                    rows.setdefault(line[0], []).append(int(float(line[at])))
        return {sensor: np.array(listed, dtype=np.intp) for sensor, listed in rows.items()}

    def write_calibration(self, calibration: Mapping[str, Any]) -> None:
        """Write calibration.json, only ever one its schema accepts: the file other tools read
        is never one `tumblecal` itself would refuse."""
        problem = schema_problem(calibration)
        if problem is not None:
            raise SessionError(
                f"{self.id}: the calibration would not be a valid file ({problem}), so "
                "calibration.json is left as it was; the fits are in the new revision"
            )
        atomic_write_text(self.path / "calibration.json", json_text(calibration))

    def read_calibration(self) -> dict[str, Any]:
        path = self.path / "calibration.json"
        if not path.exists():
            raise SessionError(
                f"{self.id} has no calibration yet: run `tumblecal replay {self.id}`"
            )
        return read_calibration_file(path)


def _restate(options: dict[str, Any], before: dict[str, Any], after: dict[str, Any]) -> None:
    """Replace a step's `options` by `after`, keeping what they were under `restated`."""
    options.setdefault("restated", []).append({"at_utc": iso_utc(utc_now()), **before})
    options.update(after)
