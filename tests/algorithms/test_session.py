"""Session directories: crash safety, versions, immutable revisions, refusals."""

import errno
import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
import threading
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from tumblecal.algorithms.ellipsoid import fibonacci_sphere
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.replay import calibration_findings, fit_session, replay_session
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import (
    BeingRecordedError,
    FormatVersionError,
    HashMismatchError,
    ManifestError,
    RawFileError,
    SessionError,
    UnknownStepError,
    UnsafeSessionIdError,
)
from tumblecal.algorithms.session.names import check_session_id, new_session_id
from tumblecal.algorithms.simulate import simulate_session
from tumblecal.algorithms.steps import StepOptions

SHORT = {
    "six-position": 12.0,
    "minmax": 8.0,
    "gyro-bias": 3.0,
    "gyro-drift": 6.0,
    "gyro-scale": 6.0,
    "tumble": 24.0,
    "tumble-validation": 8.0,
}


def recorded_session(folder: Path, seed: int = 3) -> Session:
    steps, _, device = simulate_session(seed, SHORT)
    session = Session.create(folder, "test", device)
    for step, recording in steps.items():
        with session.begin_step(
            step, recording.columns, recording.rate_hz, {}, recording.options
        ) as writer:
            for row in recording.data[:3]:
                writer.append(row)  # sample by sample, as a capture does
            writer.append_block(recording.data[3:])
    return session


def test_completed_steps_record_count_and_hash(tmp_path) -> None:
    session = recorded_session(tmp_path)
    reopened = Session.open(session.path)
    record = reopened.steps["tumble"]
    assert record["status"] == "complete"
    table = reopened.read_raw("tumble")
    assert record["samples"] == len(table.data) == 2400
    assert table.columns == ("t_s", "ax", "ay", "az", "mx", "my", "mz", "gx", "gy", "gz")
    assert reopened.verify() == ([], [])


WRITER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from tumblecal.algorithms.session.directory import Session
    session = Session.create(Path(sys.argv[1]), "killed", {"driver": "test"})
    print(session.path, flush=True)
    writer = session.begin_step("tumble", ["t_s", "mx", "my", "mz"], 100.0, {"t_s": "s"})
    i = 0
    while True:
        writer.append([i / 100, i, -i, 2 * i])
        print(i + 1, flush=True)
        i += 1
""")


def test_a_killed_capture_keeps_every_flushed_row(tmp_path) -> None:
    process = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    assert process.stdout is not None
    path = Path(process.stdout.readline().strip())
    flushed = 0
    while flushed < 500:
        flushed = int(process.stdout.readline())
    process.send_signal(signal.SIGKILL)
    process.wait()
    session = Session.open(path)
    assert session.steps["tumble"]["status"] == "incomplete"
    table = session.read_raw("tumble")
    assert len(table.data) >= flushed
    i = np.arange(len(table.data))
    np.testing.assert_array_equal(table.data, np.column_stack([i / 100, i, -i, 2 * i]))
    # its rows are in the file though not yet in the manifest: the step is never begun again
    with pytest.raises(SessionError, match="already holds data"):
        session.begin_step("tumble", ["t_s", "mx", "my", "mz"], 100.0, {})


def test_more_is_added_to_a_complete_tumble_and_a_rest_is_refused(tmp_path) -> None:
    """A gap in the coverage: rows go on after the recorded ones, the step is incomplete while
    they come (a crash leaves a capture to resume, never a stale hash) and complete after."""
    session = recorded_session(tmp_path)
    path = session.raw_path("tumble")
    before = path.read_bytes()
    recorded = session.read_raw("tumble")
    columns = list(recorded.columns)
    with Session.open(session.path).resume_step("tumble", columns):
        pass  # nothing came: the step is as it was
    assert path.read_bytes() == before
    assert Session.open(session.path).verify() == ([], [])
    more = recorded.data[:50].copy()
    more[:, 0] += recorded.data[-1, 0] + 0.01
    writer = Session.open(session.path).resume_step("tumble", columns)
    writer.append_block(more[:20])
    middle = Session.open(session.path).steps["tumble"]
    assert (middle["status"], middle["sha256"]) == ("incomplete", None)
    assert Session.open(session.path).being_recorded("tumble")  # resumable once it ends
    writer.append_block(more[20:])
    writer.close()
    reopened = Session.open(session.path)
    record = reopened.steps["tumble"]
    assert record["status"] == "complete"
    assert record["options"]["added_at_rows"] == [len(recorded.data)]
    assert path.read_bytes().startswith(before)
    np.testing.assert_array_equal(reopened.read_raw("tumble").data[-50:], more)
    assert record["samples"] == len(recorded.data) + 50
    assert reopened.verify() == ([], [])
    for step in ("gyro-bias", "gyro-drift"):
        with pytest.raises(SessionError, match=f"a {step} continued after a pause"):
            reopened.resume_step(step, list(reopened.read_raw(step).columns))
    # turns marked in the app are added to there, and those a headless capture found, headless
    marked = list(reopened.read_raw("gyro-scale").columns)
    with pytest.raises(SessionError, match="its turns were marked with t in the app"):
        reopened.resume_step("gyro-scale", [name for name in marked if name != "turn"])
    headless = Session.create(tmp_path / "headless", "turns", {})
    with headless.begin_step("gyro-scale", ["t_s", "gx", "gy", "gz"], 100.0, {}) as writer:
        writer.append_block(np.zeros((10, 4)))
    with pytest.raises(SessionError, match=r"add to it headless \(`tumblecal capture gyro-scale"):
        Session.open(headless.path).resume_step("gyro-scale", ["t_s", "gx", "gy", "gz", "turn"])


def test_a_calibration_of_data_since_resumed_is_noted_as_stale(tmp_path) -> None:
    columns = ["t_s", "mx", "my", "mz"]
    directions = fibonacci_sphere(200)
    session = Session.create(tmp_path, "stale", {})
    writer = session.begin_step("minmax", columns, 10.0, {})
    writer.append_block(np.column_stack([np.arange(100) / 10, 500 * directions[::2]]))
    writer.close(complete=False)  # the cable pulled
    replay_session(Session.open(session.path))
    assert calibration_findings(Session.open(session.path)) == ([], [])
    with Session.open(session.path).resume_step("minmax", columns) as more:
        more.append_block(np.column_stack([np.arange(100, 200) / 10, 500 * directions[1::2]]))
    problems, notes = calibration_findings(Session.open(session.path))
    assert problems == []
    assert notes == [
        "calibration.json is of revision 0001, fitted before raw/minmax.csv changed (resumed, "
        f"recorded again or salvaged): `tumblecal replay {session.id}` writes it again"
    ]


def test_a_calibration_older_than_its_validation_tumble_is_noted_as_stale(tmp_path) -> None:
    recordings, _, device = simulate_session(6, SHORT)
    session = Session.create(tmp_path, "stale", device)
    tumble, held = recordings["tumble"], recordings["tumble-validation"]
    with session.begin_step("tumble", tumble.columns, tumble.rate_hz, {}) as writer:
        writer.append_block(tumble.data)
    replay_session(Session.open(session.path))  # validated on held-out time blocks
    writer = session.begin_step("tumble-validation", held.columns, held.rate_hz, {})
    writer.append_block(held.data[:400])
    writer.close(complete=False)  # the cable pulled
    stale = (
        "calibration.json is of revision 0001, fitted before tumble-validation was recorded (it "
        f"validated on a held-out part): `tumblecal replay {session.id}` writes it again"
    )
    assert calibration_findings(Session.open(session.path)) == ([], [stale])
    replay_session(Session.open(session.path))  # now on the validation tumble
    assert calibration_findings(Session.open(session.path)) == ([], [])
    with Session.open(session.path).resume_step("tumble-validation", held.columns) as more:
        more.append_block(held.data[400:])
    assert calibration_findings(Session.open(session.path)) == (
        [],
        [
            "calibration.json is of revision 0002, fitted before raw/tumble-validation.csv "
            "changed (resumed, recorded again or salvaged): "
            f"`tumblecal replay {session.id}` writes it again"
        ],
    )


def test_turns_the_rests_bias_fails_say_so(tmp_path) -> None:
    """A rest reading 50 dps about z (another unit, or another sensor) leaves both turns
    turning about z at 50 dps as they end; each turn's own rest fits them, and the failure
    says so, with the bias that was used."""
    rng = np.random.default_rng(0)
    session = Session.create(tmp_path, "bias", {})
    rest = np.column_stack([np.arange(500) / 100, rng.normal([0, 0, 800], 2, (500, 3))])
    with session.begin_step("gyro-bias", ["t_s", "gx", "gy", "gz"], 100.0, {}) as writer:
        writer.append_block(rest)
    turns = []
    for number, axis in ((1, 0), (2, 1)):
        rates = np.zeros((450, 3))
        rates[120:320, axis] = 90.0 * 16  # 180 deg at the BNO055's 16 counts/dps
        turns.append(np.column_stack([np.arange(450) / 100, rates, np.full(450, number)]))
    columns = ["t_s", "gx", "gy", "gz", "turn"]
    with session.begin_step("gyro-scale", columns, 100.0, {}) as writer:
        writer.append_block(np.vstack(turns))
    replay = replay_session(Session.open(session.path))
    assert "gyro-bias" in replay.fits
    why = replay.failed["gyro-scale"]
    assert why.startswith("the turn about z (at -224.5 deg, 50.0 dps) and z (")
    assert "still turning when its recording ended" in why
    assert "(or the bias given is off by that rate)" in why
    assert "with gyro-bias's bias of" in why
    assert ", 50 dps" in why
    assert "each turn's own rest before it gives a fit" in why


def test_a_write_the_disk_refuses_leaves_the_old_file_whole_and_no_copy(tmp_path) -> None:
    """Past RLIMIT_FSIZE the OS refuses the write as a full disk would (in a process of its own,
    as the limit is the process's)."""
    target = tmp_path / "session.json"
    target.write_text("old\n")
    script = textwrap.dedent(
        f"""
        import resource, signal, sys
        from pathlib import Path
        from tumblecal.algorithms.session.errors import StorageError
        from tumblecal.algorithms.session.files import atomic_write_text
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1000, resource.RLIM_INFINITY))
        try:
            atomic_write_text(Path({str(target)!r}), "x" * 5000)
        except StorageError as error:
            sys.exit(str(error))
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert "session.json: cannot be written (File too large)" in result.stderr
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["session.json"]


def test_a_mount_that_cannot_sync_a_folder_still_records(tmp_path, monkeypatch) -> None:
    real_fsync = os.fsync
    folder_error = [errno.EINVAL]  # as some CIFS and FUSE mounts answer for a folder

    def fsync(descriptor: int) -> None:
        if stat.S_ISDIR(os.fstat(descriptor).st_mode):
            raise OSError(folder_error[0], os.strerror(folder_error[0]))
        real_fsync(descriptor)

    monkeypatch.setattr(os, "fsync", fsync)
    session = recorded_session(tmp_path)
    replay_session(session)
    assert Session.open(session.path).verify() == ([], [])
    folder_error[0] = errno.EIO  # a real failure is still one
    with pytest.raises(SessionError, match="Input/output error"):
        Session.create(tmp_path, "eio", {})


def test_a_step_that_got_no_row_can_be_recorded_again(tmp_path) -> None:
    session = Session.create(tmp_path, "empty", {})
    session.begin_step("minmax", ["mx", "my", "mz"], 10.0, {})  # then killed before any row
    reopened = Session.open(session.path)
    with reopened.begin_step("minmax", ["mx", "my", "mz"], 10.0, {}) as writer:
        writer.append([1.0, 2.0, 3.0])
    assert len(Session.open(session.path).read_raw("minmax").data) == 1
    reopened.discard_empty_step("minmax")  # a step with rows is never discarded
    assert "minmax" in Session.open(session.path).steps


def test_two_processes_recording_into_one_session_keep_both_steps(tmp_path) -> None:
    # two handles on one session, as two captures in two SSH tabs have
    first = Session.create(tmp_path, "two", {})
    second = Session.open(first.path)
    rates = np.arange(30.0).reshape(10, 3)
    with first.begin_step("gyro-drift", ["gx", "gy", "gz"], 10.0, {}) as drift:
        drift.append_block(rates)
        with second.begin_step("gyro-bias", ["gx", "gy", "gz"], 10.0, {}) as bias:
            bias.append_block(rates[:5])
        drift.append_block(rates)  # the drift ends after the bias, and keeps it
    final = Session.open(first.path)
    assert {step: record["samples"] for step, record in final.steps.items()} == {
        "gyro-drift": 20,
        "gyro-bias": 5,
    }
    assert {record["status"] for record in final.steps.values()} == {"complete"}
    assert final.verify() == ([], [])
    assert set(first.steps) == set(second.steps) == {"gyro-drift", "gyro-bias"}


def test_a_step_being_recorded_is_left_to_its_writer(tmp_path) -> None:
    first = Session.create(tmp_path, "same", {})
    second = Session.open(first.path)
    columns = ["mx", "my", "mz"]
    writer = first.begin_step("minmax", columns, 10.0, {})  # begun, no row yet
    assert second.being_recorded("minmax") is False  # `second` has not seen it yet
    second.reload()
    assert second.being_recorded("minmax")
    second.discard_empty_step("minmax")  # holds no row, but is not abandoned
    assert "minmax" in Session.open(first.path).steps
    with pytest.raises(BeingRecordedError, match="being recorded by another tumblecal"):
        second.begin_step("minmax", columns, 10.0, {})
    writer.append([1.0, 2.0, 3.0])
    assert not second.resumable("minmax")
    with pytest.raises(BeingRecordedError, match="let that capture end"):
        second.resume_step("minmax", columns)
    assert second.verify()[1] == ["minmax is being recorded now: its last rows are still coming"]
    _fits, notes, failed = fit_session(second, StepOptions())
    assert notes == [
        "minmax: still being recorded; fitted the 1 rows it holds so far (replay again once "
        "that capture ends)"
    ]
    # too few rows to fit yet: the failure says why there are so few
    assert failed["minmax"].endswith(
        " (minmax is still being recorded: replay again once that capture ends)"
    )
    writer._handle.close()  # the capture is killed: the OS lets go of its lock
    assert second.resumable("minmax")
    with second.resume_step("minmax", columns) as more:
        more.append([4.0, 5.0, 6.0])
    np.testing.assert_array_equal(
        Session.open(first.path).read_raw("minmax").data, [[1, 2, 3], [4, 5, 6]]
    )


def test_a_reload_from_another_thread_waits_for_a_change_to_be_written(tmp_path) -> None:
    # the app's home screen re-reads the session while its capture worker closes a step
    session = Session.create(tmp_path, "threads", {})
    writer = session.begin_step("minmax", ["mx", "my", "mz"], 10.0, {})
    writer.append([1.0, 2.0, 3.0])
    closing, reloaded = threading.Event(), threading.Event()
    real_save = session.save_manifest

    def slow_save() -> None:  # the close has changed the record and is about to write it
        closing.set()
        assert not reloaded.wait(0.3)  # the reload waits meanwhile
        real_save()

    session.save_manifest = slow_save  # type: ignore[method-assign]
    screen = threading.Thread(target=lambda: (closing.wait(), session.reload(), reloaded.set()))
    screen.start()
    writer.close()
    screen.join()
    assert reloaded.is_set()
    assert session.steps["minmax"]["status"] == "complete"
    assert Session.open(session.path).steps["minmax"]["status"] == "complete"


def test_a_raw_file_the_manifest_lost_is_never_written_over(tmp_path) -> None:
    session = Session.create(tmp_path, "lost", {})
    lost = session.path / "raw" / "gyro-bias.csv"
    lost.write_text("gx,gy,gz\n1,2,3\n")  # rows a manifest lost (two writers before the lock)
    with pytest.raises(SessionError, match=r"manifest but holds a file: move it aside"):
        session.begin_step("gyro-bias", ["gx", "gy", "gz"], 10.0, {})
    assert lost.read_text() == "gx,gy,gz\n1,2,3\n"
    assert "gyro-bias" not in Session.open(session.path).steps
    (note,) = session.verify()[1]
    assert note.startswith("raw/gyro-bias.csv is in no step of the manifest")


def test_rows_another_process_appends_are_read_as_they_come_in_whole_lines(tmp_path) -> None:
    session = Session.create(tmp_path, "tail", {})
    writer = session.begin_step("minmax", ["mx", "my", "mz"], 10.0, {})
    writer.append_block(np.arange(6.0).reshape(2, 3))

    def write(data: bytes) -> None:  # as the writer's process does, a line in two parts at times
        writer._handle.write(data)
        writer._handle.flush()

    write(b"6,7")
    reader = Session.open(session.path)
    table = reader.read_raw("minmax")
    tail = reader.tail_raw("minmax", table)
    assert len(table.data) == 2
    assert len(tail.read()) == 0
    write(b",8\n9,10,11\n")
    np.testing.assert_array_equal(tail.read(), [[6, 7, 8], [9, 10, 11]])
    assert len(tail.read()) == 0
    write(b"12,x,14\n")
    with pytest.raises(RawFileError, match=r"minmax\.csv:6: not a row of 3 numbers"):
        tail.read()


def test_an_interrupted_last_line_is_dropped_and_said(tmp_path) -> None:
    session = Session.create(tmp_path, "cut", {})
    writer = session.begin_step("minmax", ["mx", "my", "mz"], 10.0, {})
    writer.append_block(np.arange(30.0).reshape(10, 3))
    writer._handle.write(b"1,2")  # a crash in the middle of a line
    writer._handle.flush()
    table = Session.open(session.path).read_raw("minmax")
    assert len(table.data) == 10
    assert "cut short" in table.notes[0]


def test_an_interrupted_capture_resumes_after_its_rows(tmp_path) -> None:
    columns = ["t_s", "mx", "my", "mz"]
    session = Session.create(tmp_path, "resume", {})
    writer = session.begin_step("minmax", columns, 10.0, {})
    writer.append_block(np.arange(40.0).reshape(10, 4))
    writer._handle.write(b"1,2")  # then a crash in the middle of a line
    writer._handle.close()
    reopened = Session.open(session.path)
    with pytest.raises(SessionError, match="recorded with columns t_s,mx,my,mz"):
        reopened.resume_step("minmax", ["t_s", "ax", "ay", "az"])
    with reopened.resume_step("minmax", columns) as more:
        assert more.samples == 10
        np.testing.assert_array_equal(more.last_row, [36, 37, 38, 39])
        more.append_block(np.arange(40.0, 60.0).reshape(5, 4))
    final = Session.open(session.path)
    record = final.steps["minmax"]
    assert record["status"] == "complete"
    assert record["samples"] == 15
    assert record["options"]["resumed_at_rows"] == [10]
    assert "line 12 was cut short" in record["options"]["dropped"][0]
    np.testing.assert_array_equal(final.read_raw("minmax").data, np.arange(60.0).reshape(15, 4))
    assert final.verify() == ([], [])
    with pytest.raises(SessionError, match="turn cut short"):
        final.resume_step("gyro-scale", columns)


def test_a_calibration_its_schema_refuses_is_never_written(tmp_path) -> None:
    session = recorded_session(tmp_path)
    replay_session(session)
    before = (session.path / "calibration.json").read_text()
    broken = json.loads(before)
    broken["sensors"]["mag"]["b"] = [1.0]
    with pytest.raises(SessionError, match="sensors/mag/b"):
        session.write_calibration(broken)
    assert (session.path / "calibration.json").read_text() == before


def test_replays_add_revisions_and_never_change_earlier_ones(tmp_path) -> None:
    session = recorded_session(tmp_path)
    first = replay_session(session)
    snapshot = {
        p: p.read_bytes() for p in (session.path / "fits" / "0001").rglob("*") if p.is_file()
    }
    second = replay_session(Session.open(session.path))
    assert (first.revision, second.revision) == ("0001", "0002")
    assert all(p.read_bytes() == content for p, content in snapshot.items())
    calibration = json.loads((session.path / "calibration.json").read_text())
    assert calibration["revision"] == "0002"
    assert set(calibration["sensors"]) == {"accel", "mag", "gyro"}


def test_a_replay_stopped_while_it_writes_its_revision_leaves_none_of_it(
    tmp_path, monkeypatch
) -> None:
    """A Ctrl-C lands where the time goes: in formatting the residual tables."""
    session = recorded_session(tmp_path)
    replay_session(session)
    before = sorted(p.name for p in (session.path / "fits").iterdir())

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("tumblecal.algorithms.session.directory.format_rows", interrupted)
    with pytest.raises(KeyboardInterrupt):
        replay_session(Session.open(session.path))
    assert sorted(p.name for p in (session.path / "fits").iterdir()) == before == ["0001"]


def test_a_step_that_cannot_be_fitted_keeps_none_of_the_others_from_theirs(tmp_path) -> None:
    steps, _, device = simulate_session(3, SHORT)
    session = Session.create(tmp_path, "partial", device)
    six = steps["six-position"]
    sides = six.columns.index("side")
    three_sides = six.data[np.isin(six.data[:, sides], [0, 1, 2, 3])]  # +x -x +y, and moves
    for step, rows in (("six-position", three_sides), ("gyro-bias", steps["gyro-bias"].data)):
        with session.begin_step(step, steps[step].columns, steps[step].rate_hz, {}) as writer:
            writer.append_block(rows)
    replay = replay_session(session)
    assert list(replay.failed) == ["six-position"]
    assert "all six sides" in replay.failed["six-position"]
    assert "-y" in replay.failed["six-position"]
    assert list(replay.fits) == ["gyro-bias"]
    calibration = json.loads((session.path / "calibration.json").read_text())
    assert set(calibration["sensors"]) == {"gyro"}
    assert sorted(p.name for p in (session.path / "fits" / replay.revision).glob("*.json")) == [
        "gyro-bias.json"
    ]
    assert "1 step(s) not fitted (six-position: " in replay.failure_summary()
    # with no step that fits, the replay is refused and writes nothing
    only_bad = Session.create(tmp_path, "bad", device)
    with only_bad.begin_step("six-position", six.columns, six.rate_hz, {}) as writer:
        writer.append_block(three_sides)
    with pytest.raises(CalibrationError, match=r"^six-position: .*all six sides"):
        replay_session(only_bad)
    assert only_bad.revisions() == []


def test_newer_versions_are_refused_and_older_migrated(tmp_path) -> None:
    session = recorded_session(tmp_path)
    manifest = json.loads((session.path / "session.json").read_text())
    (session.path / "session.json").write_text(json.dumps({**manifest, "format_version": 2}))
    with pytest.raises(FormatVersionError, match=r"version 2.*version 1"):
        Session.open(session.path)
    old = {
        **manifest,
        "format_version": 0,
        "steps": {step: record["raw"] for step, record in manifest["steps"].items()},
    }
    (session.path / "session.json").write_text(json.dumps(old))
    migrated = Session.open(session.path)
    assert migrated.manifest["migrated_from"] == 0
    assert migrated.steps["tumble"]["status"] == "incomplete"
    assert len(migrated.read_raw("tumble").data) == 2400


def test_bad_sessions_are_refused_with_the_reason(tmp_path) -> None:
    session = recorded_session(tmp_path)
    manifest_path = session.path / "session.json"
    manifest = json.loads(manifest_path.read_text())
    for raw in ("../../outside.csv", "/etc/passwd", "raw/../../x.csv"):
        steps = {**manifest["steps"], "tumble": {**manifest["steps"]["tumble"], "raw": raw}}
        manifest_path.write_text(json.dumps({**manifest, "steps": steps}))
        with pytest.raises(ManifestError, match="outside"):
            Session.open(session.path)
    manifest_path.write_text(json.dumps({**manifest, "steps": {"dance": {"raw": "raw/x.csv"}}}))
    with pytest.raises(UnknownStepError, match="dance"):
        Session.open(session.path)
    manifest_path.write_text("{not json")
    with pytest.raises(ManifestError, match="not valid JSON"):
        Session.open(session.path)
    manifest_path.write_text(" " * (2 * 1024 * 1024))
    with pytest.raises(ManifestError, match="too large"):
        Session.open(session.path)
    for bad in ("../etc", "20261213T101500Z-a/b", "x; rm -rf", ""):
        with pytest.raises(UnsafeSessionIdError):
            check_session_id(bad)
    for label in ("my bench", "café", "-x"):  # a label the message's rule refuses, as it says
        with pytest.raises(UnsafeSessionIdError, match="up to 64 ASCII letters, digits"):
            new_session_id(label)


def test_edited_raw_files_name_the_file_and_line(tmp_path) -> None:
    session = recorded_session(tmp_path)
    raw = session.path / "raw" / "gyro-bias.csv"
    lines = raw.read_text().splitlines(keepends=True)
    edited = lines.copy()
    edited[9] = "1,2,oops,4\n"
    raw.write_text("".join(edited))
    with pytest.raises(RawFileError, match=r"gyro-bias\.csv:10"):
        session.read_raw("gyro-bias")
    edited[9] = lines[9].replace("1", "2", 1) if "1" in lines[9] else "9" + lines[9]
    raw.write_text("".join(edited))
    with pytest.raises(HashMismatchError, match="changed after capture"):
        session.read_raw("gyro-bias")
    raw.write_text("".join(lines)[:-3])
    with pytest.raises(RawFileError, match="cut short"):
        session.read_raw("gyro-bias")


def test_sessions_made_in_the_same_second_get_the_next_free_stamp(tmp_path) -> None:
    moment = datetime(2026, 12, 14, 4, 15, 0, tzinfo=UTC)
    first = Session.create(tmp_path, "bench", now=moment)
    second = Session.create(tmp_path, "bench", now=moment)  # `n` in the app, or a script
    assert first.id == "20261214T041500Z-bench"
    assert second.id == "20261214T041501Z-bench"
    assert sorted(path.name for path in tmp_path.iterdir()) == [first.id, second.id]
