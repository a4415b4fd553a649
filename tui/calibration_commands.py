"""Calibration-file commands: export for other tools, apply to data, diff two calibrations."""

import argparse
import json
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from tumblecal.algorithms.autopilot import (
    AUTOPILOTS,
    autopilot_parameters,
    calibration_comments,
    parameter_file,
)
from tumblecal.algorithms.compare import diff_calibrations
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.export import bno055_profile, c_header, ros_yaml
from tumblecal.algorithms.live_check import LiveCheck
from tumblecal.algorithms.motioncal import LIBRARIES, Library, motioncal_document
from tumblecal.algorithms.replay import checked_calibration, revision_calibration
from tumblecal.algorithms.result import jsonable
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.files import read_calibration_file
from tumblecal.algorithms.simulate import device_counts
from tumblecal.algorithms.sketch_events import event_units_said
from tumblecal.algorithms.steps import SENSOR_COLUMNS, UNITS
from tumblecal.algorithms.tables import Table, format_rows, units_read_as
from tumblecal.tui.arguments import units_flag
from tumblecal.tui.interrupts import exit_code, interrupted_by
from tumblecal.tui.output import named, output_to, report, say, write_output
from tumblecal.tui.session_commands import open_session, session_argument, sessions_flag
from tumblecal.tui.step_inputs import recording_tables

EXPORT_FORMATS = ("json", "c-header", "bno055-profile", "ros-yaml", "motioncal", "ardupilot", "px4")
LIBRARY_HELP = (
    "the board's calibration library, whose units the offsets go in: adafruit "
    "(Adafruit_Sensor_Calibration: m/s^2, rad/s; its AHRS `calibration` sketch) or pjrc "
    "(NXPMotionSense: g, dps; its `CalibrateSensors`); the magnetometer's are uT in both"
)


DEFAULT_LIBRARY = "adafruit"


def library_flag(parser: argparse.ArgumentParser, used_by: str = "") -> None:
    """`--library`, None where not given, so a command it means nothing to can refuse it."""
    used = f"{used_by}: " if used_by else ""
    parser.add_argument(
        "--library", choices=LIBRARIES, help=f"{used}{LIBRARY_HELP} (default {DEFAULT_LIBRARY})"
    )


def library_of(args: argparse.Namespace) -> Library:
    return LIBRARIES[args.library or DEFAULT_LIBRARY]


def refuse_flags(
    args: argparse.Namespace, dests: Iterable[str], meant_for: str, why: str = ""
) -> None:
    """Refuse the first of the flags `dests` given, which the rest of the command leaves
    meaningless: "--flag is for MEANT_FOR[WHY]: leave it out"."""
    for dest in dests:
        if getattr(args, dest) is not None:
            flag = "--" + dest.replace("_", "-")
            raise CalibrationError(f"{flag} is for {meant_for}{why}: leave it out")


def instance_flag(parser: argparse.ArgumentParser, used_by: str) -> None:
    parser.add_argument(
        "--instance",
        type=int,
        help=f"{used_by}: which of the vehicle's sensors, in its autopilot's own numbering "
        "(ArduPilot's 1..3, PX4's 0..3; default its first)",
    )


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    export = commands.add_parser("export", help="write a session's calibration for other tools")
    session_argument(export)
    export.add_argument("--format", choices=EXPORT_FORMATS, default="json", help="(json)")
    export.add_argument("-o", "--output", type=Path, required=True, help="a file, or - for stdout")
    export.add_argument(
        "--revision", help="an earlier revision's calibration (0001, ...), not calibration.json's"
    )
    library_flag(export, "motioncal")
    instance_flag(export, "ardupilot, px4")
    export.add_argument(
        "--vehicle-id",
        type=int,
        help="px4: the vehicle's MAVLink system id, which QGroundControl checks the file's "
        "against (1)",
    )
    sessions_flag(export)
    export.set_defaults(run=run_export)

    apply = commands.add_parser(
        "apply",
        help="correct a CSV with a calibration file",
        description="Correct a log with a calibration file, a chunk of lines at a time: a log "
        "still being written (tail -f imu.log | tumblecal apply cal.json - --sensor mag -o -) "
        "is corrected as it arrives, and Ctrl-C keeps every row corrected.",
    )
    apply.add_argument("calibration", type=Path, help="a calibration.json")
    apply.add_argument(
        "file", type=Path, help="the recording to correct (CSV or text log; - for stdin)"
    )
    apply.add_argument(
        "--sensor", choices=("accel", "mag", "gyro"), required=True, help="which to correct"
    )
    apply.add_argument("--columns", help="the sensor's three columns")
    units_flag(
        apply,
        "what one unit (g, uT, dps) of the sensor reads as in the log (default: its format's, "
        "as an Adafruit example's m/s^2, else the calibration's counts); taken to the "
        "calibration's counts first",
    )
    apply.add_argument("-o", "--output", type=Path, required=True, help="a file, or - for stdout")
    apply.set_defaults(run=run_apply)

    diff = commands.add_parser("diff", help="what changed between two calibrations")
    for name, which in (("first", "older"), ("second", "newer")):
        diff.add_argument(
            name,
            help=f"the {which}: a calibration file, or a session (its calibration.json) with "
            "@NNNN for one of its revisions (bench@0001)",
        )
    diff.add_argument("--json", action="store_true", help="print the differences as JSON")
    sessions_flag(diff)
    diff.set_defaults(run=run_diff)


def session_calibration(session: Session, revision: str | None) -> dict[str, Any]:
    """calibration.json, checked against its revision's fits, or the named revision's."""
    if revision is None:
        return checked_calibration(session)
    return revision_calibration(session, revision)


def named_calibration(name: str, args: argparse.Namespace) -> dict[str, Any]:
    """A diff argument's calibration: a file, else a session with an optional @revision."""
    if Path(name).is_file() or name.endswith(".json"):  # a missing file is said to be one
        return read_calibration_file(Path(name))
    session_name, at, revision = name.rpartition("@")
    if not at or not (revision.isdigit() or not revision):  # a path may hold an @ of its own
        return session_calibration(open_session(name, args), None)
    return session_calibration(open_session(session_name, args), revision)


def run_export(args: argparse.Namespace) -> int:
    for dest, formats in (
        ("instance", AUTOPILOTS),
        ("vehicle_id", ("px4",)),
        ("library", ("motioncal",)),
    ):
        if args.format not in formats:
            refuse_flags(args, [dest], f"--format {' or '.join(formats)}")
    session = open_session(args.session, args)
    calibration = session_calibration(session, args.revision)
    notes = []
    if args.format == "json":
        text = json.dumps(calibration, indent=2) + "\n"
    elif args.format == "c-header":
        text = c_header(calibration)
    elif args.format == "bno055-profile":
        profile = bno055_profile(calibration)
        text = json.dumps(profile, indent=2) + "\n"
        notes = [f"  clipped {clipped}" for clipped in profile["clipped"]]
    elif args.format == "motioncal":
        document = motioncal_document(calibration, library_of(args))
        text = json.dumps(document, indent=2) + "\n"
        notes = [f"  {note}" for note in document["notes"]]
    elif args.format in AUTOPILOTS:
        parameters = autopilot_parameters(calibration, AUTOPILOTS[args.format], args.instance)
        comments = calibration_comments(calibration, parameters)
        text = parameter_file(parameters, comments, args.vehicle_id or 1)
        notes = [f"  {note}" for note in parameters.notes]
    else:
        text = ros_yaml(calibration)
    write_output(args.output, text)
    report(
        args.output,
        "\n".join(
            [
                f"wrote {args.format} of {session.id} revision {calibration['revision']} to "
                f"{named(args.output)}",
                *notes,
            ]
        ),
    )
    return 0


def run_apply(args: argparse.Namespace) -> int:
    """Correct the log a chunk of lines at a time, writing each as it is corrected: a log of any
    length in the memory of a chunk, and one still being written as it arrives. Ctrl-C keeps
    what was corrected."""
    calibration = read_calibration_file(args.calibration)
    sensors = calibration.get("sensors", {})
    if args.sensor not in sensors:
        raise CalibrationError(
            f"{args.calibration} has no {args.sensor} calibration "
            f"(it has {', '.join(sensors) or 'none'})"
        )
    A = np.array(sensors[args.sensor]["A"], dtype=float)
    b = np.array(sensors[args.sensor]["b"], dtype=float)
    unit = sensors[args.sensor]["unit"]
    # against the field the fit was made for, as the app checks a capture live
    check = LiveCheck.of({**calibration, "sensors": {args.sensor: sensors[args.sensor]}})
    axes = tuple(SENSOR_COLUMNS[args.sensor])
    rows, read_as = 0, None
    stopped: KeyboardInterrupt | None = None
    with output_to(args.output) as out:
        try:
            for table in recording_tables(args.file):
                raw = table.select(args.columns, args.sensor)
                raw, read_as = in_calibration_counts(
                    raw, table, calibration, args.sensor, dict(args.units)
                )
                corrected = raw @ A.T + b
                values = np.column_stack([corrected, np.linalg.norm(corrected, axis=1)])
                times = table.times_s()
                if not rows:
                    names = [f"{name}_{unit}" for name in axes] + [f"norm_{unit}"]
                    out.write(",".join(["t_s", *names] if times is not None else names) + "\n")
                if times is not None:
                    values = np.column_stack([times, values])
                out.write(format_rows(values))
                out.flush()  # a reader downstream has each chunk as it is corrected
                rows += len(values)
                if check is not None:
                    check.add(
                        raw if times is None else np.column_stack([times, raw]),
                        (axes if times is None else ("t_s", *axes)),
                    )
        except KeyboardInterrupt as interrupt:  # the rows corrected so far are written
            stopped = interrupt
    report(
        args.output,
        f"corrected {rows} {args.sensor} rows into {named(args.output)} "
        f"(corrected = A @ raw + b, in {unit})"
        + ("" if check is None or not rows else f"; norm error RMS {check.errors()}"),
    )
    if read_as is not None:
        report(args.output, read_as)
    for mismatch in [] if check is None else check.mismatches():
        told = "" if read_as is not None else f"; or give the log's with --units {args.sensor}=N"
        report(args.output, f"warning: {mismatch}{told}")
    if stopped is not None:
        print(f"tumblecal: {interrupted_by(stopped)}", file=sys.stderr)
        return exit_code(stopped)
    return 0


def in_calibration_counts(
    raw: np.ndarray,
    table: Table,
    calibration: dict[str, Any],
    sensor: str,
    told: dict[str, float],
) -> tuple[np.ndarray, str | None]:
    """A log's readings in the counts the calibration was fitted in, and what they were read
    as, where the log's counts per unit (`--units`, else its format's) are others."""
    wanted = device_counts(calibration.get("device", {}))[sensor]
    logged = told.get(sensor, table.counts_per_unit.get(sensor))
    if logged is None or logged == wanted:
        return raw, None
    unit = UNITS[sensor]
    if sensor in told or not (table.events or table.units_from):
        said = f"read the log's {sensor} at {logged:g} per {unit} (--units)"
    elif table.events is not None:
        said = event_units_said({sensor: logged}, table.events, f"give --units {sensor}=1")
    else:
        said = units_read_as({sensor: logged}, table.units_from)
    return raw * (wanted / logged), f"{said}, and took it to the calibration's {wanted:g}"


def run_diff(args: argparse.Namespace) -> int:
    first = named_calibration(args.first, args)
    second = named_calibration(args.second, args)
    result = diff_calibrations(first, second)
    if args.json:
        print(json.dumps(jsonable(result), indent=2))
        return 0
    say(
        f"{args.first} (session {first['session']}, revision {first['revision']}) -> "
        f"{args.second} (session {second['session']}, revision {second['revision']})"
    )
    if result["device_changes"]:
        say(
            "devices: "
            + ", ".join(
                f"{key} {first['device'].get(key)} -> {second['device'].get(key)}"
                for key in result["device_changes"]
            )
            + ": two sensors' calibrations, so the changes below are between sensors"
        )
    for name, change in result["sensors"].items():
        was, now = change["algorithms"]
        if change["same"]:
            say(f"{name}: {was if was == now else f'{was} -> {now}'}, the same A and b")
            continue
        say(f"{name}: {was} -> {now}")
        if len(set(change["counts_per_unit"])) > 1:
            before, after = (
                "unstated" if c is None else f"{c:g}" for c in change["counts_per_unit"]
            )
            say(
                f"  raw values read at {before} -> {after} counts per {change['unit']}: A and b "
                "map other units, and the norms compare the fits on the first one's raw values"
            )
        before, after = (axes or "its own" for axes in change["axes"])
        if before != after:  # A and b turn whole; the norms say whether the fit changed
            say(f"  axes: {before} -> {after}, so A and b turn; the norms compare the fits")
        say(
            f"  change in A (largest {100 * change['A_change_max_relative']:.3f}% of its "
            "largest entry):"
        )
        for row in change["A_change"]:
            say("    [" + "  ".join(f"{v:+.4e}" for v in row) + "]")
        say(
            "  change in b ("
            + change["unit"]
            + "): "
            + ", ".join(f"{v:+.5g}" for v in change["b_change"])
        )
        say(
            f"  corrected norms differ by {change['norm_difference_rms_pct']:.3f}% RMS, "
            f"{change['norm_difference_max_pct']:.3f}% at most"
        )
    for side, names in (("first", result["only_in_first"]), ("second", result["only_in_second"])):
        if names:
            say(f"only in the {side}: {', '.join(names)}")
    return 0
