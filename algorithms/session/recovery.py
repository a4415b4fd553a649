"""Rebuild a session's manifest from the files beside it, where session.json is lost or damaged.

Every recording is in `raw/<step>.csv` and every fit revision records the raw file it fitted
(its hash, status and row count) and the step's options, so the manifest can be written again
from them: a hand edit gone wrong, a sync tool or a failing disk need cost no recorded row. The
damaged manifest is kept beside it, never written over.
"""

import hashlib
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from tumblecal.algorithms.session.directory import (
    SESSION_FORMAT,
    Session,
    being_written,
    folder_lock,
    folder_session_id,
    readable_manifest,
    revisions_in,
)
from tumblecal.algorithms.session.errors import (
    FormatVersionError,
    RawFileError,
    SessionError,
    being_recorded_error,
)
from tumblecal.algorithms.session.files import (
    FORMAT_VERSION,
    atomic_write_text,
    check_format,
    copy_aside,
    json_text,
    read_calibration_file,
    read_json_file,
)
from tumblecal.algorithms.session.names import (
    STEPS,
    column_unit,
    iso_utc,
    raw_recordings,
    tool_version,
    utc_now,
)
from tumblecal.algorithms.session.raw import read_raw_file
from tumblecal.algorithms.stillness import rate_from_times


@dataclass(frozen=True, eq=False)
class Recovery:
    """The session with its manifest rebuilt, where the damaged one went, and where each part
    of the new one came from (a line per step, one for the device)."""

    session: Session
    kept_as: Path | None  # the damaged manifest, None where there was none
    findings: tuple[str, ...]


def recover_session(path: Path) -> Recovery:
    """Write `path`'s manifest anew from its raw files, fit revisions and calibration.

    A step's status, hash and row count come from the newest revision that fitted it: the rows
    it fitted stay checked against that hash, so a file changed since is still found by
    `check`. A step no revision fitted is marked incomplete (nothing says its capture ended):
    its rows are all kept, a replay fits them and a capture can resume it. The device and notes
    come from the damaged manifest where it is still JSON, else the device from calibration.json.
    Refused for a manifest that reads as it should, one a newer tumblecal wrote, and while a step
    is being recorded.
    """
    path = Path(path)
    if not path.is_dir():
        raise SessionError(f"{path}: no such session directory")
    session_id = folder_session_id(path)
    try:
        Session.open(path)
    except FormatVersionError:
        raise  # a newer tumblecal's manifest is whole: upgrade, never rewrite it
    except SessionError:
        pass
    else:
        raise SessionError(
            f"{session_id}'s manifest reads as it should: nothing to recover (`tumblecal check "
            f"{path}` verifies its files)"
        )
    raws = raw_recordings(path)
    if not raws:
        raise SessionError(f"{path}: no raw/*.csv recordings to rebuild a session from")
    with folder_lock(path):
        for raw in raws:
            if being_written(raw):
                raise being_recorded_error(session_id, raw.stem)
        fits = _newest_fits(path)
        salvaged = readable_manifest(path)  # its device and notes are in no other file
        device, device_finding = _device(path, salvaged)
        findings = [device_finding]
        if "notes" not in salvaged:
            findings.append("notes: they were in the manifest alone, so there are none now")
        steps: dict[str, dict[str, Any]] = {}
        for raw in sorted(raws, key=lambda p: STEPS.index(p.stem) if p.stem in STEPS else 99):
            if raw.stem not in STEPS:
                findings.append(f"raw/{raw.name} names no step: left as it is, in no step")
                continue
            steps[raw.stem], finding = _step_record(raw, fits.get(raw.stem))
            findings.append(f"{raw.stem}: {finding}")
        manifest = {
            "format": SESSION_FORMAT,
            "format_version": FORMAT_VERSION,
            "id": session_id,
            "created_utc": iso_utc(_created(session_id)),
            "tool_version": tool_version(),
            "device": device,
            "steps": steps,
            "notes": salvaged.get("notes") if isinstance(salvaged.get("notes"), str) else "",
            "recovered": {"at_utc": iso_utc(utc_now()), "findings": findings},
        }
        manifest_path = path / "session.json"
        kept_as = copy_aside(manifest_path) if manifest_path.exists() else None
        atomic_write_text(path / "session.json", json_text(manifest))
    return Recovery(Session.open(path), kept_as, tuple(findings))


def _newest_fits(path: Path) -> dict[str, tuple[str, dict[str, Any]]]:
    """Each step's newest readable fit, with its revision: revisions are never rewritten, so
    the newest says most about the rows as they are now."""
    newest: dict[str, tuple[str, dict[str, Any]]] = {}
    for revision in revisions_in(path):
        for fit_file in sorted((path / "fits" / revision).glob("*.json")):
            try:
                fit = read_json_file(fit_file, "fit")
                check_format(fit, "tumblecal-fit", fit_file)
            except SessionError:
                continue  # a damaged fit says nothing; an older one may
            # a tumble's fit also names the validation recording it was checked on
            for record in (fit, fit.get("validated_on")):
                if (
                    isinstance(record, dict)
                    and isinstance(record.get("raw"), dict)
                    and record.get("step") in STEPS
                ):
                    newest[record["step"]] = (revision, record)
            held = _unnamed_validation(fit)
            if held is not None:
                newest["tumble-validation"] = (revision, held)
    return newest


def _unnamed_validation(fit: dict[str, Any]) -> dict[str, Any] | None:
    """What a tumble's fit from before fits named their validation recording says of it: how
    many rows it validated on, and no hash."""
    if fit.get("step") != "tumble" or "validated_on" in fit:
        return None
    splits = [s.get("split", {}) for s in fit.get("sensors", {}).values() if isinstance(s, dict)]
    counts = {s.get("validation_samples") for s in splits if s.get("mode") == "separate"}
    if len(counts) != 1:
        return None
    return {"step": "tumble-validation", "raw": {"status": "unhashed", "samples": counts.pop()}}


def _device(path: Path, salvaged: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The session's device: the damaged manifest's, else the copy its calibration keeps."""
    if isinstance(salvaged.get("device"), dict):
        return dict(salvaged["device"]), "device: from the damaged manifest"
    try:
        device = read_calibration_file(path / "calibration.json").get("device", {})
    except SessionError:
        return {}, (
            "device: unknown (no readable calibration.json): its sensors' units are taken as a "
            "BNO055's, and a capture into this session names its own"
        )
    return dict(device), "device: from calibration.json"


def _step_record(
    raw: Path, fitted: tuple[str, dict[str, Any]] | None
) -> tuple[dict[str, Any], str]:
    """A step's manifest entry from its raw file and its newest fit, and how it was found."""
    content = raw.read_bytes()
    try:
        table = read_raw_file(raw, complete=False, sha256=None)
    except RawFileError as error:  # listed all the same: `check` names the line to repair
        header = content.partition(b"\n")[0].decode("utf-8", errors="replace")
        columns = tuple(name.strip() for name in header.split(","))
        rows, rate, read = content.count(b"\n") - 1, None, f"a row cannot be read ({error}); "
        cut = ""
    else:
        columns, rows, read = table.columns, len(table.data), ""
        rate = _rate(columns, table.data)
        cut = " (its last line, cut short, is left out)" if table.notes else ""
    record: dict[str, Any] = {
        "raw": f"raw/{raw.name}",
        "columns": list(columns),
        "rate_hz": rate,
        "units": {name: column_unit(name) for name in columns},
        "status": "incomplete",
        "samples": rows,
        "sha256": None,
        "options": {},
    }
    if fitted is None:
        return record, (
            f"{read}{rows} rows{cut}; no revision fitted it, so it is marked incomplete: a "
            "replay fits every row, and a capture may resume it"
        )
    revision, fit = fitted
    record["options"] = dict(fit.get("step_options") or {})
    # fits written before revisions kept their step's options leave them to their defaults
    options = (
        "" if "step_options" in fit else "; older revisions keep no options: the defaults stand"
    )
    fitted_raw = fit["raw"]
    if fitted_raw.get("status") == "unhashed":
        return record, (
            f"{read}{rows} rows{cut}; revision {revision} validated the tumble on "
            f"{fitted_raw.get('samples')} but, older than fits that name their validation "
            "recording, keeps no hash of them: marked incomplete"
        )
    if fitted_raw.get("status") != "complete":
        return record, (
            f"{read}{rows} rows{cut}, incomplete, as revision {revision} recorded it{options}"
        )
    record.update(
        status="complete", samples=fitted_raw.get("samples"), sha256=fitted_raw.get("sha256")
    )
    if hashlib.sha256(content).hexdigest() == record["sha256"]:
        return record, (
            f"complete, as revision {revision} recorded it and its rows are those fitted{options}"
        )
    return record, (
        f"{read}complete, as revision {revision} recorded it, but its rows changed since: "
        f"`tumblecal check` names how{options}"
    )


def _rate(columns: tuple[str, ...], data: Any) -> float | None:
    """The median rate of the step's times, None where it has none to tell."""
    if "t_s" not in columns or len(data) < 2:
        return None
    return round(rate_from_times(data[:, columns.index("t_s")], 0.0), 6) or None


def _created(session_id: str) -> datetime:
    """The moment a session id was made, from its UTC stamp."""
    return datetime.strptime(session_id[:16], "%Y%m%dT%H%M%SZ").replace(tzinfo=UTC)
