"""Capture into sessions: every row read is on disk, whatever ends the capture."""

import numpy as np
import pytest

from tests.sources import PulledAfter, RatesOnly, Silent
from tumblecal.algorithms.replay import session_options
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import SessionError
from tumblecal.algorithms.simulate import simulate_session
from tumblecal.algorithms.steps import StepOptions
from tumblecal.drivers.bno055_emulator import BNO055Chip, PtyBNO055
from tumblecal.drivers.bno055_uart import BNO055Uart
from tumblecal.drivers.capture import capture
from tumblecal.drivers.replay import ReplayedStep
from tumblecal.drivers.simulator import SimulatedBNO055
from tumblecal.drivers.source import PortError


def test_a_simulated_capture_is_complete_and_exact(tmp_path) -> None:
    source = SimulatedBNO055(seed=4, step="tumble", speed=40.0)
    session = Session.create(tmp_path, "sim", source.device())
    result = capture(source, session, "tumble", seconds=20.0)  # in half a second
    assert result.complete
    assert result.error is None
    reopened = Session.open(session.path)
    record = reopened.steps["tumble"]
    assert record["status"] == "complete"
    assert record["sha256"]
    table = reopened.read_raw("tumble")  # checks the hash
    # 20 s of the recording at 100 Hz, not 20 s of the wall clock's, nor a last read past them
    assert len(table.data) == result.samples == 2000
    assert table.data[-1, 0] - table.data[0, 0] == pytest.approx(20.0 - 0.01)
    expected = simulate_session(4)[0]["tumble"].data
    np.testing.assert_array_equal(table.data[:, 1:], expected[: len(table.data), 1:])


def test_a_pulled_cable_keeps_every_row_read(tmp_path) -> None:
    source = PulledAfter(seed=1, speed=10.0, good_reads=3)
    session = Session.create(tmp_path, "cable", source.device())
    kept: list[np.ndarray] = []
    result = capture(source, session, "tumble", seconds=50.0, on_block=kept.append)
    assert not result.complete
    assert isinstance(result.error, PortError)
    reopened = Session.open(session.path)
    assert reopened.steps["tumble"]["status"] == "incomplete"
    table = reopened.read_raw("tumble")
    np.testing.assert_array_equal(table.data, np.vstack(kept))
    assert result.samples == len(table.data) > 0


def test_a_pulled_cable_then_resume_continues_the_step_as_one_recording(tmp_path) -> None:
    source = PulledAfter(seed=1, speed=10.0, good_reads=3)
    session = Session.create(tmp_path, "cable", source.device())
    kept = capture(source, session, "tumble", seconds=50.0).samples
    silent = capture(Silent(seed=1, step="tumble"), session, "tumble", seconds=0.2, resume=True)
    assert (silent.samples, silent.added) == (kept, 0)  # a resume that got nothing changed nothing
    assert session.steps["tumble"]["status"] == "incomplete"
    assert "resumed_at_rows" not in session.steps["tumble"]["options"]
    # another sensor cannot continue it: its rows would join another calibration's
    other = SimulatedBNO055(seed=2, step="tumble", speed=10.0)
    with pytest.raises(
        SessionError,
        match=r"recorded from simulator \(seed 1\), this source is simulator \(seed 2\)",
    ):
        capture(other, session, "tumble", seconds=1.0, resume=True)
    again = SimulatedBNO055(seed=1, step="tumble", speed=10.0)  # reconnected: its clock restarts
    result = capture(again, session, "tumble", seconds=3.0, resume=True)
    assert result.complete
    reopened = Session.open(session.path)
    record = reopened.steps["tumble"]
    assert record["status"] == "complete"
    assert record["options"]["resumed_at_rows"] == [kept]
    table = reopened.read_raw("tumble")  # the hash covers the rows of both captures
    assert len(table.data) == record["samples"] == result.samples == kept + result.added
    assert result.added == 300  # 3 s of its own time
    steps = np.diff(table.data[:, 0])
    assert steps[kept - 1] == pytest.approx(1 / again.rate_hz)  # time goes on over the join
    assert np.all(steps > 0)
    np.testing.assert_array_equal(
        table.data[:kept, 1:], simulate_session(1)[0]["tumble"].data[:kept, 1:]
    )
    # complete, more rows are added after these: a join of its own
    more = capture(again, reopened, "tumble", seconds=1.0, resume=True)
    assert more.samples == kept + result.added + more.added
    assert more.added == 100
    assert Session.open(session.path).steps["tumble"]["options"]["added_at_rows"] == [
        kept + result.added
    ]


def test_a_resumed_simulator_goes_on_to_the_sides_it_had_not_reached(tmp_path) -> None:
    """Played from the start again, a resume would hold the first sides a second time."""
    session = Session.create(tmp_path, "sides", {"driver": "simulator"})
    first = capture(SimulatedBNO055(seed=1, step="six-position", speed=50.0), session,
                    "six-position", seconds=12.0)  # fmt: skip
    more = capture(SimulatedBNO055(seed=1, step="six-position", speed=50.0), session,
                   "six-position", seconds=12.0, resume=True)  # fmt: skip
    table = Session.open(session.path).read_raw("six-position")
    assert len(table.data) == first.samples + more.added
    expected = simulate_session(1)[0]["six-position"].data  # 24 s, looped
    looped = expected[np.arange(len(table.data)) % len(expected)]
    np.testing.assert_array_equal(table.data[:, 1:], looped[:, 1:])
    assert set(table.get("side")[:, 0]) == {0, 1, 2, 3, 4, 5, 6}
    assert np.all(np.diff(table.get("t_s")[:, 0]) > 0)


def test_a_resumed_replay_goes_on_after_the_rows_kept_and_ends_with_its_origin(tmp_path) -> None:
    origin = Session.create(tmp_path, "origin", {"driver": "simulator"})
    capture(SimulatedBNO055(seed=2, step="tumble", speed=400.0), origin, "tumble", 8.0)
    session = Session.create(tmp_path, "copy", {"driver": "simulator"})
    replayed = ReplayedStep(origin.path, "tumble", speed=50.0)
    kept = capture(replayed, session, "tumble", seconds=3.0).samples
    again = ReplayedStep(origin.path, "tumble", speed=50.0)
    result = capture(again, session, "tumble", seconds=60.0, resume=True)
    assert 0 < kept < result.samples
    copied, played = Session.open(session.path).read_raw("tumble"), origin.read_raw("tumble")
    np.testing.assert_array_equal(copied.data, played.data)  # each row once, and all of them
    done = capture(ReplayedStep(origin.path, "tumble", speed=50.0), session, "tumble", 60.0,
                   resume=True)  # fmt: skip
    assert (done.samples, done.added, done.ran_out) == (result.samples, 0, True)
    assert Session.open(session.path).steps["tumble"]["status"] == "complete"


def test_rests_and_turns_play_once_where_a_tumble_loops(tmp_path) -> None:
    steps = simulate_session(0)[0]
    session = Session.create(tmp_path, "once", {"driver": "simulator"})
    turns = capture(SimulatedBNO055(step="gyro-scale", speed=400.0), session, "gyro-scale", 4000)
    assert turns.complete
    assert turns.samples == len(steps["gyro-scale"].data)  # ended by itself, three turns once
    table = Session.open(session.path).read_raw("gyro-scale")
    np.testing.assert_array_equal(table.data, steps["gyro-scale"].data)
    tumble = capture(SimulatedBNO055(step="tumble", speed=400.0), session, "tumble", 80.0)
    assert tumble.samples > len(steps["tumble"].data)  # more of the same sphere
    times = Session.open(session.path).read_raw("tumble").get("t_s")[:, 0]
    assert np.all(np.diff(times) > 0)


def test_a_replayed_step_captures_the_same_rows(tmp_path) -> None:
    source = SimulatedBNO055(seed=2, step="gyro-bias", speed=50.0)
    first = Session.create(tmp_path, "first", source.device())
    capture(source, first, "gyro-bias", seconds=15.0)
    replayed = ReplayedStep(first.path, "gyro-bias", speed=None)
    second = Session.create(tmp_path, "second", replayed.device())
    result = capture(replayed, second, "gyro-bias", seconds=10.0)
    assert result.complete
    original = Session.open(first.path).read_raw("gyro-bias")
    copy = Session.open(second.path).read_raw("gyro-bias")
    assert copy.columns == original.columns
    np.testing.assert_array_equal(copy.data, original.data)
    assert Session.open(second.path).device["replayed_from"].endswith("-first/gyro-bias")


def test_a_paced_replay_releases_rows_as_they_fall_due(tmp_path) -> None:
    source = SimulatedBNO055(seed=2, step="gyro-bias", speed=50.0)
    session = Session.create(tmp_path, "paced", source.device())
    capture(source, session, "gyro-bias", seconds=10.0)
    now = [0.0]
    replay = ReplayedStep(
        session.path, "gyro-bias", speed=2.0, clock=lambda: now[0], sleep=lambda s: None
    )
    now[0] = 0.5  # 1 s of the recording at twice its pace: t_s 0.00 .. 1.00 at 100 Hz
    assert len(replay.read(0.05)) == 101
    assert len(replay.read(0.05)) == 0
    assert not replay.finished


def test_an_unknown_simulated_step_is_refused() -> None:
    with pytest.raises(Exception, match="no step 'wobble'"):
        SimulatedBNO055(step="wobble")


def test_tags_mark_the_rows_as_they_arrive(tmp_path) -> None:
    turn = [1.0]
    session = Session.create(tmp_path, "turns", {"driver": "simulator"})

    def on_block(rows: np.ndarray) -> None:
        turn[0] = 2.0  # every block after the first belongs to turn 2

    capture(
        RatesOnly(step="gyro-scale", speed=20.0), session, "gyro-scale", 6.0,
        on_block=on_block, tags={"turn": lambda: turn[0]},
    )  # fmt: skip
    table = Session.open(session.path).read_raw("gyro-scale")
    assert table.columns == ("t_s", "gx", "gy", "gz", "turn")
    turns = table.get("turn")[:, 0]
    assert turns[0] == 1.0
    assert turns[-1] == 2.0
    assert np.all(np.diff(turns) >= 0)
    # a source with its own column keeps it: no second `turn`
    own = Session.create(tmp_path, "own", {"driver": "simulator"})
    capture(
        SimulatedBNO055(step="gyro-scale", speed=20.0),
        own,
        "gyro-scale",
        4.0,
        tags={"turn": lambda: 9.0},
    )
    table = Session.open(own.path).read_raw("gyro-scale")
    assert table.columns == ("t_s", "gx", "gy", "gz", "turn")
    assert 9.0 not in table.get("turn")


def test_a_session_begun_on_the_simulated_ellipse_takes_the_chips_device(tmp_path) -> None:
    ellipse = SimulatedBNO055(seed=0, step="ellipse2d", speed=50.0)
    session = Session.create(tmp_path, "bench", ellipse.device())  # as the app makes it
    capture(ellipse, session, "ellipse2d", seconds=10.0)
    counts = (np.arange(40 * 9).reshape(40, 9) * 7) % 301 - 150
    with PtyBNO055(BNO055Chip(counts)) as chip:
        uart = BNO055Uart(chip.path)
        try:
            rest = capture(uart, session, "gyro-bias", seconds=0.3)
        finally:
            uart.close()
    assert rest.notes == ()
    reopened = Session.open(session.path)
    assert reopened.device["driver"] == "bno055-uart"
    assert reopened.steps["ellipse2d"]["options"]["device"] == ellipse.device()
    assert "device" not in reopened.steps["gyro-bias"]["options"]
    # the chip's steps are fitted in its units, never with the simulator's field
    assert session_options(reopened, "gyro-bias", StepOptions()).reference == {}
    assert (
        session_options(reopened, "ellipse2d", StepOptions()).reference
        == (ellipse.device()["reference"])
    )
    # a step from yet another source keeps its own device, used for its fit, and is said
    other = SimulatedBNO055(seed=3, step="tumble", speed=50.0)
    tumble = capture(other, reopened, "tumble", seconds=10.0)
    assert tumble.notes == (
        f"tumble came from simulator (seed 3), the session's other steps from bno055-uart on "
        f"{chip.path}: "
        "its calibration combines the two sensors (the step's options record its own device, "
        "and its fit uses that device's units)",
    )
    final = Session.open(session.path)
    assert final.device["driver"] == "bno055-uart"
    assert final.steps["tumble"]["options"]["device"] == other.device()
    assert session_options(final, "tumble", StepOptions()).reference == other.device()["reference"]
