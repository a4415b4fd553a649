"""The Textual app driven as a person drives it: keys at 80x24, on the simulated BNO055."""

import asyncio
import contextlib
import itertools
import json
import os
import re
import shutil
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from textual.widgets import Sparkline, Static

from tests.conftest import run_cli
from tests.real_data import ROOT
from tests.sources import (
    FaultsAfter,
    FieldChangesAfter,
    InUnits,
    PulledAfter,
    RatesOnly,
    Silent,
    adafruit_loop,
    circuitpython_loop,
)
from tumblecal.algorithms.gyro import gyro_drift, integrated_angle_deg
from tumblecal.algorithms.live_quality import (
    LiveQuality,
    holds_count,
    live_holds,
    live_quality,
)
from tumblecal.algorithms.local_field import local_field
from tumblecal.algorithms.replay import Replay
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.names import column_unit
from tumblecal.algorithms.simulate import (
    BNO055_COUNTS,
    gyro_counts,
    simulate_session,
    simulate_tumble,
    simulated_gyro,
    turn_rates,
)
from tumblecal.algorithms.six_position import fit_accel_axes
from tumblecal.algorithms.steps import StepFit
from tumblecal.algorithms.thinned import MAX_KEPT
from tumblecal.algorithms.tumble import TumbleOptions
from tumblecal.algorithms.tumble_rows import SETTLED_HOLDS
from tumblecal.drivers import pipe_stream
from tumblecal.drivers.bno055_emulator import BNO055Chip, PtyBNO055
from tumblecal.drivers.bno055_uart import BNO055Uart
from tumblecal.drivers.capture import capture
from tumblecal.drivers.replay import ReplayedStep
from tumblecal.drivers.serial_lines import SerialLines
from tumblecal.drivers.simulator import SimulatedBNO055
from tumblecal.drivers.source import PortError
from tumblecal.tui.app import HomeScreen, TumblecalApp, summary
from tumblecal.tui.capture_commands import step_opener
from tumblecal.tui.capture_screen import NORM_HISTORY, CaptureScreen, RowBatch
from tumblecal.tui.cli import build_parser
from tumblecal.tui.plots import LABEL_WIDTH, PLOT_ROWS, allan_plot, plot_cells
from tumblecal.tui.report import RESULT_WIDTH, step_results
from tumblecal.tui.step_guide import GUIDES
from tumblecal.tui.step_quality import PLOT_TITLES
from tumblecal.tui.widgets import CoverageMap, Readout, ScatterPlot, StepQuality


async def until(pilot, condition: Callable[[], bool], timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out: {status(pilot.app)}"
        await pilot.pause(0.05)


async def open_step(pilot, step: str) -> None:
    """Arrow keys to the step's row of the home screen, then enter, as a person would."""
    table = pilot.app.screen.query_one("#steps")
    moves = list(GUIDES).index(step) - table.cursor_row
    await pilot.press(*(["down"] * moves if moves > 0 else ["up"] * -moves), "enter")
    assert pilot.app.screen.step == step


async def record(pilot, step: str, samples: int) -> None:
    """Open a step from the home screen, record it past `samples`, and stop, as a person would."""
    await open_step(pilot, step)
    await pilot.press("space")
    await until(pilot, lambda: pilot.app.screen.samples > samples)
    await pilot.press("space")
    await until(pilot, lambda: "samples recorded (complete)" in status(pilot.app))


def status(app) -> str:
    return str(app.screen.query_one("#status").render())


def notifications(app) -> list[str]:
    """The messages the app notifies from now on, kept instead of shown."""
    notes: list[str] = []
    app.notify = lambda message, **kw: notes.append(message)  # type: ignore[method-assign]
    return notes


def simulator(step: str, _stop: object = None) -> SimulatedBNO055:
    return SimulatedBNO055(seed=3, step=step, speed=60.0)


def test_record_a_tumble_watch_coverage_and_fit(tmp_path) -> None:
    async def drive() -> int:
        app = TumblecalApp(simulator, tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            assert isinstance(app.screen, HomeScreen)
            await open_step(pilot, "tumble")
            assert isinstance(app.screen, CaptureScreen)
            assert app.screen.step == "tumble"
            await pilot.press("space")
            mag = app.screen.query_one("#map-mag", CoverageMap)
            await until(pilot, lambda: mag.summary.get("sections_share", 0) > 0.9)
            # the count line, then accel, mag and gyro: the readout grew to show them all
            assert app.screen.query_one(Readout).size.height == 4
            # the live fit error is the simulator's noise, 1% of the field per axis
            await until(pilot, lambda: mag.quality is not None)
            assert mag.quality is not None
            assert 0.5 < mag.quality.fit_error_pct < 2.0
            assert f"fit {mag.quality.fit_error_pct:.1f}%" in str(mag.render())
            # the simulated field holds still: its drift is small and shown plainly
            await until(pilot, lambda: mag.quality.drift_pct is not None)
            assert abs(mag.quality.drift_pct) < 1.0
            assert not mag.quality.drifting
            assert "2nd half vs 1st" in str(mag.render())
            # the accelerometer's: where it was held still, which its default fit rests on
            accel = app.screen.query_one("#map-accel", CoverageMap)
            await until(pilot, lambda: (accel.holds or 0) >= SETTLED_HOLDS)
            assert f"held still in {accel.holds} places, enough" in str(accel.render())
            assert accel.quality is None
            await pilot.press("space")
            await until(pilot, lambda: "samples recorded (complete)" in status(app))
            # stopped, the count is of every row recorded, as the fit will find them
            raw = app.bench.session.read_raw("tumble")
            held = live_holds(
                raw.data[:, [raw.columns.index(a) for a in ("ax", "ay", "az")]], 100.0
            )
            assert accel.holds == held
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0001" in status(app))
            result = str(app.screen.query_one("#result").render())
            lines = result.splitlines()
            assert lines[0] == "revision 0001, tumble:"
            assert any(line.split()[0] == "accel" and "validation" in line for line in lines)
            assert any(line.split()[0] == "mag" and "validation" in line for line in lines)
            assert any("dip" in line for line in lines)
            # the gyroscope too, from the turns between the holds, near the simulator's scale
            (gyro,) = [line for line in lines if line.split()[0] == "gyro"]
            found = [float(v) for v in re.findall(r"[xyz] (\d\.\d{4})", gyro)]
            _, truth, _ = simulate_session(3)
            expected = 1 / np.array(truth["sensors"]["gyro"]["scale"])
            assert "gyro-tumble" in gyro
            assert np.abs(np.array(found) / expected - 1).max() < 0.005
            at = lines.index(gyro)
            assert lines[at + 2].strip().startswith("gravity after")
            assert all(len(line) <= RESULT_WIDTH for line in lines[at : at + 3])  # unwrapped
            await pilot.press("escape")
            assert isinstance(app.screen, HomeScreen)
            table = app.screen.query_one("#steps")
            assert table.get_row("tumble")[1] == "complete"
            assert re.fullmatch(r"accel \d\.\d\d  mag \d\.\d\d", table.get_row("tumble")[3])
            assert app.bench.session is not None
            first = app.bench.session.steps["tumble"]["samples"]
            await pilot.press("enter", "space")  # the tumble again: more rows, after the first
            await until(pilot, lambda: "adding to the rows recorded" in status(app))
            await until(pilot, lambda: app.screen.samples > first + 200)
            await pilot.press("space")
            await until(pilot, lambda: "samples recorded (complete)" in status(app))
            return first

    first = asyncio.run(drive())
    (folder,) = tmp_path.iterdir()
    session = Session.open(folder)
    assert session.device["driver"] == "simulator"
    assert (folder / "calibration.json").is_file()
    assert len(session.read_raw("tumble").data) == session.steps["tumble"]["samples"] > first
    assert session.steps["tumble"]["options"]["added_at_rows"] == [first]


def test_m_compares_every_method_on_the_tumble_and_writes_nothing(tmp_path) -> None:
    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "gyro-bias")
            assert not app.screen.check_action("methods", ())  # no tumble on this screen
            await pilot.press("escape")
            await record(pilot, "tumble", 3000)
            await pilot.press("m")
            await until(pilot, lambda: "nothing written" in status(app))
            lines = str(app.screen.query_one("#result").render()).splitlines()
            assert lines[0].endswith("'s tumble by each method, each on the same samples:")
            rows = [line.split() for line in lines if line.split()[:1] in (["accel"], ["mag"])]
            assert [row[1] for row in rows] == ["default", "default"]
            assert sum(len(line.split()) >= 3 for line in lines[2:]) == 8 + 2  # 4 methods x 2

    asyncio.run(drive())
    (folder,) = tmp_path.iterdir()
    assert not (folder / "fits").exists()


# The drift compares a recording's halves: a change at row A reads whole while most pairs are of
# a changed second half and a steady first, from about 1.4 A rows to 4 A, and the fit after `f`
# warns of it only if the recording stopped inside that window too. At 2000 rows a second the
# live refit (once a second) first lands in it at 2 s, leaving the stop 2 s to spare on a busy
# machine; at 6000 a second it left a few tenths.
LIVE_DRIFT_SPEED = 20.0


async def record_a_tumble_until(pilot, seen: Callable[[LiveQuality], bool]) -> CoverageMap:
    """Open the tumble and record until the magnetometer's live quality shows `seen`."""
    await open_step(pilot, "tumble")
    await pilot.press("space")
    mag = pilot.app.screen.query_one("#map-mag", CoverageMap)
    await until(pilot, lambda: mag.quality is not None and seen(mag.quality))
    return mag


async def fit(pilot, revision: str = "0001") -> str:
    """Press `f`, wait for the fit to be written as `revision`, and return the step's results
    as shown."""
    await pilot.press("f")
    await until(pilot, lambda: f"fitted: revision {revision}" in status(pilot.app))
    return str(pilot.app.screen.query_one("#result").render())


async def stop_and_fit(pilot) -> str:
    """Stop recording, press `f`, and return the step's results as shown."""
    await pilot.press("space")
    await until(pilot, lambda: "samples recorded (complete)" in status(pilot.app))
    return await fit(pilot)


def test_a_field_that_changes_while_recording_is_shown_live(tmp_path) -> None:
    # iron moves beside the bench 20 s into the tumble: the field reads 12% weaker from then on
    def source(step: str, _stop: object = None) -> SimulatedBNO055:
        return FieldChangesAfter(seed=3, step=step, speed=LIVE_DRIFT_SPEED, after=2000, factor=0.88)

    async def drive() -> None:
        async with TumblecalApp(source, tmp_path).run_test(size=(80, 24)) as pilot:
            mag = await record_a_tumble_until(pilot, lambda quality: quality.drifting)
            assert mag.quality is not None
            assert mag.quality.drift_pct is not None
            assert -14 < mag.quality.drift_pct < -8
            assert f"field changed {mag.quality.drift_pct:+.0f}%, start again" in str(mag.render())
            shown = await stop_and_fit(pilot)
            assert "weaker in the second half of the recording" in shown
            # at 80x24 the numbers come first, the warnings below them, and up/down scroll there
            assert "warnings below (up, down)" in status(pilot.app)
            lines = shown.splitlines()
            first_warning = next(i for i, line in enumerate(lines) if line.startswith("  ! "))
            assert all("!" not in line for line in lines[:first_warning])
            assert {"accel", "mag"} <= {line.split()[0] for line in lines[1:first_warning]}
            results = pilot.app.screen.query_one("#results")
            assert results.max_scroll_y > 0  # more lines than the screen holds
            await pilot.press("down", "down")
            await until(pilot, lambda: results.scroll_y > 0)

    asyncio.run(drive())


def test_an_offset_that_moves_while_recording_is_shown_live(tmp_path) -> None:
    # a motor switches on beside the magnetometer 20 s in: its offset moves by 48 counts (3 uT,
    # 6% of the simulated 48 uT field), the field itself is unchanged
    def source(step: str, _stop: object = None) -> SimulatedBNO055:
        return FieldChangesAfter(
            seed=3, step=step, speed=LIVE_DRIFT_SPEED, after=2000, shift=(0, 48, 0)
        )

    async def drive() -> None:
        async with TumblecalApp(source, tmp_path).run_test(size=(80, 24)) as pilot:
            mag = await record_a_tumble_until(pilot, lambda quality: quality.offset_moving)
            assert mag.quality is not None
            assert mag.quality.offset_shift_pct is not None
            assert 4 < mag.quality.offset_shift_pct < 8
            assert not mag.quality.drifting
            shown = f"offset moved {mag.quality.offset_shift_pct:.0f}%, start again"
            assert shown in str(mag.render())
            assert "the sensor's offset moved by" in await stop_and_fit(pilot)

    asyncio.run(drive())


def test_a_pulled_cable_is_resumed_and_a_missing_port_said_and_nothing_is_lost(tmp_path) -> None:
    sources: list[Callable[[str], SimulatedBNO055]] = [
        lambda step: PulledAfter(seed=1, step=step, speed=20.0, good_reads=5),
    ]

    def missing(step: str) -> SimulatedBNO055:
        raise PortError("cannot open /dev/ttyUSB0 (no such file): check the path")

    async def drive() -> None:
        app = TumblecalApp(lambda step, _stop: sources[0](step), tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            notes = notifications(app)
            await open_step(pilot, "gyro-bias")
            await pilot.press("space")
            await until(pilot, lambda: "incomplete" in status(app))
            assert any("went away" in note and "space continues" in note for note in notes)
            assert "space: continue" in status(app)
            assert app.bench.session is not None
            kept = app.bench.session.steps["gyro-bias"]["samples"]
            # plugged in again: space goes on with the step
            sources[0] = lambda step: SimulatedBNO055(seed=1, step=step, speed=20.0)
            await pilot.press("space")
            await until(pilot, lambda: app.screen.samples > kept + 50)
            await pilot.press("space")
            await until(pilot, lambda: "(complete)" in status(app))
            record = app.bench.session.steps["gyro-bias"]
            assert record["options"]["resumed_at_rows"] == [kept]
            assert len(app.bench.session.read_raw("gyro-bias").data) == record["samples"] > kept
            sources[0] = missing
            await pilot.press("escape", "n")  # a new session
            await open_step(pilot, "minmax")
            await pilot.press("space")
            await until(pilot, lambda: "try again" in status(app))
            assert any("cannot open /dev/ttyUSB0" in note for note in notes)
            # a port that sends nothing: said, and the step is still free to record
            sources[0] = lambda step: Silent(seed=1, step=step)
            await pilot.press("space")
            await until(pilot, lambda: app.screen.recording)
            await pilot.press("space")
            await until(pilot, lambda: "nothing recorded" in status(app))
            assert any("no samples arrived" in note for note in notes)
            assert app.bench.session is not None
            assert not app.bench.session.holds("minmax")
            sources[0] = lambda step: SimulatedBNO055(seed=1, step=step, speed=20.0)
            await pilot.press("space")
            await until(pilot, lambda: app.screen.samples > 50)
            await pilot.press("space")
            await until(pilot, lambda: "samples recorded (complete)" in status(app))

    asyncio.run(drive())
    # the missing port made no session; the silent port's held nothing until the minmax
    first, second = (Session.open(folder) for folder in sorted(tmp_path.iterdir()))
    assert first.steps["gyro-bias"]["status"] == "complete"  # once resumed
    assert first.verify() == ([], [])
    assert list(second.steps) == ["minmax"]
    assert second.steps["minmax"]["status"] == "complete"


def test_space_while_a_fifo_waits_for_its_program_stops_the_wait(tmp_path, monkeypatch) -> None:
    """Opening a FIFO waits for the program that writes to it; space (or q) does not."""
    monkeypatch.setattr(pipe_stream, "WRITER_WAIT_S", 60.0)
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)
    args = build_parser().parse_args(["app", "--port", str(fifo)])

    async def drive() -> None:
        app = TumblecalApp(step_opener(args), tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "tumble")
            await pilot.press("space")
            await until(pilot, lambda: app.screen.recording)
            await pilot.press("space")
            await until(pilot, lambda: "not recording" in status(app), timeout_s=10)
            assert app.bench.session is None  # nothing was read, so no session was made

    asyncio.run(drive())
    assert list(tmp_path.iterdir()) == [fifo]


def test_a_program_writing_to_the_apps_fifo_lives_through_its_captures(tmp_path) -> None:
    """A Raspberry Pi's script printing the CircuitPython example's lines to a FIFO: the app
    records step after step from it, and it is never cut off by a closed pipe."""
    fifo = tmp_path / "imu"
    os.mkfifo(fifo)
    broken: list[int] = []
    done = threading.Event()

    def program() -> None:
        try:
            with open(fifo, "w") as out:
                for k in itertools.count():
                    if done.is_set():
                        return
                    out.write(circuitpython_loop((0.1, 0.2, 9.8), (20.0, k, -40.0), (0.0,) * 3))
                    out.flush()
                    time.sleep(0.01)
        except BrokenPipeError:
            broken.append(1)

    writer = threading.Thread(target=program, daemon=True)
    args = build_parser().parse_args(["app", "--port", str(fifo)])

    async def drive() -> None:
        app = TumblecalApp(step_opener(args), tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            writer.start()
            for step in ("minmax", "gyro-bias"):
                await open_step(pilot, step)
                await pilot.press("space")
                await until(pilot, lambda: app.screen.samples > 20)
                await pilot.press("space")
                await until(pilot, lambda: "samples recorded (complete)" in status(app))
                await pilot.press("escape")
                await until(pilot, lambda: isinstance(app.screen, HomeScreen))
                await pilot.pause(0.3)  # between captures, as a person turns to the next step
            assert app.bench.session is not None
            minmax, rest = (app.bench.session.read_raw(s).data for s in ("minmax", "gyro-bias"))
            # the mag y counts the program's loops: the rest's are after the minmax's
            assert rest[0, 5] > minmax[-1, 5] + 20
            np.testing.assert_array_equal(np.diff(rest[:, 5]), 1)

    try:
        asyncio.run(drive())
    finally:
        done.set()
        writer.join()
    assert broken == []


def test_a_fault_in_the_code_mid_capture_is_said_and_the_rows_are_kept(tmp_path) -> None:
    """A bug that ends a read (not a port error) stopped the capture, and the screen went on
    saying it recorded, with nothing said: it ends the capture, in one line, as a command does."""

    async def drive() -> Session:
        app = TumblecalApp(lambda step, _stop: FaultsAfter(seed=1, step=step, speed=20.0), tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            notes = notifications(app)
            await open_step(pilot, "gyro-bias")
            await pilot.press("space")
            await until(pilot, lambda: "try again" in status(app))
            assert not app.screen.recording
            assert notes == [
                "internal error: ValueError: sleep length must be non-negative (this is a bug: "
                "run again with TUMBLECAL_DEBUG=1 and report the traceback); the rows read are "
                "kept, and space continues the capture"
            ]
            assert app.bench.session is not None
            return app.bench.session

    session = asyncio.run(drive())
    step = Session.open(session.path).steps["gyro-bias"]
    assert step["status"] == "incomplete"
    assert step["samples"] == len(session.read_raw("gyro-bias").data) > 0


def test_a_step_that_cannot_be_fitted_leaves_the_others_their_fits(tmp_path) -> None:
    # the six-position capture ends (a pulled cable) before every side is held
    def source(step: str, _stop: object = None) -> SimulatedBNO055:
        if step == "six-position":
            return PulledAfter(seed=1, step=step, speed=20.0, good_reads=3)
        return SimulatedBNO055(seed=1, step=step, speed=20.0)

    async def drive() -> None:
        app = TumblecalApp(source, tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            notes = notifications(app)
            await open_step(pilot, "six-position")
            await pilot.press("space")
            await until(pilot, lambda: "incomplete" in status(app))
            await pilot.press("escape")
            await record(pilot, "gyro-bias", 200)
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0001" in status(app))
            shown = str(app.screen.query_one("#result").render())
            assert shown.splitlines()[1].split()[0] == "gyro"  # the rest's bias, fitted
            assert any(note.startswith("six-position not fitted: ") for note in notes)
            await pilot.press("escape")
            await open_step(pilot, "six-position")  # its own screen says why, after f
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0002" in status(app))
            shown = str(app.screen.query_one("#result").render())
            assert "revision 0002: six-position not fitted: " in shown
            assert "all six sides" in " ".join(shown.split())
            await pilot.press("escape")  # the home screen says it too
            assert app.screen.query_one("#steps").get_row("six-position")[3] == "not fitted"

    asyncio.run(drive())


def test_a_side_missed_is_added_to_the_recorded_six_position(tmp_path) -> None:
    """Stopped before every side was held, the fit names the sides missing: space records more
    into the same step, and the fit then takes every row."""

    speeds = [2.0]  # slow at first, so that the first recording stops within its first sides

    async def drive() -> Session:
        app = TumblecalApp(
            lambda step, _stop: SimulatedBNO055(seed=1, step=step, speed=speeds[0]), tmp_path
        )
        async with app.run_test(size=(80, 24)) as pilot:
            notes = notifications(app)
            await record(pilot, "six-position", 300)
            assert "space: record more" in status(app)
            await pilot.press("f")
            await until(pilot, lambda: "fit failed" in status(app))
            assert any("missing" in note for note in notes), notes
            assert app.bench.session is not None
            speeds[0] = 40.0
            first = app.bench.session.steps["six-position"]["samples"]
            await pilot.press("space")
            await until(pilot, lambda: "adding to the rows recorded" in status(app))
            await until(pilot, lambda: app.screen.samples > first + 2500)
            await pilot.press("space")
            await until(pilot, lambda: "samples recorded (complete)" in status(app))
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0001" in status(app))
            shown = str(app.screen.query_one("#result").render())
            assert "not fitted" not in shown
            options = app.bench.session.steps["six-position"]["options"]
            assert options["added_at_rows"] == [first]
            await pilot.press("escape")
            await record(pilot, "gyro-bias", 200)
            await pilot.press("space")  # a rest again: refused, nothing recorded
            assert not app.screen.recording
            assert any("already recorded" in note and "new session" in note for note in notes)
            return app.bench.session

    session = asyncio.run(drive())
    assert session.verify() == ([], [])
    assert len(session.read_raw("six-position").data) == session.steps["six-position"]["samples"]


def test_a_validation_tumble_shows_the_tumble_validated_on_it(tmp_path) -> None:
    async def record(pilot, step: str) -> None:
        await open_step(pilot, step)
        await pilot.press("space")
        await until(pilot, lambda: pilot.app.screen.samples > 1500)
        await pilot.press("space")
        await until(pilot, lambda: "samples recorded (complete)" in status(pilot.app))

    async def drive() -> None:
        async with TumblecalApp(simulator, tmp_path).run_test(size=(80, 24)) as pilot:
            await record(pilot, "tumble-validation")
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0001" in status(pilot.app))
            shown = str(pilot.app.screen.query_one("#result").render())
            assert "no tumble yet" in shown
            assert "record the tumble too" in " ".join(shown.split())
            await pilot.press("escape")
            await record(pilot, "tumble")
            await pilot.press("escape")
            await open_step(pilot, "tumble-validation")
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0002" in status(pilot.app))
            lines = str(pilot.app.screen.query_one("#result").render()).splitlines()
            assert lines[0] == "revision 0002, tumble, validated on this recording:"
            replay = pilot.app.bench.last_replay
            for sensor in ("accel", "mag"):
                calibration = replay.fits["tumble"].calibrations[sensor]
                metrics = calibration.metrics
                assert calibration.split["mode"] == "separate"
                shown_line = next(line for line in lines if line.split()[:1] == [sensor])
                assert f"validation {metrics['validation']['norm_rms_pct']:.3f}%" in shown_line

    asyncio.run(drive())


async def record_a_rest(pilot, step: str) -> StepQuality:
    """Open a rest step, record 500 samples and stop: its quality line, as it was left."""
    await open_step(pilot, step)
    await pilot.press("space")
    quality = pilot.app.screen.query_one(StepQuality)
    await until(pilot, lambda: pilot.app.screen.samples > 500)
    await pilot.press("space")
    await until(pilot, lambda: "complete" in status(pilot.app))
    return quality


def test_a_source_of_values_in_m_s2_ut_and_dps_is_shown_in_g_ut_and_dps(tmp_path) -> None:
    async def drive() -> None:
        app = TumblecalApp(lambda step, _stop: InUnits(seed=3, step=step, speed=60.0), tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "tumble")
            await pilot.press("space")
            readout = app.screen.query_one(Readout)
            await until(pilot, lambda: readout.row is not None)
            shown = str(readout.render())
            accel = np.linalg.norm(readout.row[1:4]) / 9.80665  # the row is in m/s^2
            assert 0.5 < accel < 1.5  # about 1 g, the course's distortion and motion aside
            assert re.search(rf"\|a\| +{accel:.3f} g", shown), shown
            assert re.search(rf"\|m\| +{np.linalg.norm(readout.row[4:7]):.3f} uT", shown), shown
            await pilot.press("space")
            await until(pilot, lambda: "complete" in status(app))
            await pilot.press("escape")
            quality = await record_a_rest(pilot, "gyro-bias")
            bias = [float(v) for v in re.findall(r"[xyz] ([+-]\d+\.\d+) ±", quality.text)]
            rates = Session.open(app.bench.session.path).read_raw("gyro-bias").get("gx", "gy", "gz")
            np.testing.assert_allclose(bias, rates.mean(axis=0), atol=6e-4)  # dps, as recorded

    asyncio.run(drive())


def test_live_quality_for_the_holds_and_the_rest(tmp_path) -> None:
    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "six-position")
            await pilot.press("space")
            quality = app.screen.query_one(StepQuality)
            await until(pilot, lambda: "(6 of 6)" in quality.text)
            assert app.screen.query_one("#map-accel", CoverageMap).holds is None  # no tumble
            await pilot.press("space")
            await until(pilot, lambda: "complete" in status(app))
            await pilot.press("escape")
            quality = await record_a_rest(pilot, "gyro-bias")
            shown = [float(v) for v in re.findall(r"[xyz] ([+-]\d+\.\d+) ±", quality.text)]
            assert len(shown) == 3
            rates = Session.open(app.bench.session.path).read_raw("gyro-bias").get("gx", "gy", "gz")
            np.testing.assert_allclose(shown, rates.mean(axis=0) / 16, atol=6e-4)
            await pilot.press("escape")
            quality = await record_a_rest(pilot, "gyro-drift")
            (line,) = re.findall(r"angle wander, bias removed \(deg\): (.*)", quality.text)
            shown = [float(v) for v in re.findall(r"[xyz] (\d+\.\d+)", line)]
            table = Session.open(app.bench.session.path).read_raw("gyro-drift")
            rest = gyro_drift(table.get("gx", "gy", "gz"), table.get("t_s")[:, 0], 16.0)
            np.testing.assert_allclose(shown, rest.details["max_abs_angle_deg"], atol=6e-4)
            # after f, the rest's numbers: its drift, angle random walk and bias instability
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0001" in status(app))
            lines = str(app.screen.query_one("#result").render()).splitlines()
            fitted = app.bench.last_replay.fits["gyro-drift"].calibrations["gyro"].details
            rates = fitted["drift_deg_per_h"]
            drift = "  ".join(f"{a} {v:+.1f}" for a, v in zip("xyz", rates, strict=True))
            assert lines[1].endswith(f"drift {drift} deg/h")
            assert lines[2].split()[0] == "ARW"
            assert lines[3].lstrip().startswith("bias instability x ")
            # under the warnings, its Allan deviation as the fit read it, in the results' width
            allan = fitted["allan"]
            plot = allan_plot(
                np.array(allan["tau_s"]), np.array(allan["adev_dps"]), allan["read_to_tau_s"],
                RESULT_WIDTH, PLOT_ROWS,
            ).plain.splitlines()  # fmt: skip
            assert lines[-len(plot) :] == plot
            assert app.screen.query_one("#result").size.width >= RESULT_WIDTH
            await pilot.press("escape")
            await open_step(pilot, "gyro-bias")  # fitted by the same f: its bias, in dps
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0002" in status(app))
            line = str(app.screen.query_one("#result").render()).splitlines()[1]
            bias = app.bench.last_replay.fits["gyro-bias"].calibrations["gyro"].details["bias_dps"]
            assert f"bias x {bias[0]:+.3f}  y {bias[1]:+.3f}  z {bias[2]:+.3f} dps" in line

    asyncio.run(drive())


def test_a_rest_plots_its_drift_as_the_lab_does(tmp_path) -> None:
    """The drift's angle against time under the rest's numbers: the plot of the rows recorded,
    bias removed, in place of the rate's sparkline."""

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            quality = await record_a_rest(pilot, "gyro-drift")
            assert not app.screen.query(Sparkline)
            table = Session.open(app.bench.session.path).read_raw("gyro-drift")
            t_s, dps = table.get("t_s")[:, 0], table.get("gx", "gy", "gz") / 16
            angle = integrated_angle_deg(dps - dps.mean(axis=0), t_s)
            width = quality.content_size.width
            cells, top, bottom = plot_cells(t_s, angle, width - LABEL_WIDTH, PLOT_ROWS)
            lines = str(quality.render()).split("\n")
            plotted = lines.index(PLOT_TITLES["gyro-drift"])
            rows = lines[plotted + 1 : plotted + 1 + PLOT_ROWS]
            assert [row[LABEL_WIDTH:] for row in rows] == ["".join(row) for row in cells]
            assert rows[0].split()[0] == f"{top:+.3g}"
            assert rows[-1].split()[0] == f"{bottom:+.3g}"
            assert {"x", "y", "z"} <= set("".join(rows))
            assert lines[plotted + 1 + PLOT_ROWS].split()[-2:] == [
                f"{t_s[-1] - t_s[0]:.1f}",
                "s",
            ]
            assert len(lines) <= quality.size.height  # the widget shows all of it at 80x24

    asyncio.run(drive())


def test_going_on_with_a_session_records_into_it(tmp_path) -> None:
    first = Session.create(tmp_path, "bench", {"driver": "simulator"})
    capture(simulator("gyro-bias"), first, "gyro-bias", seconds=12.0)

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, session=Session.open(first.path))
        async with app.run_test(size=(80, 24)) as pilot:
            table = app.screen.query_one("#steps")
            assert table.get_row("gyro-bias")[1] == "complete"
            await open_step(pilot, "minmax")
            await pilot.press("space")
            await until(pilot, lambda: app.screen.samples > 100)
            await pilot.press("space")
            await until(pilot, lambda: "complete" in status(app))

    asyncio.run(drive())
    assert [p.name for p in tmp_path.iterdir()] == [first.path.name]
    assert set(Session.open(first.path).steps) == {"gyro-bias", "minmax"}


def test_a_location_is_shown_and_recorded_with_the_magnetometers_steps(tmp_path) -> None:
    field = local_field(-33.9, 18.4, 0.0, 2026.5).to_dict()

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, local_field=field)
        async with app.run_test(size=(80, 24)) as pilot:
            shown = str(app.screen.query_one("#place", Static).render())
            assert shown == "field here: 24.9 uT, dip 25.5 deg at 33.9 S, 18.4 E, 0 m (WMMHR-2025)"
            await record(pilot, "minmax", 100)
            await pilot.press("escape")
            await record(pilot, "gyro-bias", 100)

    asyncio.run(drive())
    (made,) = tmp_path.iterdir()
    steps = Session.open(made).steps
    assert steps["minmax"]["options"]["local_field"] == field
    assert "local_field" not in steps["gyro-bias"]["options"]  # it reads no magnetometer


def test_adding_to_a_step_from_a_replay_played_to_its_end_says_so(tmp_path) -> None:
    origin = Session.create(tmp_path / "origin", "bench", {"driver": "simulator"})
    capture(simulator("tumble"), origin, "tumble", seconds=6.0)
    copy = Session.create(tmp_path, "copy", {"driver": "simulator"})
    held = capture(ReplayedStep(origin.path, "tumble", speed=None), copy, "tumble", 60.0).samples

    async def drive() -> None:
        replay = lambda step, _stop: ReplayedStep(origin.path, step, speed=50.0)  # noqa: E731
        app = TumblecalApp(replay, tmp_path, session=Session.open(copy.path))
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "tumble")
            notes = notifications(app)
            await pilot.press("space")
            await until(pilot, lambda: "played to its end" in status(app))
            assert notes == [
                f"the source has no rows after the {held} the step holds: nothing was added"
            ]

    asyncio.run(drive())
    assert Session.open(copy.path).steps["tumble"]["samples"] == held


def test_a_session_reopened_shows_its_newest_fits_on_the_home_screen(tmp_path) -> None:
    example = ROOT / "sessions" / "20261214T004922Z-example-bench"
    copy = tmp_path / example.name
    shutil.copytree(example, copy)
    sensors = json.loads((copy / "calibration.json").read_text())["sensors"]

    def shown(sensor: str) -> str:
        return f"{sensor} {sensors[sensor]['metrics']['validation']['norm_rms_pct']:.2f}"

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, session=Session.open(copy))
        async with app.run_test(size=(80, 24)):
            table = app.screen.query_one("#steps")
            # what the newest revision holds of each step, before this app has fitted anything
            assert table.get_row("tumble")[3] == f"{shown('accel')}  {shown('mag')}"
            six = json.loads((copy / "fits" / "0003" / "six-position.json").read_text())
            rms = six["sensors"]["accel"]["metrics"]["train"]["norm_rms_pct"]  # holds: no split
            assert table.get_row("six-position")[3] == f"accel {rms:.2f}"

    asyncio.run(drive())


def test_a_step_whose_raw_file_is_gone_or_changed_says_so_and_keeps_what_is_left(tmp_path) -> None:
    session = Session.create(tmp_path, "bench", {"driver": "simulator"})
    for step in ("gyro-bias", "minmax", "tumble"):
        capture(simulator(step), session, step, seconds=10.0)
    session.raw_path("gyro-bias").unlink()
    minmax = session.raw_path("minmax")
    cut = minmax.read_bytes()[:-100]
    minmax.write_bytes(cut)  # as a copy stopped short leaves it

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, session=Session.open(session.path))
        async with app.run_test(size=(80, 24)) as pilot:
            table = app.screen.query_one("#steps")
            states = {step: table.get_row(step)[1] for step in ("gyro-bias", "minmax", "tumble")}
            assert states == {"gyro-bias": "missing", "minmax": "damaged", "tumble": "complete"}
            notes = notifications(app)
            await open_step(pilot, "gyro-bias")
            assert status(app) == (
                "its recorded rows cannot be read: the message says why.  esc: back"
            )
            assert notes[0].endswith(
                "gyro-bias.csv: the raw file is missing; restore it from a copy, or record "
                "gyro-bias again in a new session"
            )

    asyncio.run(drive())
    assert minmax.read_bytes() == cut  # the app leaves it for `recover`


def imported_session(tmp_path: Path, files: list[str], *flags: str) -> tuple[Path, Path]:
    """The sessions folder, and the session in it that `import FILES FLAGS` made."""
    sessions = tmp_path / "sessions"
    where = ("--into", "course", "--sessions-dir", str(sessions))
    imported = run_cli("import", *files, *flags, *where)
    assert imported.returncode == 0, imported.stderr
    (folder,) = sessions.iterdir()
    return sessions, folder


def test_the_courses_one_axis_holds_show_their_sides_and_no_map(tmp_path) -> None:
    """AccelX/Y/Z.csv hold a reading and its expected value a row, one axis a file: the step
    opened shows the sides they hold, where it showed an empty map waiting for samples."""
    files = []
    for axis, expected in zip("XYZ", ([1000, -1000], [1000], [1000, -1000]), strict=True):
        path = tmp_path / f"Accel{axis}.csv"
        path.write_text("".join(f"{1000 if e > 0 else -1000}, {e}\n" for e in expected * 20))
        files.append(str(path))
    sessions, folder = imported_session(tmp_path, files, "--step", "six-position")

    async def drive() -> None:
        app = TumblecalApp(simulator, sessions, session=Session.open(folder))
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "six-position")
            quality = app.screen.query_one(StepQuality)
            assert quality.text == (
                "sides held: +x ✓  -x ✓  +y ✓  -y ·  +z ✓  -z ✓   (5 of 6, one axis a row)"
            )
            accel = str(app.screen.query_one("#map-accel", CoverageMap).render())
            assert accel.endswith("one axis a row: nothing to map")
            assert status(app).startswith("100 samples recorded (complete).")

    asyncio.run(drive())


def test_a_tumble_of_the_accelerometer_alone_shows_its_norms_and_no_magnetometer(tmp_path) -> None:
    """The course's AccelUncal.csv: the mag map waited for samples, and the norm trace, of the
    magnetometer's, stayed flat."""
    recording = simulate_session(3, {"tumble": 8.0})[0]["tumble"]
    accel = recording.data[:, [recording.columns.index(name) for name in ("ax", "ay", "az")]]
    log = tmp_path / "AccelUncal.csv"
    np.savetxt(log, accel, fmt="%d", delimiter=",")
    sessions, folder = imported_session(
        tmp_path, [str(log)], "--step", "tumble", "--sensor", "accel"
    )

    async def drive() -> None:
        app = TumblecalApp(simulator, sessions, session=Session.open(folder))
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "tumble")
            mag = str(app.screen.query_one("#map-mag", CoverageMap).render())
            assert mag.endswith("the rows carry no mx, my, mz")
            norms = np.linalg.norm(accel[-NORM_HISTORY:], axis=1) / BNO055_COUNTS["accel"]
            shown = str(app.screen.query_one("#norms-range", Static).render())
            assert shown == f"|a| {norms.min():#.3g}..{norms.max():#.3g} g"
            assert app.screen.query_one(Sparkline).data == pytest.approx(
                norms * BNO055_COUNTS["accel"]
            )

    asyncio.run(drive())


def test_a_step_another_process_records_is_shown_so_and_left_to_it(tmp_path) -> None:
    session = Session.create(tmp_path, "bench", {"driver": "simulator"})
    elsewhere = Session.open(session.path)  # as a capture in another terminal holds it
    writer = elsewhere.begin_step("gyro-drift", ["t_s", "gx", "gy", "gz"], 100.0, {})
    writer.append_block(np.column_stack([np.arange(50) / 100, np.ones((50, 3))]))

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, session=Session.open(session.path))
        async with app.run_test(size=(80, 24)) as pilot:
            notes = notifications(app)
            assert app.screen.query_one("#steps").get_row("gyro-drift")[1] == "recording"
            await open_step(pilot, "gyro-drift")
            assert "50 samples so far: another tumblecal is recording this step" in status(app)
            await pilot.press("space")
            assert not app.screen.recording
            assert notes == [
                f"gyro-drift in {session.id} is being recorded by another tumblecal right now: "
                "let that capture end (or stop it), or record into another session"
            ]
            # its rows are shown as they come, and its end when it ends
            writer.append_block(np.column_stack([np.arange(50, 80) / 100, np.full((30, 3), 2.0)]))
            await until(pilot, lambda: app.screen.samples == 80)
            assert "80 samples so far: another tumblecal" in status(app)
            writer.close()
            await until(pilot, lambda: "80 samples recorded (complete)" in status(app))
            assert app.screen.following is None
            await pilot.press("escape")
            app.screen.refresh_steps()
            assert app.screen.query_one("#steps").get_row("gyro-drift")[1] == "complete"

    asyncio.run(drive())
    assert Session.open(session.path).steps["gyro-drift"]["samples"] == 80


def test_a_followed_capture_that_ends_shows_the_holds_of_every_row(tmp_path, monkeypatch) -> None:
    """Recorded by another tumblecal, a tumble's rows arrive between the map's once-a-second
    fits: when that capture ends, the count is of them all."""
    monkeypatch.setattr("tumblecal.tui.widgets.FIT_EVERY_S", 3600.0)  # one fit, on opening
    recording = simulate_session(3, {"tumble": 12.0})[0]["tumble"]
    session = Session.create(tmp_path, "bench", {"driver": "simulator"})
    writer = Session.open(session.path).begin_step("tumble", list(recording.columns), 100.0, {})
    writer.append_block(recording.data[:400])
    accel = recording.data[:, [recording.columns.index(name) for name in ("ax", "ay", "az")]]

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, session=Session.open(session.path))
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "tumble")
            shown = app.screen.query_one("#map-accel", CoverageMap)
            assert shown.holds == live_holds(accel[:400], 100.0)
            writer.append_block(recording.data[400:])
            await until(pilot, lambda: app.screen.samples == len(recording.data))
            assert shown.holds == live_holds(accel[:400], 100.0)  # not fitted again yet
            writer.close()
            await until(pilot, lambda: "samples recorded (complete)" in status(app))
            assert shown.holds == live_holds(accel, 100.0) > live_holds(accel[:400], 100.0)

    asyncio.run(drive())


def test_a_recorded_step_opens_showing_what_it_holds_in_its_own_units(tmp_path) -> None:
    session = Session.create(tmp_path, "bench", {"driver": "simulator"})
    captured = capture(simulator("tumble"), session, "tumble", seconds=30.0)
    # a 180 deg turn about x imported from a log in dps (1 count per dps, not the chip's 16)
    rates = np.zeros((450, 3))
    rates[120:320, 0] = 90.0  # after the first second's rest, which the live angle subtracts
    turn = np.column_stack([np.arange(450) / 100, rates, np.ones(450)])
    options = {"counts_per_unit": {"gyro": 1.0}, "source_files": ["turn.csv"]}
    units = {"t_s": "s", "gx": "counts", "gy": "counts", "gz": "counts", "turn": "index"}
    columns = ["t_s", "gx", "gy", "gz", "turn"]
    with session.begin_step("gyro-scale", columns, 100.0, units, options) as writer:
        writer.append_block(turn)

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, session=Session.open(session.path))
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "tumble")
            assert f"{captured.samples} samples recorded (complete)" in status(app)
            assert app.screen.query_one("#map-mag", CoverageMap).counts.sum() == captured.samples
            # the trace of |m| is scaled to its own range, so the range is said beside it
            mag = session.read_raw("tumble").get("mx", "my", "mz")[-NORM_HISTORY:]
            norms = np.linalg.norm(mag, axis=1) / 16  # the chip's 16 counts per uT
            shown = str(app.screen.query_one("#norms-range").render())
            assert shown == f"|m| {norms.min():#.3g}..{norms.max():#.3g} uT"
            await pilot.press("escape")
            await open_step(pilot, "gyro-scale")
            assert "450 samples recorded (complete)" in status(app)
            angles = dict(
                re.findall(r"([xyz]) +([+-]?\d+\.\d)", app.screen.query_one(StepQuality).text)
            )
            assert abs(float(angles["x"]) - 180) < 1, angles  # 11.2 at the chip's 16 counts/dps
            await pilot.press("space")  # an imported log takes no rows from a sensor
            assert not app.screen.recording

    asyncio.run(drive())


def test_a_magnetometer_mounted_turned_is_calibrated_into_the_accelerometers_axes_with_a(
    tmp_path,
) -> None:
    tumble = simulate_tumble(3000, seed=3, noise_fraction=0.01, counts_per_g=1000, counts_per_ut=16)
    logged = tumble.mag * [1, -1, -1]  # an ICM-20948 board's: the magnetometer's y, z reversed
    columns = ["t_s", "ax", "ay", "az", "mx", "my", "mz"]
    session = Session.create(tmp_path, "icm", {"driver": "serial-lines"})
    with session.begin_step(
        "tumble", columns, 100.0, {c: column_unit(c) for c in columns}
    ) as writer:
        writer.append_block(np.column_stack([tumble.t_s, tumble.accel, logged]))

    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, session=Session.open(session.path))
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "tumble")
            assert not app.screen.check_action("mag_axes", ())  # no fit yet: nothing named
            await pilot.press("f")
            await until(pilot, lambda: "fitted: revision 0001" in status(app))
            result = str(app.screen.query_one("#result").render())
            assert "--mag-axes x,-y,-z" in result
            assert "a: calibrate so here (x, -y, -z)" in result
            assert app.screen.check_action("mag_axes", ())
            await pilot.press("a")
            await until(pilot, lambda: "fitted: revision 0002" in status(app))
            result = str(app.screen.query_one("#result").render())
            assert "axes x, -y, -z" in result
            assert "--mag-axes" not in result  # the dip holds steady: no warning
            assert not app.screen.check_action("mag_axes", ())

    asyncio.run(drive())
    assert Session.open(session.path).steps["tumble"]["options"]["mag_axes"] == "x, -y, -z"
    calibration = json.loads((session.path / "calibration.json").read_text())
    assert calibration["sensors"]["mag"]["details"]["axes"] == "x, -y, -z"
    assert calibration["cross_checks"]["dip_train"]["dip_std_deg"] < 2


def test_turns_are_marked_with_t_during_gyro_scale(tmp_path) -> None:
    async def drive() -> None:
        # the turns play once (12 s): at 5x, time for a person's presses while they play
        app = TumblecalApp(lambda step, _stop: RatesOnly(step=step, speed=5.0), tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "gyro-scale")
            await pilot.press("space")
            await until(pilot, lambda: app.screen.samples > 100)
            await pilot.press("t")
            assert "turn 2" in status(app)
            assert app.screen.query_one(StepQuality).text.startswith("turn 2: ")
            before = app.screen.samples
            await until(pilot, lambda: app.screen.samples > before + 100)
            await pilot.press("space")
            await until(pilot, lambda: "complete" in status(app))
            assert "space: record more" in status(app)
            # a turn missed: space adds it, numbered after those recorded
            await pilot.press("space")
            assert "turn 3, added" in status(app)
            assert app.screen.query_one(StepQuality).text.startswith("turn 3: ")
            await until(pilot, lambda: app.screen.samples > before + 250)
            await pilot.press("space")
            await until(pilot, lambda: "complete" in status(app))

    asyncio.run(drive())
    (folder,) = tmp_path.iterdir()
    session = Session.open(folder)
    table = session.read_raw("gyro-scale")
    turns = table.get("turn")[:, 0]
    assert set(np.unique(turns)) == {1.0, 2.0, 3.0}
    assert np.all(np.diff(turns) >= 0)
    (added,) = session.steps["gyro-scale"]["options"]["added_at_rows"]
    assert np.all(turns[added:] == 3)
    assert np.all(turns[:added] < 3)
    assert session.verify() == ([], [])


def test_a_source_that_marks_its_own_turns_is_followed_turn_by_turn(tmp_path) -> None:
    shown: list[str] = []  # what the turn's line read as each turn ended

    async def drive() -> None:
        # played once at 5x, each turn shows for a second: time to see it on a busy machine
        app = TumblecalApp(lambda step, _stop: SimulatedBNO055(step=step, speed=5.0), tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            notes = notifications(app)
            await open_step(pilot, "gyro-scale")
            quality = app.screen.query_one(StepQuality)
            start_turn = quality.reset

            def reset(label: str = "") -> None:
                shown.append(quality.text)
                start_turn(label)

            quality.reset = reset  # type: ignore[method-assign]
            await pilot.press("space")
            await until(pilot, lambda: "turn 2" in status(app))
            await pilot.press("t")  # the simulator turns by itself: nothing to mark
            assert any("marks its own turns" in note for note in notes)
            await until(pilot, lambda: "(complete)" in status(app))  # played once: it ends
            shown.append(quality.text)

    asyncio.run(drive())
    # each turn read from its own start: about 180 deg about its own axis, the others near 0
    assert [text.split(":")[0] for text in shown[1:]] == ["turn 2", "turn 3"]
    for axis, text in zip("xyz", shown, strict=True):
        angles = dict(re.findall(r"([xyz]) +([+-]\d+\.\d)", text))
        assert abs(abs(float(angles[axis])) - 180) < 15, text
        assert all(abs(float(v)) < 15 for k, v in angles.items() if k != axis), text


def test_the_2d_ellipse_is_recorded_once_and_fitted_onto_the_circle(tmp_path) -> None:
    async def drive() -> None:
        app = TumblecalApp(
            lambda step, _stop: SimulatedBNO055(step=step, speed=20.0, loop=False), tmp_path
        )
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "ellipse2d")
            await pilot.press("space")  # stops by itself when every point is in
            await until(pilot, lambda: "150 samples recorded (complete)" in status(app))
            await pilot.press("f")
            await until(pilot, lambda: "fitted" in status(app))
            plot = app.screen.query_one(ScatterPlot)
            assert len(plot.raw) == len(plot.corrected) == 150
            norms = np.linalg.norm(plot.corrected, axis=1)
            assert np.sqrt(np.mean((norms - 1) ** 2)) < 0.03  # the lab's R = 1

    asyncio.run(drive())


def test_a_rest_that_moves_is_said_while_it_is_recorded() -> None:
    rng = np.random.default_rng(2)
    truth = simulated_gyro(rng)
    rest = gyro_counts(truth, np.zeros((500, 3)), 100.0, rng)
    _, turning = turn_rates(0, 90.0, 2.0, 0.5, 100.0)
    quality = StepQuality("gyro-bias", {"gyro": truth.counts_per_dps})
    quality.add(rest, None)
    assert quality.text.startswith("bias so far (dps): ")
    quality.add(gyro_counts(truth, turning, 100.0, rng), None)
    assert quality.text.startswith("MOVING, hold still: ")


def test_a_fit_with_no_norm_is_summed_up_by_its_rms_error() -> None:
    """The course's six-position holds one axis a file: x read 10 counts either side of 1000
    at +1 g, so its residuals are +-0.01 g on two of the twelve holds, RMS sqrt(2e-4 / 12)."""
    exact = ([1000.0, 1000.0, -1000.0, -1000.0], [1.0, 1.0, -1.0, -1.0])
    axes = [([1010.0, 990.0, -1000.0, -1000.0], exact[1]), exact, exact]
    held = fit_accel_axes(axes)
    assert summary({"accel": held}) == "accel 0.0041 g"
    fits = {"six-position": StepFit("six-position", {"accel": held})}
    assert "train 0.004082 g" in step_results(Replay("0001", fits, {}, ()), "six-position")


def test_the_map_of_a_sensor_lying_still_stays_empty_until_it_turns() -> None:
    """The simulated tumble opens with the sensor still: its first samples fix no centre, and
    the map says so rather than fill with the noise's directions (it read 39% at 40 samples)."""
    recording = simulate_session(3)[0]["tumble"]
    rows = recording.data[:, [recording.columns.index(name) for name in ("mx", "my", "mz")]]
    mag = CoverageMap("mag")
    mag.add(rows[:40])
    assert mag.counts.sum() == 0
    assert "no centre fixed yet: keep turning" in str(mag.render())
    for start in range(40, 2000, 10):
        mag.add(rows[start : start + 10])
    assert mag.counts.sum() == 2000  # the still ones too, once a centre was fixed
    assert re.search(r"\d+% of 80, gaps \d+%", str(mag.render()))


def test_a_map_catches_up_with_the_rows_its_once_a_second_fit_skipped(monkeypatch) -> None:
    recording = simulate_session(3, {"tumble": 8.0})[0]["tumble"]
    columns = [recording.columns.index(name) for name in ("ax", "ay", "az", "mx", "my", "mz")]
    rows, times = recording.data[:, columns], recording.data[:, 0]
    monkeypatch.setattr("tumblecal.tui.widgets.FIT_EVERY_S", 3600.0)  # one fit, at the start
    accel = CoverageMap("accel", holds_count("tumble", validated_apart=False))
    mag = CoverageMap("mag")
    for start in range(0, len(rows), 100):
        accel.add(rows[start : start + 100, :3], times[start : start + 100])
        mag.add(rows[start : start + 100, 3:], times[start : start + 100])
    assert accel.holds is None  # as of the first 100 rows, which hold still nowhere yet
    assert mag.quality == live_quality(rows[:100, 3:]) != live_quality(rows[:, 3:])
    accel.catch_up()
    mag.catch_up()
    assert accel.holds == live_holds(rows[:, :3], 100.0) >= 4
    assert mag.quality == live_quality(rows[:, 3:])
    assert f"held still in {accel.holds} of {SETTLED_HOLDS} places" in str(accel.render())


def test_the_accelerometer_map_counts_the_places_held_still_toward_what_the_fit_needs() -> None:
    recording = simulate_session(3, {"tumble": 8.0})[0]["tumble"]
    rows = recording.data[:, [recording.columns.index(name) for name in ("ax", "ay", "az")]]
    accel = CoverageMap("accel", holds_count("tumble", validated_apart=False))
    accel.add(rows, recording.data[:, 0])
    assert accel.holds == live_holds(rows, 100.0)
    assert 4 <= accel.holds < SETTLED_HOLDS
    assert f"held still in {accel.holds} of {SETTLED_HOLDS} places" in str(accel.render())
    six_position = CoverageMap("accel")  # not a tumble: its holds are the six sides
    six_position.add(rows, recording.data[:, 0])
    assert six_position.holds is None
    assert "held still" not in str(six_position.render())
    # beside a validation tumble the fit trains on every row, and the count is of them all
    every = live_holds(rows, 100.0, TumbleOptions(holdout=0))
    assert every > accel.holds
    apart = CoverageMap("accel", holds_count("tumble", validated_apart=True))
    apart.add(rows, recording.data[:, 0])
    assert apart.holds == every
    assert f"held still in {every} of {SETTLED_HOLDS} places" in str(apart.render())
    # a validation tumble's still samples check the fit, wherever they are: no target
    validation = CoverageMap("accel", holds_count("tumble-validation", validated_apart=False))
    validation.add(rows, recording.data[:, 0])
    assert validation.holds == every
    assert f"held still in {every} places" in str(validation.render())
    assert "of 18" not in str(validation.render())


def test_a_long_rest_reads_the_wander_of_every_sample_not_of_those_kept() -> None:
    """Past MAX_KEPT samples the live picture keeps one in two, then four; the wander is still
    of every sample, as the fit reads it (from those kept, a 30 min rest's 0.24 deg read 8.5)."""
    rng = np.random.default_rng(5)
    truth = simulated_gyro(rng)
    counts = gyro_counts(truth, np.zeros((4 * MAX_KEPT, 3)), 100.0, rng)
    t_s = np.arange(len(counts)) / 100.0
    quality = StepQuality("gyro-drift", {"gyro": truth.counts_per_dps})
    for start in range(0, len(counts), 500):
        quality.add(counts[start : start + 500], t_s[start : start + 500])
    (line,) = re.findall(r"angle wander, bias removed \(deg\): (.*)", quality.text)
    shown = np.array([float(v) for v in re.findall(r"[xyz] (\d+\.\d+)", line)])
    fitted = gyro_drift(counts, t_s, truth.counts_per_dps).details["max_abs_angle_deg"]
    # the largest of the samples kept: a little under that of every sample, never over
    assert np.all(shown <= np.round(fitted, 3))
    np.testing.assert_allclose(shown, fitted, rtol=0.05)
    shown_bias = [float(v) for v in re.findall(r"[xyz] ([+-]\d+\.\d+) ±", quality.text)]
    np.testing.assert_allclose(shown_bias, counts.mean(axis=0) / truth.counts_per_dps, atol=6e-4)


def test_the_home_screen_names_the_source(tmp_path) -> None:
    async def drive() -> None:
        app = TumblecalApp(simulator, tmp_path, source_name="BNO055 over UART on /dev/ttyUSB0")
        async with app.run_test(size=(80, 24)) as pilot:
            source = app.screen.query_one("#source")
            assert str(source.render()) == "source: BNO055 over UART on /dev/ttyUSB0"
            assert source.size.height == 1
            shown = str(app.screen.query_one("#session").render())
            assert shown == "session: none yet (made on the first capture)"
            await open_step(pilot, "minmax")
            await pilot.press("space")
            await until(pilot, lambda: "recording" in status(app))
            await pilot.press("space", "escape")
            await until(pilot, lambda: isinstance(app.screen, HomeScreen))
            session = app.bench.session
            assert session is not None
            shown = str(app.screen.query_one("#session").render())
            assert shown == f"session: {session.id}  ({session.path})"

    asyncio.run(drive())


def test_the_readout_gives_the_time_the_rows_span_from_their_first() -> None:
    """An imported rest's clock read 1839.6 s at its first row and 3600 s at its last: it
    was shown as 3600 s. The course's min/max files, one after another, start again."""
    readout = Readout(("t_s", "gx", "gy", "gz"), {})
    readout.show(np.array([[1839.5, 0, 0, 0], [1843.25, 0, 0, 0]]), 2)
    readout.show(np.array([[3600.0, 0, 0, 0]]), 3)
    assert str(readout.render()).splitlines()[0] == "3 samples, 1760.5 s"
    again = Readout(("t_s", "mx", "my", "mz"), {})
    again.show(
        np.array([[271.0, 0, 0, 0], [300.5, 0, 0, 0], [134.0, 0, 0, 0], [160.0, 0, 0, 0]]), 4
    )
    assert again.elapsed_s == 29.5 + 26.0


def test_an_adafruit_examples_lines_show_the_chips_own_calibration_status(tmp_path) -> None:
    """The example runs the chip in NDOF, where it calibrates itself: its status is shown as
    it prints it, beside the coverage the app finds, as the status rises."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    statuses = [(0, 3, 0, 1)] * 20 + [(3, 3, 2, 1)] * 400

    unplugged = threading.Event()

    def prints() -> None:  # the board, a loop each 10 ms until it is unplugged
        for status in statuses:
            if unplugged.is_set():
                return
            loop = adafruit_loop((0.1, 0.2, 9.8), (20.0, 1.0, -40.0), (0.0,) * 3, status=status)
            with contextlib.suppress(BlockingIOError):  # no one reads it: the line is lost
                os.write(master, loop.encode())
            time.sleep(0.01)

    board = threading.Thread(target=prints, daemon=True)

    async def drive() -> None:
        app = TumblecalApp(lambda step, stop: SerialLines(os.ttyname(slave), stop=stop), tmp_path)
        async with app.run_test(size=(80, 24)) as pilot:
            await open_step(pilot, "tumble")
            board.start()
            await pilot.press("space")
            readout = app.screen.query_one(Readout)
            await until(pilot, lambda: "its own calibration" in str(readout.render()))
            first = str(readout.render()).splitlines()[0]
            assert re.fullmatch(r"\d+ samples, \d+\.\d s, chip at 27 degC, its own "
                                r"calibration S(0|3) G3 A(0|2) M1", first), first  # fmt: skip
            await until(pilot, lambda: "S3 G3 A2 M1" in str(readout.render()))
            await pilot.press("space")
            await until(pilot, lambda: "samples recorded" in status(app))

    os.set_blocking(master, False)
    try:
        asyncio.run(drive())
    finally:
        unplugged.set()
        board.join()
        os.close(master)
        os.close(slave)


def test_the_app_records_from_the_chip_over_its_uart_and_shows_its_temperature(tmp_path) -> None:
    counts = (np.arange(60 * 9).reshape(60, 9) * 11) % 201 - 100
    with PtyBNO055(BNO055Chip(counts, temp_c=31)) as chip:

        async def drive() -> None:
            app = TumblecalApp(lambda step, _stop: BNO055Uart(chip.path), tmp_path)
            async with app.run_test(size=(80, 24)) as pilot:
                await open_step(pilot, "gyro-bias")
                await pilot.press("space")
                await until(pilot, lambda: app.screen.samples > 30)
                shown = str(app.screen.query_one(Readout).render()).splitlines()[0]
                assert re.fullmatch(r"\d+ samples, \d+\.\d s, chip at 31 degC", shown), shown
                await pilot.press("space")
                await until(pilot, lambda: "complete" in status(app))

        asyncio.run(drive())
    (folder,) = tmp_path.iterdir()
    session = Session.open(folder)
    assert session.device["driver"] == "bno055-uart"
    table = session.read_raw("gyro-bias")
    assert set(table.get("temp")[:, 0]) == {31.0}
    chip_rates = {tuple(row) for row in counts[:, 6:9].astype(float)}
    assert {tuple(row) for row in table.get("gx", "gy", "gz")} <= chip_rates  # the chip's own


def test_a_captures_rows_reach_the_screen_batched_and_every_one_once() -> None:
    now = [0.0]
    sent: list[np.ndarray] = []
    batch = RowBatch(sent.append, interval_s=0.2, clock=lambda: now[0])
    blocks = [np.full((5, 2), float(k)) for k in range(10)]
    for k, block in enumerate(blocks):  # 20 blocks a second, as a capture writes them
        now[0] = k * 0.05
        batch.add(block)
    # the first at once, then one batch per 0.2 s: at 0.2 s (blocks 1..4) and 0.4 s (5..8)
    assert [len(rows) for rows in sent] == [5, 20, 20]
    batch.flush()  # the capture ended: the last block is shown too
    assert [len(rows) for rows in sent] == [5, 20, 20, 5]
    np.testing.assert_array_equal(np.vstack(sent), np.vstack(blocks))
    batch.flush()
    assert len(sent) == 4  # nothing pending: nothing sent
