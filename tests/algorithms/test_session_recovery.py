"""A lost or damaged session.json rebuilt from the session's own files, losing no row."""

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from tests.algorithms.test_session import SHORT
from tests.real_data import ROOT
from tumblecal.algorithms.replay import replay_session
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import (
    BeingRecordedError,
    FormatVersionError,
    ManifestError,
    SessionError,
)
from tumblecal.algorithms.session.names import column_unit
from tumblecal.algorithms.session.recovery import recover_session
from tumblecal.algorithms.simulate import simulate_session


def recorded(folder: Path, steps: tuple[str, ...] = tuple(SHORT), notes: str = "") -> Session:
    recordings, _, device = simulate_session(4, SHORT)
    session = Session.create(folder, "lost", device, notes=notes)
    for step in steps:
        recording = recordings[step]
        units = {name: column_unit(name) for name in recording.columns}  # as a capture does
        with session.begin_step(
            step, recording.columns, recording.rate_hz, units, recording.options
        ) as writer:
            writer.append_block(recording.data)
    return session


def manifest(session: Session) -> dict:
    return json.loads((session.path / "session.json").read_text())


def test_a_lost_manifest_is_rebuilt_as_it_was_from_the_fits(tmp_path) -> None:
    session = recorded(tmp_path)
    replay_session(Session.open(session.path))
    before = manifest(session)
    calibration = json.loads((session.path / "calibration.json").read_text())
    (session.path / "session.json").unlink()
    with pytest.raises(ManifestError, match="tumblecal recover"):
        Session.open(session.path)

    recovery = recover_session(session.path)

    after = manifest(recovery.session)
    assert recovery.kept_as is None
    assert after["id"] == before["id"]
    assert after["created_utc"] == before["created_utc"]
    assert after["device"] == before["device"]
    assert after["steps"] == before["steps"]  # status, hash, rows, rate, units, options alike
    assert recovery.session.verify()[0] == []
    again = replay_session(recovery.session)
    for sensor in ("accel", "mag", "gyro"):
        assert again.calibration["sensors"][sensor]["A"] == calibration["sensors"][sensor]["A"]
    # the tumble's validation recording is complete from the tumble's fit, not guessed
    assert after["steps"]["tumble-validation"]["status"] == "complete"


def test_a_damaged_manifest_is_kept_and_what_it_still_says_is_salvaged(tmp_path) -> None:
    session = recorded(tmp_path, ("gyro-bias", "tumble"), notes="bench 3, board B")
    before = manifest(session)
    broken = {**before, "steps": {**before["steps"], "juggling": before["steps"]["tumble"]}}
    damaged = json.dumps(broken).encode()
    (session.path / "session.json").write_bytes(damaged)

    recovery = recover_session(session.path)

    assert recovery.kept_as == session.path / "session.json.damaged"
    assert recovery.kept_as.read_bytes() == damaged
    after = manifest(recovery.session)
    assert after["notes"] == "bench 3, board B"
    assert after["device"] == before["device"]
    assert "device: from the damaged manifest" in recovery.findings
    for step, record in before["steps"].items():  # no revision: every row kept, incomplete
        table = recovery.session.read_raw(step)
        assert after["steps"][step]["samples"] == record["samples"] == len(table.data)
        assert after["steps"][step]["status"] == "incomplete"
        assert after["steps"][step]["rate_hz"] == pytest.approx(record["rate_hz"], rel=1e-6)
        assert recovery.session.resumable(step)
    # damaged again: the first copy stays as it was, the second goes beside it
    (session.path / "session.json").write_text("{")
    second = recover_session(session.path)
    assert second.kept_as == session.path / "session.json.damaged.1"
    assert (session.path / "session.json.damaged").read_bytes() == damaged


def test_a_capture_cut_mid_line_keeps_its_whole_rows(tmp_path) -> None:
    session = recorded(tmp_path, ("tumble",))
    raw = session.path / "raw" / "tumble.csv"
    rows = len(session.read_raw("tumble").data)
    raw.write_bytes(raw.read_bytes()[:-5])  # the last row half written
    (session.path / "session.json").write_text('{"format": "tumblecal-se')

    recovery = recover_session(session.path)

    assert recovery.session.steps["tumble"]["samples"] == rows - 1
    assert any("cut short" in line for line in recovery.findings)
    table = recovery.session.read_raw("tumble")
    assert len(table.data) == rows - 1
    assert table.notes


def test_rows_changed_after_their_fit_are_still_found(tmp_path) -> None:
    session = recorded(tmp_path, ("gyro-bias",))
    replay_session(Session.open(session.path))
    raw = session.path / "raw" / "gyro-bias.csv"
    text = raw.read_text()
    raw.write_text(text[: len(text) // 2] + text[len(text) // 2 :].replace("1", "2", 1))
    (session.path / "session.json").unlink()

    recovery = recover_session(session.path)

    assert any("changed since" in line for line in recovery.findings)
    problems, _ = recovery.session.verify()
    assert any("sha256" in problem for problem in problems)


def test_a_row_that_cannot_be_read_keeps_no_other_step_from_its_manifest(tmp_path) -> None:
    session = recorded(tmp_path, ("gyro-bias", "tumble"))
    replay_session(Session.open(session.path))
    raw = session.path / "raw" / "gyro-bias.csv"
    lines = raw.read_text().splitlines(keepends=True)
    raw.write_text("".join([*lines[:9], "0.08,oops,1,2\n", *lines[10:]]))
    (session.path / "session.json").unlink()

    recovery = recover_session(session.path)

    (finding,) = [line for line in recovery.findings if line.startswith("gyro-bias")]
    assert "a row cannot be read" in finding
    assert "gyro-bias.csv:10" in finding
    assert recovery.session.steps["gyro-bias"]["samples"] == len(lines) - 1
    assert recovery.session.steps["tumble"]["status"] == "complete"
    problems, _ = recovery.session.verify()
    assert len(problems) == 1
    assert "gyro-bias.csv:10" in problems[0]


def test_recovery_refuses_what_it_must_not_rewrite(tmp_path) -> None:
    session = recorded(tmp_path, ("gyro-bias",))
    path = session.path / "session.json"
    whole = path.read_bytes()
    with pytest.raises(SessionError, match="nothing to recover"):
        recover_session(session.path)
    newer = json.dumps({**json.loads(whole), "format_version": 9}).encode()
    path.write_bytes(newer)
    with pytest.raises(FormatVersionError):
        recover_session(session.path)
    assert path.read_bytes() == newer
    path.write_bytes(whole)

    recordings, _, _ = simulate_session(4, SHORT)
    recording = recordings["tumble"]
    writer = session.begin_step("tumble", recording.columns, recording.rate_hz, {})
    try:
        path.write_text("{")
        with pytest.raises(BeingRecordedError):
            recover_session(session.path)
        assert path.read_text() == "{"
        assert not (session.path / "session.json.damaged").exists()
    finally:
        writer.close()

    empty = Session.create(tmp_path, "empty")
    (empty.path / "session.json").write_text("{")
    with pytest.raises(SessionError, match="no raw"):
        recover_session(empty.path)


def test_the_rebuilt_manifest_says_how_it_was_made(tmp_path) -> None:
    session = recorded(tmp_path, ("minmax",))
    (session.path / "raw" / "notes.csv").write_text("a,b\n1,2\n")
    digest = hashlib.sha256((session.path / "raw" / "minmax.csv").read_bytes()).hexdigest()
    (session.path / "session.json").unlink()

    recovery = recover_session(session.path)

    recovered = manifest(recovery.session)["recovered"]
    assert recovered["findings"] == list(recovery.findings)
    assert any("raw/notes.csv names no step" in line for line in recovery.findings)
    assert set(recovery.session.steps) == {"minmax"}
    assert (session.path / "raw" / "notes.csv").exists()
    recovery.session.read_raw("minmax")
    assert hashlib.sha256((session.path / "raw" / "minmax.csv").read_bytes()).hexdigest() == digest


def test_a_session_from_before_fits_kept_options_says_what_it_could_not_rebuild(tmp_path) -> None:
    (example,) = (ROOT / "sessions").glob("*-example-bench")
    session = tmp_path / example.name
    shutil.copytree(example, session)
    before = json.loads((session / "session.json").read_text())
    (session / "session.json").unlink()

    recovery = recover_session(session)

    findings = dict(line.split(": ", 1) for line in recovery.findings)
    assert findings["gyro-scale"].endswith("older revisions keep no options: the defaults stand")
    assert "validated the tumble on 800 but" in findings["tumble-validation"]
    steps = recovery.session.steps
    assert steps["tumble-validation"]["status"] == "incomplete"
    assert steps["tumble-validation"]["samples"] == before["steps"]["tumble-validation"]["samples"]
    for step, record in before["steps"].items():  # what the revisions keep is as it was
        assert steps[step]["columns"] == record["columns"]
        if step != "tumble-validation":
            assert steps[step]["sha256"] == record["sha256"]
    assert recovery.session.verify()[0] == []
