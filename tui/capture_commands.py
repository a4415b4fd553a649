"""Headless capture into a session, and the app on a chosen source."""

import argparse
import json
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from tumblecal.algorithms.coverage import RunningCoverage
from tumblecal.algorithms.local_field import reads_mag
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import SessionError, being_recorded_error
from tumblecal.algorithms.session.names import check_step
from tumblecal.algorithms.steps import COVERAGE_SENSORS, SENSOR_COLUMNS, unrecordable
from tumblecal.drivers.bno055_uart import BNO055Uart
from tumblecal.drivers.capture import capture
from tumblecal.drivers.pipe_stream import STDIN_PORT, KeptFifo, is_pipe
from tumblecal.drivers.replay import ReplayedStep
from tumblecal.drivers.serial_lines import LINES_TIMEOUT_S, SerialLines
from tumblecal.drivers.simulator import SimulatedBNO055
from tumblecal.drivers.source import NINE_AXES, Source, SourceError, never
from tumblecal.drivers.usb_hid import BRIDGE_LAYOUT, FIELD_TYPES, UsbHid
from tumblecal.tui.arguments import (
    LOCATION_HELP,
    hid_report,
    located,
    location,
    positive_float,
    positive_int,
    random_seed,
    session_name,
    units_flag,
)
from tumblecal.tui.calibration_commands import (
    library_flag,
    library_of,
    refuse_flags,
)
from tumblecal.tui.capture_summary import summary_json, summary_lines
from tumblecal.tui.interrupts import HeldStop, exit_code, interrupted_by
from tumblecal.tui.output import OutputError, say
from tumblecal.tui.session_commands import (
    existing_session,
    open_session,
    session_for_import,
    sessions_dir,
    sessions_flag,
)
from tumblecal.tui.state import BoardPort

DRIVERS = ("bno055", "lines", "hid", "simulator", "replay")


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    grab = commands.add_parser("capture", help="record a step from a sensor into a session")
    grab.add_argument("step", help="the lab step: tumble, gyro-bias, six-position, ...")
    grab.add_argument(
        "--into", required=True, type=session_name, help="a session id or path, or a label"
    )
    grab.add_argument(
        "--seconds",
        type=positive_float,
        default=60.0,
        help="how long a recording, in its own time: --speed 10 records 60 s in 6 (with "
        "--resume: how much more)",
    )
    grab.add_argument(
        "--resume",
        action="store_true",
        help="continue the step's interrupted capture (a pulled cable, a killed process), or "
        "add to a recorded six-position, minmax, gyro-scale or tumble (a side missed, a gap in "
        "the coverage, a turn)",
    )
    grab.add_argument(
        "--json",
        action="store_true",
        help="print what was captured as one JSON object: the session, the rows, coverage",
    )
    grab.add_argument(
        "--location",
        type=location,
        metavar="LAT,LON[,ALT_M]",
        help=LOCATION_HELP + "; recorded with a step that reads the magnetometer",
    )
    driver_flags(grab, default="bno055")
    grab.set_defaults(run=run_capture)

    app = commands.add_parser("app", help="the interactive app: every step, live coverage")
    app.add_argument("--label", default="tui", help="label of the new session it records into")
    app.add_argument(
        "--into",
        type=session_name,
        help="go on with a session (id, path, or the newest with this label)",
    )
    app.add_argument(
        "--location",
        type=location,
        metavar="LAT,LON[,ALT_M]",
        help=LOCATION_HELP + "; recorded with every step that reads the magnetometer",
    )
    driver_flags(app, default="simulator")
    library_flag(app, "send (s, a tumble's screens, from a board running MotionCal's sketch)")
    app.set_defaults(run=run_app)


# flags that only some drivers read, and their defaults: given another value for another
# driver, a flag is refused, never ignored (a --port beside the app's default simulator would
# record simulated rows as the sensor's, a --rate beside it would not be the rows' rate)
DRIVER_FLAGS: dict[str, tuple[str, tuple[str, ...], object]] = {
    "port": ("--port", ("bno055", "lines"), None),
    "hid": ("--hid", ("hid",), None),
    "hid_report": ("--hid-report", ("hid",), None),
    "origin": ("--from", ("replay",), None),
    "columns": ("--columns", ("lines",), None),
    "baud": ("--baud", ("lines",), 115200),
    "rate": ("--rate", ("bno055", "lines", "hid"), 100.0),
    "seed": ("--seed", ("simulator",), 0),
    "speed": ("--speed", ("simulator", "replay"), 1.0),
}
NAMING_FLAGS = ("port", "hid", "origin")  # each names its driver where --driver is not given


def driver_flags(parser: argparse.ArgumentParser, default: str) -> None:
    parser.add_argument(
        "--driver",
        choices=DRIVERS,
        help=f"({default}; without it, --port means bno055, --hid hid and --from replay)",
    )
    parser.set_defaults(default_driver=default)
    parser.add_argument(
        "--port",
        help="serial port or pyserial URL (bno055, lines); - or a FIFO: the lines a program "
        "prints (lines)",
    )
    parser.add_argument("--baud", type=positive_int, help="lines: the port's speed")
    parser.add_argument(
        "--columns",
        help="lines: the names of a line's values (default: those a header line names, else "
        + ",".join(NINE_AXES)
        + ")",
    )
    parser.add_argument("--hid", help="hid: VID:PID in hex (2341:8036) or a hidraw path")
    parser.add_argument(
        "--hid-report",
        type=hid_report,
        metavar="ID:TYPE:FIELDS",
        help="hid: the bridge's input report, its id (0: none), field type ("
        + ", ".join(FIELD_TYPES)
        + "; a be suffix for big-endian) and fields in order: axes, _ for one passed over, and "
        "t_ms, t_us or t_s for its own clock, which then times the rows; NAME=TYPE for a field "
        "of another type, as t_ms=uint32 (default 1:int16:"
        + ",".join(NINE_AXES)
        + ", the chip's registers)",
    )
    units_flag(
        parser,
        "lines, hid: what one unit (g, uT, dps) reads as, where not the BNO055's counts "
        "(1000, 16, 16): a sketch printing m/s^2 and uT gives accel=9.80665 and mag=1",
    )
    parser.add_argument("--rate", type=positive_float, help="samples/s")
    parser.add_argument("--seed", type=random_seed, help="simulator seed")
    parser.add_argument("--speed", type=positive_float, help="simulator/replay pace")
    parser.add_argument("--from", dest="origin", help="session to replay (replay)")
    # the defaults the refusals in check_source_flags tell a flag given from
    parser.set_defaults(**{flag: default for flag, (_, _, default) in DRIVER_FLAGS.items()})
    sessions_flag(parser)


def step_opener(args: argparse.Namespace) -> Callable[[str, Callable[[], bool]], Source]:
    """How the app opens the flags' source for a step; `stop()` ends a wait to open. A FIFO is
    kept open from capture to capture, so the program writing it goes on (see KeptFifo), and
    the header text lines had names the next capture's rows where none comes again."""
    kept: KeptFifo | None = None
    header: str | None = None

    def open_for(step: str, stop: Callable[[], bool]) -> Source:
        nonlocal kept, header
        if step == "ellipse2d":  # the lab's first step is on simulated points, whatever the sensor
            return SimulatedBNO055(args.seed, step, args.speed)
        step_args = argparse.Namespace(**{**vars(args), "step": step})
        if chosen_driver(step_args) != "lines":
            return open_source(step_args, stop)
        if is_pipe(args.port):
            kept = kept or KeptFifo(args.port, LINES_TIMEOUT_S)
            kept.take_up()
        try:
            source = open_source(step_args, stop, kept, header)
        except BaseException:
            if kept is not None:
                kept.close()  # for the next capture to take up
            raise
        header = getattr(source, "header", None) or header
        return source

    return open_for


def run_app(args: argparse.Namespace) -> int:
    from tumblecal.tui.app import TumblecalApp  # textual loads only for the app

    check_source_flags(args)  # a missing --port is said now, not at the first capture
    # the port a board's lines come on, which a calibration may go back to
    sends = args.driver == "lines" and not is_pipe(args.port)
    if not sends:
        refuse_flags(
            args, ["library"], "a board running MotionCal's sketch, its lines on a serial port"
        )
    # an existing session continues; a new label names the session the first capture makes
    session = existing_session(args.into, args) if args.into else None
    label = args.into if args.into and session is None else args.label
    if args.driver == "lines" and args.port == STDIN_PORT:
        raise SessionError(
            "the app reads its keys from the terminal, so --port - cannot bring it the lines: "
            "have the program write to a FIFO (mkfifo /tmp/imu) and give --port /tmp/imu, or "
            "record with `tumblecal capture STEP --port -`"
        )
    if not (sys.stdin.isatty() and sys.stdout.isatty()):  # a script's pipe or cron: no screen
        raise OutputError(
            "the app needs a terminal to draw in (over SSH: ssh -t); to record without one, "
            "use `tumblecal capture STEP --into LABEL`"
        )
    field = None if args.location is None else located(args.location, None, "mag")
    board = BoardPort(args.port, args.baud, library_of(args)) if sends else None
    app = TumblecalApp(
        step_opener(args), sessions_dir(args), label, session, source_name(args), field, board
    )
    app.run()
    return app.return_code or 0


def chosen_driver(args: argparse.Namespace) -> str:
    """--driver, else the one driver the flags given name (--port: the BNO055's own UART, or
    the lines a program prints where it is a pipe), else the command's default."""
    if args.driver is None:
        implied = [DRIVER_FLAGS[flag][1][0] for flag in NAMING_FLAGS if getattr(args, flag)]
        args.driver = implied[0] if len(implied) == 1 else args.default_driver
        if implied == ["bno055"] and is_pipe(args.port):
            args.driver = "lines"
    return str(args.driver)


def check_source_flags(args: argparse.Namespace) -> None:
    """Refuse driver flags that cannot name a source, before a port is opened."""
    driver = chosen_driver(args)
    for flag, (name, drivers, default) in DRIVER_FLAGS.items():
        if getattr(args, flag) not in (None, default) and driver not in drivers:
            listed = " or ".join([", ".join(drivers[:-1]), drivers[-1]] if drivers[1:] else drivers)
            raise SessionError(
                f"{name} is for --driver {listed}, and the {driver} driver takes none: leave it "
                f"out, or give --driver {drivers[0]}"
            )
    if args.driver in ("bno055", "lines") and not args.port:
        raise SessionError(f"--driver {args.driver} needs --port (`tumblecal ports` lists them)")
    if args.driver == "hid":
        hid_device(args.hid)
    if args.driver == "replay":
        replay_origin(args)
    if args.units and args.driver not in ("lines", "hid"):
        own = "its session's" if args.driver == "replay" else "the chip's (1 mg, 1/16 uT, 1/16 dps)"
        raise SessionError(
            f"--units is for a sketch's or a bridge's values (--driver lines or hid): the "
            f"{args.driver} driver's counts are {own}; leave it out"
        )


def open_source(
    args: argparse.Namespace,
    stop: Callable[[], bool] = never,
    fifo: KeptFifo | None = None,
    header: str | None = None,
) -> Source:
    """The source the flags name, refused at once where its rows cannot make the step. A
    source that waits to open (for a header, or a FIFO's writer) gives up where `stop()`;
    `fifo`, one the app keeps open, is read in place of opening the port, and `header`, the
    one text lines had in the capture before, names rows as wide as it (see SerialLines)."""
    source = _source(args, stop, fifo, header)
    unread = [sensor for sensor, _ in args.units if SENSOR_COLUMNS[sensor][0] not in source.columns]
    if unread:
        source.close()
        raise SourceError(
            f"--units {unread[0]}=...: the source ({source_name(args)}) reads no {unread[0]} "
            f"(it reads {', '.join(source.columns[1:])}); leave it out"
        )
    lacking = unrecordable(args.step, source.columns)
    if lacking is not None:
        source.close()
        how = (
            "name its values with --columns, or have the sketch print them"
            if args.driver == "lines"
            else "capture it from a source that reads them"
        )
        raise SourceError(
            f"{args.step} needs {lacking}, and the source ({source_name(args)}) reads "
            f"{', '.join(source.columns[1:])}: {how}; nothing was recorded"
        )
    return source


def _source(
    args: argparse.Namespace,
    stop: Callable[[], bool],
    fifo: KeptFifo | None,
    header: str | None,
) -> Source:
    check_source_flags(args)
    units = dict(args.units)
    if args.driver == "bno055":
        return BNO055Uart(args.port, args.rate)
    if args.driver == "lines":
        columns = None
        if args.columns is not None:
            columns = tuple(name.strip() for name in args.columns.split(",") if name.strip())
        return SerialLines(
            args.port,
            columns,
            args.baud,
            args.rate,
            counts_per_unit=units,
            stop=stop,
            stream=fifo,
            header=header,
        )
    if args.driver == "hid":
        return UsbHid(
            **hid_device(args.hid),
            layout=args.hid_report or BRIDGE_LAYOUT,
            rate_hz=args.rate,
            counts_per_unit=units,
        )
    if args.driver == "simulator":
        return SimulatedBNO055(args.seed, args.step, args.speed)
    return ReplayedStep(replay_origin(args).path, args.step, args.speed)


def source_name(args: argparse.Namespace) -> str:
    """The source in a few words, for the app's home screen."""
    return {
        "bno055": f"BNO055 over UART on {args.port}, {args.rate:g} samples/s",
        "lines": (
            "text lines piped in"
            if args.port == STDIN_PORT
            else f"text lines a program writes to {args.port}"
            if is_pipe(args.port)
            else f"text lines on {args.port} at {args.baud} baud"
        ),
        "hid": f"USB-HID {args.hid}"
        + (f", report {args.hid_report.text}" if args.hid_report else ""),
        "simulator": f"simulated BNO055 (seed {args.seed}, {args.speed:g}x speed)",
        "replay": f"replay of {args.origin} ({args.speed:g}x speed)",
    }[args.driver]


def hid_device(spec: str | None) -> dict[str, Any]:
    """UsbHid's arguments for `--hid`: a hidraw path, or VID:PID in hex."""
    if not spec:
        raise SessionError("--driver hid needs --hid VID:PID or --hid /dev/hidrawN")
    if spec.startswith("/"):
        return {"path": spec.encode()}
    try:
        vendor, product = (int(part, 16) for part in spec.split(":"))
    except ValueError:
        raise SessionError(f"--hid {spec!r}: give VID:PID in hex, such as 2341:8036") from None
    return {"vendor_id": vendor, "product_id": product}


def replay_origin(args: argparse.Namespace) -> Session:
    if not args.origin:
        raise SessionError("--driver replay needs --from SESSION")
    return open_session(args.origin, args)


def run_capture(args: argparse.Namespace) -> int:
    check_step(args.step)
    if args.location is not None and args.resume:
        raise SessionError(
            "--location is recorded as a step begins, and --resume goes on with one: record "
            "the place with `tumblecal replay SESSION --location ...`"
        )
    field = None if args.location is None else located(args.location, None, "mag")
    source = open_source(args)
    try:
        if field is not None and not reads_mag(source.columns):
            raise SessionError(
                f"--location sizes a magnetometer to the Earth's field there, and this source "
                f"reads {', '.join(source.columns)}: leave it out"
            )
        if args.resume and existing_session(args.into, args) is None:
            # never a new, empty session to resume nothing in
            raise SessionError(f"no session {args.into} to resume: check --into")
        session, made = session_for_import(args, source.device())
        if session.holds(args.step) and not args.resume:
            raise SessionError(already_recorded(session, args.step))
        progress = Progress(args.step, source.columns)
        try:
            with HeldStop() as held:
                result = capture(
                    source,
                    session,
                    args.step,
                    args.seconds,
                    progress.update,
                    held.check,
                    resume=args.resume,
                    options=None if field is None else {"local_field": field},
                )
        except KeyboardInterrupt as interrupt:
            progress.done()
            kept = session.steps.get(args.step, {}).get("samples", 0)
            if not session.holds(args.step):
                if made:
                    session.remove_if_empty()
                said = "nothing was recorded"
            else:
                said = (
                    f"{kept} samples kept in {session.id} step {args.step} (incomplete); add "
                    "--resume to continue it"
                )
            print(f"tumblecal: {interrupted_by(interrupt)}; {said}", file=sys.stderr)
            return exit_code(interrupt)
        progress.done()
    finally:
        source.close()
    # a session made for this capture that got no row is no session: `sessions` stays clean
    gone = made and result.samples == 0 and session.remove_if_empty()
    if result.samples == 0 and result.error is not None:
        raise SessionError(
            f"{result.error}; nothing was recorded"
            + ("" if gone else f" ({session.id} is as it was)")
        )
    if result.ran_out:
        raise SessionError(
            f"the {source_name(args)} has no rows after the {result.samples} that {args.step} "
            f"in {session.id} holds: nothing was added, and the step is as it was"
        )
    if result.added == 0 and result.error is None:
        # a BNO055 wired to its own UART speaks only when asked: silence on the lines driver
        asked = (
            " (a BNO055 on its own UART sends nothing until asked: use --driver bno055)"
            if args.driver == "lines" and not result.notes
            else ""
        )
        raise SessionError(
            f"no samples arrived in {args.seconds:g} s"
            + (f" ({'; '.join(result.notes)})" if result.notes else "")
            + f"; check the port, the driver and its flags{asked}, then capture {args.step} "
            + ("again with --resume" if args.resume else "again")
        )
    for note in result.notes:
        say(f"warning: {note}", sys.stderr)
    where = f"{session.id} step {args.step}"
    if result.error is not None:
        raise SessionError(
            f"{result.error}; {result.samples} samples kept in {where} (incomplete)"
            + ("; add --resume to continue it" if session.resumable(args.step) else "")
        )
    table = session.read_raw(args.step)
    if args.json:
        print(json.dumps(summary_json(session, args.step, table, result), indent=2))
        return 0
    more = f" more, {result.samples} in all," if result.added < result.samples else ""
    print(f"captured {result.added} samples{more} into {where} ({session.path})")
    for line in summary_lines(session, args.step, table):
        say(line)
    return 0


def already_recorded(session: Session, step: str) -> str:
    """Why a capture cannot start a recorded step, and what to do instead."""
    if session.being_recorded(step):
        return str(being_recorded_error(session.id, step))
    if session.resumable(step):
        return (
            f"{session.id} holds an interrupted {step} capture: add --resume to continue it, or "
            "capture into another session"
        )
    if session.can_add_to(step):
        return (
            f"{session.id} already holds a {step} step: add --resume to record more into it (a "
            "side missed, a gap in the coverage, a turn), or capture into another session"
        )
    return (
        f"{session.id} already holds a {step} step; capture into another session (a recorded "
        "step is never rewritten)"
    )


class Progress:
    """A line on a terminal's stderr, redrawn at most twice a second; silent in scripts.

    A step that turns the sensor also shows how much of the sphere each field has covered, so
    a user over SSH sees which way is still missing without the app.
    """

    def __init__(self, step: str, columns: tuple[str, ...]) -> None:
        self.step = step
        self.samples = 0
        self.live = sys.stderr.isatty()
        self._shown = 0.0
        # kept only where it is shown: a sphere fit now and then is no work for a script
        self.coverage = {
            sensor: ([columns.index(name) for name in SENSOR_COLUMNS[sensor]], RunningCoverage())
            for sensor in COVERAGE_SENSORS.get(step, ())
            if self.live and set(SENSOR_COLUMNS[sensor]) <= set(columns)
        }

    def update(self, rows: np.ndarray) -> None:
        self.samples += len(rows)
        for where, coverage in self.coverage.values():
            coverage.add(rows[:, where])
        now = time.monotonic()
        if self.live and now - self._shown >= 0.5:
            self._shown = now
            print(f"\r{self.line()}\x1b[K", end="", file=sys.stderr, flush=True)

    def line(self) -> str:
        """`tumble: 1234 samples, accel 62% mag 54% of the sphere`."""
        shares = [
            f"{sensor} {100 * coverage.summary['sections_share']:.0f}%"
            for sensor, (_, coverage) in self.coverage.items()
            if coverage.summary
        ]
        covered = f", {' '.join(shares)} of the sphere" if shares else ""
        return f"{self.step}: {self.samples} samples{covered}"

    def done(self) -> None:
        if self.live:
            print(file=sys.stderr)
