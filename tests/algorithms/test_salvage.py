"""A step's damaged raw file, with no copy left: its readable rows are kept, nothing lost."""

import hashlib

import numpy as np
import pytest

from tests.algorithms.test_session import recorded_session
from tumblecal.algorithms.replay import replay_session
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import HashMismatchError, RawFileError, SessionError
from tumblecal.algorithms.session.salvage import salvage_step


def damaged(session: Session, step: str, damage) -> tuple[bytes, list[bytes]]:
    """Damage a step's raw file with `damage` (bytes -> bytes): the damaged file, and the
    original's row lines."""
    path = session.raw_path(step)
    original = path.read_bytes()
    path.write_bytes(damage(original))
    return path.read_bytes(), original.splitlines(keepends=True)[1:]


def test_a_file_cut_short_keeps_every_whole_row_and_the_file_as_it_was(tmp_path) -> None:
    session = recorded_session(tmp_path)
    cut, rows = damaged(session, "tumble", lambda content: content[:-37])
    with pytest.raises(RawFileError) as refused:
        Session.open(session.path).read_raw("tumble")
    assert f"`tumblecal recover {session.path} --step tumble`" in str(refused.value)
    salvage = salvage_step(Session.open(session.path), "tumble")
    assert (salvage.rows, salvage.left_out) == (2399, (2401,))
    assert salvage.kept_as.read_bytes() == cut  # the file as it was, byte for byte
    path = session.raw_path("tumble")
    assert path.read_bytes().splitlines(keepends=True)[1:] == rows[:-1]  # the rows, untouched
    reopened = Session.open(session.path)
    record = reopened.steps["tumble"]
    assert record["status"] == "complete"
    assert record["samples"] == 2399
    assert record["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    (kept,) = record["salvaged"]
    assert kept["rows_before"] == 2400
    assert kept["left_out_lines"] == [2401]
    assert kept["damage"].endswith("restore the file from a copy")
    problems, notes = reopened.verify()
    assert problems == []
    assert any(note.startswith("tumble: `tumblecal recover --step` kept") for note in notes)
    assert not any("in no step" in note for note in notes)  # the copy is the salvage's
    assert "tumble" in replay_session(reopened).fits
    with pytest.raises(SessionError, match="reads as it should: nothing to salvage"):
        salvage_step(reopened, "tumble")


def test_a_garbled_line_is_left_out_and_the_rows_after_it_are_kept(tmp_path) -> None:
    session = recorded_session(tmp_path)
    lines = session.raw_path("gyro-scale").read_bytes().splitlines(keepends=True)

    def garble(content: bytes) -> bytes:
        return b"".join([*lines[:11], b"\x00\xff3,4,,\n", *lines[11:]])

    _, rows = damaged(session, "gyro-scale", garble)
    salvage = salvage_step(Session.open(session.path), "gyro-scale")
    assert salvage.left_out == (12,)
    assert salvage.rows == len(rows)  # every row but the garbled line
    reopened = Session.open(session.path)
    assert session.raw_path("gyro-scale").read_bytes() == b"".join(lines)
    assert reopened.verify()[0] == []


def test_a_file_changed_after_capture_is_taken_as_it_is_now(tmp_path) -> None:
    """Lines lost whole (a copy stopped at a line's end) leave every row readable: the hash
    alone tells, and the rows left are what is kept."""
    session = recorded_session(tmp_path)
    lines = session.raw_path("minmax").read_bytes().splitlines(keepends=True)
    damaged(session, "minmax", lambda content: b"".join(lines[:500]))
    with pytest.raises(HashMismatchError):
        Session.open(session.path).read_raw("minmax")
    salvage = salvage_step(Session.open(session.path), "minmax")
    assert (salvage.rows, salvage.left_out) == (499, ())
    reopened = Session.open(session.path)
    np.testing.assert_array_equal(
        reopened.read_raw("minmax").data,
        np.loadtxt(b"".join(lines[1:500]).decode().splitlines(), delimiter=","),
    )
    # damaged again: the first copy stays, the second goes beside it
    damaged(reopened, "minmax", lambda content: content[:-5])
    again = salvage_step(Session.open(session.path), "minmax")
    assert again.kept_as.name == "minmax.csv.damaged.1"
    assert salvage.kept_as.read_bytes() == b"".join(lines[:500])
    assert len(Session.open(session.path).steps["minmax"]["salvaged"]) == 2


def test_a_file_with_no_readable_row_is_refused_and_left_as_it_is(tmp_path) -> None:
    session = recorded_session(tmp_path)
    cut, _ = damaged(session, "gyro-bias", lambda content: content[:20])  # a row begun
    with pytest.raises(SessionError, match="no readable row of gyro-bias"):
        salvage_step(Session.open(session.path), "gyro-bias")
    assert session.raw_path("gyro-bias").read_bytes() == cut
    assert not list(session.raw_path("gyro-bias").parent.glob("*.damaged*"))
