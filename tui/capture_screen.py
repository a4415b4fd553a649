"""One lab step: record it from the source with live coverage and readings, then fit the session.

The capture runs in a thread worker that writes every block to the session before it posts the
block here; this screen only draws. Stopping, a pulled cable or leaving the screen all keep the
rows already read.
"""

import contextlib
import math
import time
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, VerticalScroll
from textual.message import Message
from textual.screen import Screen
from textual.timer import Timer
from textual.widgets import Footer, Header, Sparkline, Static
from textual.worker import get_current_worker

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.live_check import LiveCheck
from tumblecal.algorithms.live_quality import holds_count
from tumblecal.algorithms.local_field import reads_mag
from tumblecal.algorithms.replay import (
    Replay,
    checked_calibration,
    compare_methods,
    replay_session,
    restate_mag_axes,
    session_options,
    suggested_mag_axes,
)
from tumblecal.algorithms.session.directory import Session, same_source
from tumblecal.algorithms.session.errors import SessionError, being_recorded_error
from tumblecal.algorithms.session.raw import RawTail
from tumblecal.algorithms.simulate import BNO055_COUNTS, device_counts
from tumblecal.algorithms.sketch_events import FORMATS as EVENT_FORMATS
from tumblecal.algorithms.steps import SENSOR_COLUMNS, TUMBLE_STEPS, UNITS, StepOptions
from tumblecal.algorithms.tables import MOTIONCAL_LINES
from tumblecal.drivers.capture import Capture, capture
from tumblecal.drivers.source import OpeningStopped, SourceError
from tumblecal.tui.faults import fault_text
from tumblecal.tui.motioncal_commands import NOT_SAVED, send_to_board
from tumblecal.tui.report import methods_text, step_results
from tumblecal.tui.state import BoardPort, Workbench
from tumblecal.tui.step_guide import GUIDES
from tumblecal.tui.step_quality import PLOT_TITLES, axis_sides_text
from tumblecal.tui.widgets import CoverageMap, Readout, ScatterPlot, StepQuality, update_text

NORM_HISTORY = 200
FOLLOW_INTERVAL_S = 0.5  # how often a step another tumblecal records is read for new rows
SHOW_EVERY_S = 0.2  # how often a capture's new rows reach the screen


class RowBatch:
    """A capture's rows, passed on to the screen at most every `interval_s` (and all of them
    by `flush`): the capture writes a block 20 times a second, and redrawing the maps as often
    took half a core, where a robot's computer has little to spare and SSH little bandwidth."""

    def __init__(
        self,
        send: Callable[[NDArray[np.float64]], object],
        interval_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.send = send
        self.interval_s = SHOW_EVERY_S if interval_s is None else interval_s
        self.clock = clock
        self._pending: list[NDArray[np.float64]] = []
        self._sent_at = -math.inf

    def add(self, rows: NDArray[np.float64]) -> None:
        self._pending.append(rows)
        if self.clock() - self._sent_at >= self.interval_s:
            self.flush()

    def flush(self) -> None:
        if self._pending:
            rows, self._pending = np.vstack(self._pending), []
            self.send(rows)
        self._sent_at = self.clock()


class Block(Message, bubble=False):
    """Rows the capture has just written."""

    def __init__(self, rows: NDArray[np.float64], columns: tuple[str, ...]) -> None:
        super().__init__()
        self.rows = rows
        self.columns = columns


def runs_fusion(device: dict[str, Any]) -> bool:
    """Whether the source runs the chip in a fusion mode, where it calibrates itself and its
    CALIB_STAT says how far: an Adafruit example's lines (NDOF, their default), not the BNO055
    driver's AMG; MotionCal's sketches read the sensors raw."""
    return device.get("line_format") in {events.name for events in EVENT_FORMATS}


class CaptureEnded(Message, bubble=False):
    """The capture stopped: how, and what it kept."""

    def __init__(self, result: Capture | None, error: str | None) -> None:
        super().__init__()
        self.result = result
        self.error = error


class Fitted(Message, bubble=False):
    """A replay of the session finished, or failed with a message."""

    def __init__(self, replay: Replay | None, error: str | None) -> None:
        super().__init__()
        self.replay = replay
        self.error = error


class Compared(Message, bubble=False):
    """The tumble fitted by every method, as text, or why it could not be."""

    def __init__(self, text: str | None, error: str | None) -> None:
        super().__init__()
        self.text = text
        self.error = error


class SentToBoard(Message, bubble=False):
    """The calibration went to the board and came back, or why not."""

    def __init__(self, said: str | None, error: str | None) -> None:
        super().__init__()
        self.said = said
        self.error = error


class CaptureScreen(Screen[None]):
    """Record one step; `space` starts and stops, `f` fits every recorded step, `escape` leaves."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("space", "record_or_stop", "Record/stop"),
        Binding("f", "fit", "Fit"),
        Binding("t", "next_turn", "Next turn", show=False),
        Binding("m", "methods", "Methods"),  # the tumble steps only (check_action)
        Binding("a", "mag_axes", "Mag axes"),  # where the tumble's dip check names a turn
        Binding("s", "send", "Send"),  # to the board, where the tumble came from MotionCal's sketch
        Binding("escape", "leave", "Back"),
        Binding("q", "app.quit", "Quit"),  # a recording ends with its step closed, as on a hang-up
    ]

    def __init__(self, step: str, bench: Workbench) -> None:
        super().__init__()
        self.step = step
        self.bench = bench
        self.guide = GUIDES[step]
        self.samples = 0
        self.recording = False
        self.norms: list[float] = []
        self.norm_sensor: str | None = None  # whose magnitude the trace shows
        self.has_maps = any(sensor in ("accel", "mag") for sensor in self.guide.sensors)
        self.turn = 1  # gyro-scale: the turn being recorded, one axis each
        self.own_turns = False  # the source marks the turns itself (the simulator does)
        self.following: tuple[RawTail, tuple[str, ...], Timer] | None = None
        self.check: LiveCheck | None = None  # the session's calibration on a live capture

    def compose(self) -> ComposeResult:
        yield Header()
        yield Static(f"[b]{self.guide.title}[/b]  {self.guide.how}", id="how")
        if "xy" in self.guide.sensors:
            yield ScatterPlot()
        with Horizontal(id="maps", classes="" if self.has_maps else "empty"):
            for sensor in self.guide.sensors:
                if sensor in ("accel", "mag"):
                    session = self.bench.session
                    apart = session is not None and session.holds("tumble-validation")
                    holds = holds_count(self.step, apart) if sensor == "accel" else None
                    yield CoverageMap(sensor, holds, id=f"map-{sensor}")
        yield Readout((), dict(BNO055_COUNTS))
        if self.has_maps:
            yield Static("", id="check")
        if StepQuality.shown_for(self.step):
            yield StepQuality(self.step, dict(BNO055_COUNTS))
        if any(sensor != "xy" for sensor in self.guide.sensors) and self.step not in PLOT_TITLES:
            # a rest's drift and a turn plot their angle instead
            with Horizontal(id="norm-trace"):
                yield Static("", id="norms-range")  # the trace is scaled to its own range
                yield Sparkline([], id="norms")
        yield Static("space: record", id="status")
        with VerticalScroll(id="results"):
            yield Static("", id="result")
        yield Footer()

    def on_mount(self) -> None:
        for check in self.query("#check"):
            check.display = False
        self.show_recorded()

    def read_in(
        self, counts_per_unit: dict[str, float], rate_hz: float | None = None, fusion: bool = False
    ) -> None:
        """Show the samples at these counts per unit (and rate, where known); `fusion`, where
        the chip runs a fusion mode, its own calibration status too."""
        readout = self.query_one(Readout)
        readout.counts_per_unit = counts_per_unit
        readout.fusion = fusion
        for quality in self.query(StepQuality):
            quality.recorded_in(counts_per_unit, rate_hz)

    def show_recorded(self) -> None:
        """A step the session already holds opens showing it: its coverage, quality and count,
        read in the step's own units (an imported log's may differ from the chip's)."""
        session = self.bench.session
        if session is None or not session.holds(self.step):
            return
        try:
            table = session.read_raw(self.step)
        except SessionError as error:
            self.notify(str(error), severity="error", timeout=10)
            self.set_status("its recorded rows cannot be read: the message says why.  esc: back")
            return
        counts = dict(session_options(session, self.step, StepOptions()).counts_per_unit)
        self.read_in(counts, session.steps[self.step].get("rate_hz"))
        self.show_block(Block(table.data, table.columns))
        if table.has("axis", "reading", "expected"):
            self.show_axis_holds(table.get("axis", "expected"))
        if session.being_recorded(self.step):  # in another terminal: show it as it grows
            timer = self.set_interval(FOLLOW_INTERVAL_S, self.follow_recording)
            self.following = (session.tail_raw(self.step, table), table.columns, timer)
        self.say_recorded(self.samples, session.steps[self.step].get("status") == "complete")

    def show_axis_holds(self, axis_expected: NDArray[np.float64]) -> None:
        """The course's six-position holds, a reading of one axis a row (imported from its
        AccelX/Y/Z files): the sides they hold, and no map, as they point no way."""
        for coverage in self.query(CoverageMap):
            coverage.unmapped = "one axis a row: nothing to map"
            coverage.refresh()
        for quality in self.query(StepQuality):
            quality.text = axis_sides_text(*axis_expected.T)
            quality.refresh()
        for trace in self.query("#norm-trace"):  # nor a norm
            trace.display = False

    def follow_recording(self) -> None:
        """The rows another tumblecal records into this step, shown as they arrive, until it
        ends: then the step reads as that capture left it."""
        session = self.bench.session
        if session is None or self.following is None:
            return
        tail, columns, timer = self.following
        recording = session.being_recorded(self.step)  # asked first: rows until now are written
        try:
            rows = tail.read()
        except SessionError as error:
            recording = False
            self.notify(str(error), severity="error", timeout=10)
        else:
            if len(rows):
                self.show_block(Block(rows, columns))
        if recording:
            self.say_recorded(self.samples, False)
            return
        timer.stop()
        self.following = None
        self.catch_up_maps()
        session.reload()
        self.say_recorded(self.samples, session.steps[self.step].get("status") == "complete")

    def catch_up_maps(self) -> None:
        """A capture that ended shows the live figures of every row it recorded."""
        for coverage in self.query(CoverageMap):
            coverage.catch_up()

    def say_recorded(self, samples: int, complete: bool) -> None:
        session = self.bench.session
        if session is not None and session.being_recorded(self.step):
            self.set_status(
                f"{samples} samples so far: another tumblecal is recording this step.  esc: back"
            )
            return
        state = "complete" if complete else "incomplete"
        more = ""
        if self.resuming():
            more = "   space: record more" if complete else "   space: continue"
        self.set_status(f"{samples} samples recorded ({state}).  f: fit{more}   esc: back")

    # recording -------------------------------------------------------------------------------

    def action_record_or_stop(self) -> None:
        if self.recording:
            self.workers.cancel_group(self, "capture")
            self.set_status("stopping...")
        elif self.resuming():
            self.recording = True
            self.start_check()
            adding = self.bench.session is not None and self.bench.session.can_add_to(self.step)
            how = "adding to the rows recorded" if adding else "continuing the capture"
            if self.step == "gyro-scale":  # a turn after those recorded, marked as they were
                self.own_turns = False  # until the source shows it marks its own
                self.turn += 1
                self.query_one(StepQuality).reset(f"turn {self.turn}: ")
                how = f"turn {self.turn}, added  t: next turn"
            self.set_status(f"[b red]● recording[/] ({how})  space: stop")
            self.record(resume=True)
        elif self.bench.session is not None and self.bench.session.being_recorded(self.step):
            self.notify(
                str(being_recorded_error(self.bench.session.id, self.step)),
                severity="warning",
                timeout=8,
            )
        elif self.bench.session is not None and self.bench.session.holds(self.step):
            cut_short = self.bench.session.steps[self.step].get("status") != "complete"
            why = (
                "a gyro-scale turn cut short cannot be continued"
                if cut_short  # every other step cut short is resumable, and space resumes it
                else f"{self.step} is already recorded in this session, and a recorded step is "
                "never rewritten"
            )
            self.notify(
                f"{why}: escape, then n for a new session",
                severity="warning",
                timeout=8,
            )
        else:
            self.recording = True
            self.start_check()
            turns = f" turn {self.turn}  t: next turn " if self.step == "gyro-scale" else "  "
            self.set_status(f"[b red]● recording[/]{turns}space: stop")
            self.record()

    def start_check(self) -> None:
        """Apply the session's calibration, if it has one, to the capture about to start."""
        session = self.bench.session
        self.check = None
        if session is not None and self.has_maps:
            with contextlib.suppress(SessionError):  # none yet, or one `check` calls damaged
                self.check = LiveCheck.of(session.read_calibration(), self.guide.sensors)
        for widget in self.query("#check").results(Static):
            widget.display = self.check is not None
            widget.update(self.check.text() if self.check is not None else "")

    def drop_check(self, check: LiveCheck) -> None:
        """A calibration of another sensor says nothing of this one's samples."""
        self.check = None
        self.query_one("#check", Static).update(
            f"calibration {check.revision} is of another sensor than this source: not applied"
        )

    def recorded_options(self, columns: Sequence[str]) -> dict[str, Any] | None:
        """What a step begun here records besides its source: where it turns, for a step that
        reads the magnetometer (`--location`)."""
        field = self.bench.local_field
        return None if field is None or not reads_mag(columns) else {"local_field": field}

    def resuming(self) -> bool:
        """Whether space continues this step's capture in the current session: an interrupted
        one (a pulled cable), or a complete one more can be added to (a side missed, a gap in
        the coverage, a turn); a gyro-scale turn cut short cannot be continued."""
        session = self.bench.session
        return session is not None and (
            session.resumable(self.step) or session.can_add_to(self.step)
        )

    @work(thread=True, exclusive=True, group="capture", exit_on_error=False)
    def record(self, resume: bool = False) -> None:
        worker = get_current_worker()
        try:
            source = self.bench.open_source(self.step, lambda: worker.is_cancelled)
        except OpeningStopped:  # space again, or q, while it waited: nothing to say but that
            self.post_message(CaptureEnded(None, None))
            return
        except (SourceError, CalibrationError, OSError) as error:
            self.post_message(CaptureEnded(None, str(error)))
            return
        device = source.device()
        check = self.check
        if check is not None and not same_source(check.device, device):
            self.app.call_from_thread(self.drop_check, check)
        # a sketch's values in m/s^2 or uT (`--units`) are shown as what they are
        self.app.call_from_thread(
            self.read_in,
            device_counts(device),
            fusion=runs_fusion(device),
        )
        batch = RowBatch(lambda rows: self.post_message(Block(rows, source.columns)))
        try:
            session = self.bench.session_for(device)
            result = capture(
                source,
                session,
                self.step,
                math.inf,
                on_block=batch.add,
                stop=lambda: worker.is_cancelled,
                tags={"turn": lambda: float(self.turn)} if self.step == "gyro-scale" else None,
                resume=resume,
                options=self.recorded_options(source.columns),
            )
        except (CalibrationError, OSError) as error:
            batch.flush()  # every row the capture kept is shown before it is said to end
            self.post_message(CaptureEnded(None, str(error)))
            return
        except Exception as error:  # a bug: said, where the screen went on saying "recording"
            said = fault_text(error)
            batch.flush()
            kept = "the rows read are kept" + (
                ", and space continues the capture" if self.resuming() else ""
            )
            self.post_message(CaptureEnded(None, f"{said}; {kept}"))
            return
        finally:
            source.close()
        batch.flush()
        problem = None
        if result.error is not None:
            problem = f"{result.error}; {result.samples} rows kept" + (
                ", and space continues the capture" if self.resuming() else ""
            )
        self.post_message(CaptureEnded(result, problem))

    def action_next_turn(self) -> None:
        """gyro-scale: the next samples belong to the next turn (about another axis)."""
        if self.step != "gyro-scale" or not self.recording:
            return
        if self.own_turns:
            self.notify("this source marks its own turns: t is not needed", timeout=5)
            return
        self.turn += 1
        self.query_one(StepQuality).reset(f"turn {self.turn}: ")  # gyro-scale always has one
        self.set_status(f"[b red]● recording[/] turn {self.turn}  t: next turn  space: stop")

    def follow_turns(
        self,
        turns: NDArray[np.float64],
        values: NDArray[np.float64],
        times: NDArray[np.float64] | None,
    ) -> None:
        """Show each of the source's own turns from its start, as `t` does for a person's."""
        if not self.own_turns:
            self.own_turns = True
            self.set_status(f"[b red]● recording[/] turn {self.turn}  space: stop")
        quality = self.query_one(StepQuality)
        starts = np.flatnonzero(np.r_[True, np.diff(turns) != 0])
        for begin, end in zip(starts, [*starts[1:], len(turns)], strict=True):
            if int(turns[begin]) != self.turn:
                self.turn = int(turns[begin])
                quality.reset(f"turn {self.turn}: ")
                self.set_status(f"[b red]● recording[/] turn {self.turn}  space: stop")
            quality.add(values[begin:end], None if times is None else times[begin:end])

    @on(Block)
    def show_block(self, message: Block) -> None:
        rows, columns = message.rows, message.columns
        self.samples += len(rows)
        readout = self.query_one(Readout)
        readout.columns = columns
        readout.show(rows, self.samples)
        if "xy" in self.guide.sensors and all(name in columns for name in ("x", "y")):
            self.query_one(ScatterPlot).add(rows[:, [columns.index("x"), columns.index("y")]])
        carried = [  # the sensors whose three columns the rows have (none for the 2D points)
            s
            for s in self.guide.sensors
            if SENSOR_COLUMNS.get(s) and all(name in columns for name in SENSOR_COLUMNS[s])
        ]
        if self.norm_sensor is None and carried and len(rows):
            self.norm_sensor = carried[-1]  # one magnitude, kept: mixing units misleads
        for sensor in self.guide.sensors:
            names = SENSOR_COLUMNS.get(sensor, ())
            if sensor not in carried:
                if names and sensor != "gyro" and len(rows):  # a log of the accelerometer alone
                    coverage = self.query_one(f"#map-{sensor}", CoverageMap)
                    if coverage.unmapped is None:  # said once, not redrawn every block
                        coverage.unmapped = f"the rows carry no {', '.join(names)}"
                        coverage.refresh()
                continue
            values = rows[:, [columns.index(name) for name in names]]
            times = rows[:, columns.index("t_s")] if "t_s" in columns else None
            if sensor != "gyro":
                self.query_one(f"#map-{sensor}", CoverageMap).add(values, times)
            if sensor == self.guide.sensors[0] and self.query(StepQuality):
                if "turn" in columns:  # a source that marks its own turns (the simulator)
                    self.follow_turns(rows[:, columns.index("turn")], values, times)
                else:
                    self.query_one(StepQuality).add(values, times)
            if sensor == self.norm_sensor:
                self.norms += np.linalg.norm(values, axis=1).tolist()
        self.norms = self.norms[-NORM_HISTORY:]
        if self.check is not None and self.recording:
            self.check.add(rows, columns)
            update_text(self.query_one("#check", Static), self.check.text())
        if self.query(Sparkline) and self.norms and self.norm_sensor is not None:
            self.query_one(Sparkline).data = self.norms
            sensor = self.norm_sensor
            per_unit = self.query_one(Readout).counts_per_unit.get(sensor, 1.0)
            low, high = min(self.norms) / per_unit, max(self.norms) / per_unit
            range_text = f"|{sensor[0]}| {low:#.3g}..{high:#.3g} {UNITS[sensor]}"
            update_text(self.query_one("#norms-range", Static), range_text)

    @on(CaptureEnded)
    def capture_ended(self, message: CaptureEnded) -> None:
        self.recording = False
        self.refresh_bindings()  # `s`, once a board running MotionCal's sketch was recorded from
        self.catch_up_maps()
        if message.error:
            self.notify(message.error, severity="error", timeout=10)
        for note in message.result.notes if message.result is not None else ():
            self.notify(note, severity="warning", timeout=10)
        if message.result is not None and message.result.ran_out:
            self.notify(
                f"the source has no rows after the {message.result.samples} the step holds: "
                "nothing was added",
                severity="warning",
                timeout=10,
            )
            self.set_status("nothing recorded: the source played to its end.")
        elif message.result is not None and not message.result.added:
            kept = "as it was" if message.result.samples else "still free"
            self.notify(
                f"no samples arrived: check the port and the driver flags; the step is {kept}",
                severity="warning",
                timeout=10,
            )
            self.set_status("nothing recorded.  space: try again")
        elif message.result is not None:
            self.say_recorded(message.result.samples, message.result.complete)
        else:
            self.set_status("not recording.  space: try again")

    # fitting ---------------------------------------------------------------------------------

    def action_fit(self) -> None:
        if self.recording:
            self.notify("stop the recording first (space)", severity="warning")
            return
        session = self.bench.session
        if session is None:
            self.notify("nothing recorded yet: press space to record", severity="warning")
            return
        self.set_status("fitting...")
        self.fit(session)

    @work(thread=True, exclusive=True, group="fit", exit_on_error=False)
    def fit(self, session: Session) -> None:
        try:
            replay = replay_session(session)
        except (CalibrationError, ValueError, OSError) as error:
            self.post_message(Fitted(None, str(error)))
            return
        except Exception as error:  # a bug: said, where the screen went on saying "fitting"
            self.post_message(Fitted(None, fault_text(error)))
            return
        self.post_message(Fitted(replay, None))

    @on(Fitted)
    def fitted(self, message: Fitted) -> None:
        if message.error or message.replay is None:
            self.set_status("fit failed")
            self.notify(message.error or "fit failed", severity="error", timeout=10)
            return
        self.bench.last_replay = message.replay
        self.refresh_bindings()  # `a` where the dip check names a turn
        fit = message.replay.fits.get(self.step)
        warned = fit is not None and any(c.warnings for c in fit.calibrations.values())
        self.set_status(
            f"fitted: revision {message.replay.revision}, calibration.json written"
            + ("; warnings below (up, down)" if warned else "")
        )
        others = [step for step in message.replay.failed if step != self.step]
        if others:  # this step's own failure is the result shown below
            self.notify(
                "; ".join(f"{step} not fitted: {message.replay.failed[step]}" for step in others),
                severity="warning",
                timeout=10,
            )
        self.query_one("#result", Static).update(step_results(message.replay, self.step))
        if fit is not None and "xy" in fit.calibrations:
            plot = self.query_one(ScatterPlot)
            plot.show_corrected(fit.calibrations["xy"].apply(plot.raw))

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "methods":
            return self.step in TUMBLE_STEPS
        if action == "mag_axes":
            return self.step in TUMBLE_STEPS and self.turn_named() is not None
        if action == "send":
            return self.step in TUMBLE_STEPS and self.board_port() is not None
        return True

    def board_port(self) -> BoardPort | None:
        """The port a board running MotionCal's sketch brought the session's rows on, if so."""
        session = self.bench.session
        if session is None or session.device.get("line_format") != MOTIONCAL_LINES:
            return None
        return self.bench.board

    def action_send(self) -> None:
        """Send the newest fit to the board, as MotionCal's Send Cal does."""
        board, session = self.board_port(), self.bench.session
        if board is None or session is None:
            return
        if self.recording:
            self.notify("stop the recording first (space)", severity="warning")
            return
        if self.bench.last_replay is None:
            self.notify("fit first (f): s sends the fit to the board", severity="warning")
            return
        self.set_status(f"sending the calibration to {board.port}...")
        self.send(session, board)

    @work(thread=True, exclusive=True, group="send", exit_on_error=False)
    def send(self, session: Session, board: BoardPort) -> None:
        try:
            sent = send_to_board(
                checked_calibration(session), board.port, board.baud, board.library
            )
        except (CalibrationError, SourceError, OSError) as error:
            self.post_message(SentToBoard(None, str(error)))
            return
        except Exception as error:  # a bug: said, where the screen went on saying "sending"
            self.post_message(SentToBoard(None, fault_text(error)))
            return
        if sent.landed.saved is False:
            self.post_message(SentToBoard(None, NOT_SAVED))
            return
        self.post_message(SentToBoard(f"sent to {board.port}: {sent.said}", None))

    @on(SentToBoard)
    def sent_to_board(self, message: SentToBoard) -> None:
        if message.said is None:
            self.set_status("not sent")
            self.notify(message.error or "not sent", severity="error", timeout=10)
            return
        self.set_status(message.said)

    def turn_named(self) -> str | None:
        """The magnetometer axes the newest fit's dip check names (`--mag-axes`), if any."""
        replay = self.bench.last_replay
        return None if replay is None else suggested_mag_axes(replay)

    def action_mag_axes(self) -> None:
        """Calibrate the magnetometer into the accelerometer's axes, as the dip check names
        them: recorded with the tumble, as `replay --mag-axes` records them, and fitted."""
        name, session = self.turn_named(), self.bench.session
        if self.recording:
            self.notify("stop the recording first (space)", severity="warning")
            return
        if name is None or session is None:
            return
        try:
            restate_mag_axes(session, name)
        except SessionError as error:
            self.notify(str(error), severity="error", timeout=10)
            return
        self.set_status(f"magnetometer axes {name} recorded with the tumble; fitting...")
        self.fit(session)

    def action_methods(self) -> None:
        session = self.bench.session
        if self.recording or session is None or "tumble" not in session.steps:
            self.notify("record the tumble first (and stop it): m compares the methods on it")
            return
        self.set_status("fitting the tumble by every method...")
        self.compare(session)

    @work(thread=True, exclusive=True, group="fit", exit_on_error=False)
    def compare(self, session: Session) -> None:
        try:
            text = methods_text(session.id, compare_methods(session))
        except (CalibrationError, ValueError, OSError) as error:
            self.post_message(Compared(None, str(error)))
            return
        except Exception as error:  # a bug: said, where the screen went on saying "fitting"
            self.post_message(Compared(None, fault_text(error)))
            return
        self.post_message(Compared(text, None))

    @on(Compared)
    def compared(self, message: Compared) -> None:
        if message.text is None:
            self.set_status("the methods could not be compared")
            self.notify(message.error or "compare failed", severity="error", timeout=10)
            return
        self.set_status("every method on the same samples (nothing written)")
        self.query_one("#result", Static).update(message.text)

    def set_status(self, text: str) -> None:
        self.query_one("#status", Static).update(text)

    def action_leave(self) -> None:
        self.workers.cancel_group(self, "capture")
        self.dismiss()
