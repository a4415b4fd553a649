"""Headless capture: a source's blocks appended to a session step as they arrive.

Every block reaches the raw file before the next read, so a pulled cable, a Ctrl-C or a killed
process loses nothing already read: the step stays `incomplete` with every row kept, and a
finished capture records its sample count and sha256. A capture that got no row leaves no step,
so it can be recorded again.
"""

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.session.directory import Session, same_source
from tumblecal.algorithms.session.errors import SessionError, StorageError
from tumblecal.algorithms.session.names import SENSOR_STEPS, column_unit
from tumblecal.algorithms.session.raw import RawWriter
from tumblecal.drivers.serial_lines import BURST_ROWS
from tumblecal.drivers.source import Source, SourceError, never

BLOCK_S = 0.05  # 20 blocks a second: what a live screen redraws at most


@dataclass(frozen=True)
class Capture:
    """How a capture ended: the rows it kept, and the source's error if one stopped it."""

    session: Session
    step: str
    samples: int  # in the step, with those an interrupted capture kept when this one resumed it
    added: int  # by this capture
    error: SourceError | StorageError | None = None  # the sensor's side, or the disk's
    notes: tuple[str, ...] = ()  # what the source rode out: malformed lines, chip resets
    ran_out: bool = False  # a recording played (a replay) had no row after those the step held

    @property
    def complete(self) -> bool:
        """It ran its course; a source failure leaves the step incomplete."""
        return self.error is None


def capture(
    source: Source,
    session: Session,
    step: str,
    seconds: float,
    on_block: Callable[[NDArray[np.float64]], None] | None = None,
    stop: Callable[[], bool] = never,
    clock: Callable[[], float] = time.monotonic,
    tags: Mapping[str, Callable[[], float]] | None = None,
    resume: bool = False,
    options: Mapping[str, Any] | None = None,
) -> Capture:
    """Record `seconds` of `source`'s time (or until it runs out, or `stop()`) into `session`'s
    `step`.

    With `resume`, an interrupted capture of the step is continued, or a complete recording of
    one of ADDABLE_STEPS added to: its rows stay, and `t_s` goes on one sample period after the
    last of them, so the step reads as one recording.

    `tags` adds columns whose value is read as each block arrives, such as the `turn` a user is
    on; `options`, what a step begun records besides its source (`StepOptions`' names, as the
    `local_field` where it was recorded). A source failure ends the capture early and comes
    back in the result, not as an exception; anything else (KeyboardInterrupt too) propagates
    after the step is closed as incomplete.
    """
    # a source that knows the tag itself (a simulated turn column) keeps its own
    tags = {name: tag for name, tag in (tags or {}).items() if name not in source.columns}
    columns = (*source.columns, *tags)
    device = source.device()
    other_device = not resume and not same_source(device, session.device)
    # the session's device is its sensor steps' source; a step from another says its own
    if other_device and step in SENSOR_STEPS and session.take_device(device):
        other_device = False
    writer = _step_writer(
        source, device, session, step, seconds, columns, resume, options, other_device
    )
    continuation = _Continuation.of(writer, source, columns)
    # `seconds` are the recording's: a simulator or replay plays `pace` of them a wall second
    pace = float(getattr(source, "pace", 1.0))
    complete = False
    span = [math.inf, -math.inf]  # the first and last time of the rows this capture added
    past_end = False
    try:
        start = clock()
        while (left := seconds - (clock() - start) * pace) > 0 and not stop():
            rows = source.read(min(BLOCK_S, left / pace))
            if len(rows):
                rows = continuation.follow(rows)
                # `seconds` of the rows' own time: a read that runs past them is cut there
                within = rows[:, 0] < min(span[0], rows[0, 0]) + seconds
                past_end = not within.all()
                rows = rows[within]
            if len(rows):
                if tags:
                    values = [tag() for tag in tags.values()]
                    rows = np.column_stack([rows, np.tile(values, (len(rows), 1))])
                writer.append_block(rows)
                span = [min(span[0], rows[0, 0]), max(span[1], rows[-1, 0])]
                if on_block is not None:
                    on_block(rows)
            if getattr(source, "finished", False) or past_end:
                break
        complete = True
    except (SourceError, StorageError) as error:
        writer.close(complete=False)  # first: it counts the rows a full disk took
        return Capture(session, step, writer.samples, writer.added, error, source_notes(source))
    finally:
        writer.close(complete=complete and writer.added > 0)
        if not writer.samples:
            session.discard_empty_step(step)  # no row is no recording: the step stays free
    notes = source_notes(source) + slow_rows(writer.added, span[1] - span[0])
    if other_device and step in SENSOR_STEPS:
        notes += (
            f"{step} came from {device_name(device)}, the session's other steps from "
            f"{device_name(session.device)}: its calibration combines the two sensors (the "
            "step's options record its own device, and its fit uses that device's units)",
        )
    ran_out = not writer.added and bool(getattr(source, "finished", False))
    return Capture(session, step, writer.samples, writer.added, notes=notes, ran_out=ran_out)


def _step_writer(
    source: Source,
    device: dict[str, Any],
    session: Session,
    step: str,
    seconds: float,
    columns: tuple[str, ...],
    resume: bool,
    options: Mapping[str, Any] | None,
    other_device: bool,
) -> RawWriter:
    """The step begun, or with `resume` continued where its source is the one it was recorded
    from (a recording played again is told to go on after the rows kept)."""
    if resume:
        if step in session.steps:
            recorded = session.step_device(step)
            if not same_source(device, recorded):
                raise SessionError(
                    f"{step} in {session.id} was recorded from {device_name(recorded)}, this "
                    f"source is {device_name(device)}: continue it from the same sensor, or "
                    "capture into another session"
                )
        writer = session.resume_step(step, columns)
        go_on_after = getattr(source, "go_on_after", None)
        if go_on_after is not None:  # a recording played again would repeat the kept rows
            go_on_after(writer.samples)
        return writer
    step_options: dict[str, Any] = {
        **(options or {}),
        "driver": device.get("driver"),
        "requested_s": seconds if math.isfinite(seconds) else None,  # None: until stopped
    }
    if other_device:
        step_options["device"] = device
    units = {name: column_unit(name) for name in columns}
    return session.begin_step(step, columns, source.rate_hz, units, step_options)


@dataclass
class _Continuation:
    """Rows made to follow those a resumed step kept: a source's clock starts again at its
    own zero, and one that numbers its own turns starts again at 1."""

    follows: float | None  # the time the first new row takes; None for a new step
    turn_column: int | None
    turns_after: float = 0.0
    shift: float | None = None

    @classmethod
    def of(cls, writer: RawWriter, source: Source, columns: tuple[str, ...]) -> "_Continuation":
        last = writer.last_row
        if last is None:
            return cls(None, None)
        turn_column = columns.index("turn") if "turn" in source.columns else None
        turns_after = 0.0 if turn_column is None else float(last[turn_column])
        return cls(last[0] + 1.0 / source.rate_hz, turn_column, turns_after)

    def follow(self, rows: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.follows is None:
            return rows
        self.shift = self.follows - rows[0, 0] if self.shift is None else self.shift
        rows = rows.copy()
        rows[:, 0] += self.shift
        if self.turns_after and self.turn_column is not None:
            turn = rows[:, self.turn_column]  # a view: numbered in place
            turn[turn > 0] += self.turns_after
        return rows


TOLD_UNITS = ("serial-lines", "usb-hid")  # drivers whose counts per unit a user states
# rows a second under which a capture of SLOW_SPAN_S or more is said to be slow: a hold is
# found in 3 samples or more, and a turn integrated from them
SLOW_RATE_HZ = 5.0
SLOW_SPAN_S = 3.0


def slow_rows(added: int, seconds: float) -> tuple[str, ...]:
    """A note where the `added` rows came slower than SLOW_RATE_HZ over `seconds`."""
    if added < 3 or seconds < SLOW_SPAN_S or (added - 1) / seconds >= SLOW_RATE_HZ:
        return ()
    return (
        f"the rows came {(added - 1) / seconds:.1f} a second ({added} over {seconds:.1f} s), "
        "where a capture wants 10 or more: holds and turns are read off them; a program that "
        "sleeps between readings (the CircuitPython simpletest's time.sleep(1)) wants a "
        "shorter sleep",
    )


def device_name(device: Mapping[str, Any]) -> str:
    """A source in a few words: its driver, seed (a simulated sensor), port, and the units a
    sketch's or a bridge's values were said to be in (`--units`)."""
    seed, port = device.get("seed"), device.get("port")
    told = device.get("counts_per_unit") if device.get("driver") in TOLD_UNITS else None
    return (
        str(device.get("driver", "an unknown source"))
        + (f" (seed {seed})" if seed is not None else "")
        + (f" on {port}" if port else "")
        + (" with --units " + " ".join(f"{k}={v:g}" for k, v in told.items()) if told else "")
    )


def source_notes(source: Source) -> tuple[str, ...]:
    """What a source rode out, from the counters the drivers that meet it keep."""
    notes = []
    skipped, last = getattr(source, "skipped", 0), getattr(source, "last_skip", "")
    if skipped:
        notes.append(
            f"skipped {skipped} malformed line(s) or report(s)"
            + (f", the last {last!r}" if last else "")
        )
    if getattr(source, "pipe_ended", False):
        notes.append(
            f"the input on {getattr(source, 'port', 'the pipe')} ended (the program writing it "
            "closed it)"
        )
    bursts, delivered = getattr(source, "burst_rows", 0), getattr(source, "delivered", 0)
    if bursts > delivered / 2:
        notes.append(
            f"{bursts} of the {delivered} rows came {BURST_ROWS} or more at once: the program "
            "writing them holds its output in a buffer, so their times are guessed (spread "
            "between the bursts) and the app lags; have it write each line at once (python3 -u, "
            "or stdbuf -oL); a log file goes in with `tumblecal import`"
        )
    restarts = getattr(source, "clock_restarts", 0)
    if restarts:
        notes.append(
            f"the sketch's time went back {restarts} time(s) (the board reset, or its counter "
            "wrapped): the rows after go on in time from those before"
        )
    resets = getattr(source, "resets", 0)
    if resets:
        notes.append(
            f"the chip reset {resets} time(s) during the capture and was set up again (no row "
            "came from it meanwhile); check its power supply"
        )
    return tuple(notes)
