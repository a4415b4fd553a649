"""The Textual app: the lab's steps on a home screen, a capture screen for each.

The app owns the long-lived parts, a `Workbench` its screens share: how to open the source, and
the session being recorded into (made on the first capture). `make run` starts it on the
simulated BNO055.
"""

import asyncio
import select
import signal
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar

from textual.app import App, ComposeResult
from textual.binding import Binding, BindingType
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Static
from textual.worker import Worker, WorkerState

from tumblecal.algorithms.replay import Replay, newest_fits
from tumblecal.algorithms.result import Calibration
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import SessionError
from tumblecal.drivers.source import Source
from tumblecal.tui.capture_screen import CaptureScreen
from tumblecal.tui.interrupts import STOP_SIGNALS
from tumblecal.tui.report import norm_rms_pct, rms_error, short_field_text
from tumblecal.tui.state import BoardPort, Workbench
from tumblecal.tui.step_guide import GUIDES


class HomeScreen(Screen[None]):
    """Every capture step with its state; enter opens one."""

    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("enter", "open", "Open step"),
        Binding("n", "new_session", "New session"),
        Binding("q", "app.quit", "Quit"),
    ]

    def __init__(self, bench: Workbench) -> None:
        super().__init__()
        self.bench = bench

    def compose(self) -> ComposeResult:
        yield Header()
        if self.bench.source_name:
            yield Static(f"source: {self.bench.source_name}", id="source")
        if self.bench.local_field is not None:
            yield Static(f"field here: {short_field_text(self.bench.local_field)}", id="place")
        yield Static(id="session")
        yield DataTable(id="steps", cursor_type="row", zebra_stripes=True)
        yield Static("enter: open a step   n: new session   q: quit", id="help")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("step", "state", "samples", "norm RMS % (validation)")
        self.refresh_steps()

    def on_screen_resume(self) -> None:
        self.refresh_steps()

    def refresh_steps(self) -> None:
        session = self.bench.session
        if session is not None:
            session.reload()  # with what another tumblecal recorded into it meanwhile
        self.query_one("#session", Static).update(
            f"session: {session.id}  ({session.path})"
            if session
            else "session: none yet (made on the first capture)"
        )
        table = self.query_one(DataTable)
        row = table.cursor_row
        table.clear()
        replay = self.bench.last_replay
        saved = saved_fits(session) if session is not None and replay is None else None
        for step in GUIDES:
            record = (session.steps.get(step) if session else None) or {}
            table.add_row(
                step,
                step_state(session, step),
                str(record.get("samples", "")),
                fit_summary(replay, step) if saved is None else summary(saved.get(step, {})),
                key=step,
            )
        table.move_cursor(row=row)

    def action_open(self) -> None:
        table = self.query_one(DataTable)
        step = list(GUIDES)[table.cursor_row]
        self.app.push_screen(CaptureScreen(step, self.bench))

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.app.push_screen(CaptureScreen(str(event.row_key.value), self.bench))

    def action_new_session(self) -> None:
        self.bench.new_session()
        self.refresh_steps()
        self.notify("the next capture starts a new session")


def step_state(session: Session | None, step: str) -> str:
    """A step's state on the home screen: as its manifest has it, unless it is being recorded
    now, or its raw file is gone or changed since its capture (then no fit can read it)."""
    if session is None or step not in session.steps:
        return "-"
    if session.being_recorded(step):
        return "recording"
    return session.raw_damage(step) or str(session.steps[step].get("status", "-"))


def fit_summary(replay: Replay | None, step: str) -> str:
    """`accel 1.02  mag 1.06`: per sensor, the newest fit's validation (else train) norm RMS;
    `not fitted` where the newest replay could not fit the step."""
    if replay is not None and step in replay.failed:
        return "not fitted"
    fit = replay.fits.get(step) if replay else None  # tumble-validation shows under tumble
    return summary(fit.calibrations) if fit is not None else ""


def summary(calibrations: Mapping[str, Calibration]) -> str:
    """`accel 1.02  mag 1.06`: each sensor's validation (else train) norm RMS; a fit with no
    norm, its RMS error in its units (`accel 0.0053 g`)."""
    parts = []
    for sensor, calibration in calibrations.items():
        rms = norm_rms_pct(calibration, "validation")
        if rms is None:
            rms = norm_rms_pct(calibration, "train")
        error = rms_error(calibration)
        if rms is not None:
            parts.append(f"{sensor} {rms:.2f}")
        elif error is not None:
            parts.append(f"{sensor} {error:.2g} {calibration.unit}")
    return "  ".join(parts)


def saved_fits(session: Session) -> dict[str, dict[str, Calibration]]:
    """The calibrations of the session's newest revision by step: what a session reopened
    shows before this app has fitted anything (none, where its fits cannot be read)."""
    try:
        return newest_fits(session)
    except SessionError:  # `check` names what is wrong with them
        return {}


class TumblecalApp(App[None]):
    """Capture and calibrate a BNO055 step by step."""

    CSS_PATH = "tumblecal.tcss"
    TITLE = "tumblecal"

    def __init__(
        self,
        open_source: Callable[[str, Callable[[], bool]], Source],
        sessions_dir: Path,
        label: str = "tui",
        session: Session | None = None,
        source_name: str | None = None,
        local_field: dict[str, Any] | None = None,
        board: BoardPort | None = None,
    ) -> None:
        super().__init__()
        self.bench = Workbench(
            open_source,
            sessions_dir,
            label,
            source_name,
            session,
            local_field=local_field,
            board=board,
        )

    def on_mount(self) -> None:
        self.sub_title = "corrected = A @ raw + b"
        self.push_screen(HomeScreen(self.bench))
        self.watch_for_hang_up()

    def watch_for_hang_up(self) -> None:
        """Leave as `q` would when the terminal goes away: a dropped SSH link (SIGHUP, or a
        terminal that just reads as closed) or a SIGTERM. The recording stops and its step is
        closed with every row, rather than the app dying mid-block or spinning on a dead tty."""
        loop = asyncio.get_running_loop()
        for number in STOP_SIGNALS:
            loop.add_signal_handler(number, self.exit, None, 128 + number)  # as a shell reports
        terminal = sys.__stdin__
        if self.is_headless or terminal is None or not terminal.isatty():
            return
        poller = select.poll()
        poller.register(terminal.fileno(), 0)  # reports only hang-up and errors; reads nothing

        def check_terminal() -> None:
            if poller.poll(0):
                self.exit(None, 128 + signal.SIGHUP)

        self.set_interval(0.5, check_terminal)

    def on_unmount(self) -> None:
        loop = asyncio.get_running_loop()
        for number in STOP_SIGNALS:
            loop.remove_signal_handler(number)

    def on_worker_state_changed(self, event: Worker.StateChanged) -> None:
        """The unexpected, once for every worker: a line to report, not a crash."""
        if event.state == WorkerState.ERROR:
            error = event.worker.error
            self.notify(
                f"internal error: {type(error).__name__}: {error} (a bug: please report it; the "
                "rows recorded so far are in the session)",
                severity="error",
                timeout=30,
            )
