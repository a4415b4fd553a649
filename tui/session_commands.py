"""Session commands: simulate a session, import into one, replay, list and check them."""

import argparse
import contextlib
import json
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.local_field import LocalField, place
from tumblecal.algorithms.replay import (
    calibration_findings,
    compare_methods,
    replay_session,
    restate_counts,
    restate_local_field,
    restate_mag_axes,
    session_options,
)
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import SessionError, StorageError
from tumblecal.algorithms.session.files import atomic_write_text
from tumblecal.algorithms.session.names import (
    check_session_id,
    check_step,
    column_unit,
    find_sessions,
    is_label,
    is_session_id,
    labelled_sessions,
    path_argument,
)
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.session.recovery import recover_session
from tumblecal.algorithms.session.salvage import salvage_step
from tumblecal.algorithms.simulate import SESSION_DURATIONS_S, simulate_session
from tumblecal.algorithms.steps import STEP_SENSOR, TUMBLE_STEPS, UNITS, StepOptions
from tumblecal.algorithms.tumble import METHODS, TumbleOptions
from tumblecal.tui.arguments import (
    LOCATION_HELP,
    MAG_AXES_HELP,
    located,
    location,
    named_positive,
    positive_float,
    random_seed,
    session_name,
    signed_axes,
    units_flag,
)
from tumblecal.tui.output import say
from tumblecal.tui.report import describe_replay, local_field_text, methods_text
from tumblecal.tui.step_inputs import (
    StepInput,
    TimeSpec,
    load_side_by_side,
    load_step,
    load_tumble,
    recording_name,
)

DEFAULT_SESSIONS_DIR = "sessions"
BLOCK_ROWS = 50  # rows per append: what a live capture writes per message


def sessions_dir(args: argparse.Namespace) -> Path:
    """--sessions-dir, else $TUMBLECAL_SESSIONS, else ./sessions; refused where it is a file."""
    given, variable = getattr(args, "sessions_dir", None), os.environ.get("TUMBLECAL_SESSIONS")
    folder = Path(given or variable or DEFAULT_SESSIONS_DIR)
    if folder.exists() and not folder.is_dir():
        named = "--sessions-dir" if given else "TUMBLECAL_SESSIONS" if variable else None
        raise SessionError(
            f"{folder} is a file, not a folder of sessions: give "
            + (f"{named} a folder" if named else "--sessions-dir (or TUMBLECAL_SESSIONS) a folder")
        )
    return folder


def names_a_path(name: str) -> bool:
    """Whether a SESSION argument is a path by its form. A label may share its name with a
    folder here (./bench), so a bare name is a path only where it holds a session.json."""
    return os.sep in name or "/" in name or name in (".", "..")


def open_session(name: str, args: argparse.Namespace) -> Session:
    """A session by path, by id inside the sessions directory, or by label (its newest)."""
    return Session.open(session_folder(name, args))


def session_folder(name: str, args: argparse.Namespace) -> Path:
    """The folder of the session `name` names (see `open_session`), not yet read."""
    candidate = Path(name)
    if (candidate / "session.json").is_file() or (names_a_path(name) and candidate.is_dir()):
        return candidate
    if names_a_path(name):
        raise SessionError(f"{name}: no such session directory")
    folder = sessions_dir(args)
    if (folder / name).is_dir():  # Session.open says how a folder not named by an id fails
        return folder / name
    labelled = labelled_sessions(folder, name)
    if labelled:
        return labelled[-1]
    if not is_label(name):
        check_session_id(name)  # not an id either: raises, saying what ids look like
    here = (
        f"; the folder {name} here holds no session.json: give it as {path_argument(candidate)}"
        if candidate.is_dir()
        else ""
    )
    raise SessionError(
        f"no session {name} in {folder} (by id or label): `tumblecal sessions` lists them{here}"
    )


def session_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "session", type=session_name, help="a session id or path, or a label (its newest session)"
    )


def sessions_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--sessions-dir",
        type=Path,
        help="where sessions live (default $TUMBLECAL_SESSIONS or ./sessions)",
    )


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    importer = commands.add_parser("import", help="put foreign log files into a session step")
    importer.add_argument(
        "files", type=Path, nargs="+", metavar="FILE", help="CSV or text logs; - for stdin"
    )
    importer.add_argument("--step", required=True, help="the lab step the files record")
    importer.add_argument(
        "--sensor",
        type=sensor_list,
        help="whose columns (default: the step's); for a tumble logged to a file per sensor, "
        "one per file: accel,mag",
    )
    importer.add_argument("--columns", help="the sensor's columns, by number or name")
    importer.add_argument(
        "--rate", type=positive_float, help="sample rate, Hz, where there is no time"
    )
    importer.add_argument("--time-column", help="time column (default: t_s/t_ms by name)")
    importer.add_argument("--time-unit", choices=("s", "ms"), help="of the time column")
    units_flag(importer, "counts per unit of a sensor (per g, uT or dps), e.g. gyro=1")
    importer.add_argument("--reference", type=positive_float, help="the field magnitude (g or uT)")
    importer.add_argument("--mag-axes", type=signed_axes, metavar="AXES", help=MAG_AXES_HELP)
    importer.add_argument(
        "--location", type=location, metavar="LAT,LON[,ALT_M]", help=LOCATION_HELP
    )
    importer.add_argument(
        "--into",
        required=True,
        type=session_name,
        metavar="SESSION",
        help="a session (path or id), or a label for a new one",
    )
    sessions_flag(importer)
    importer.set_defaults(run=run_import)

    replay = commands.add_parser("replay", help="re-fit every step of a session as a new revision")
    session_argument(replay)
    replay.add_argument("--method", choices=METHODS, default="default", help="tumble fit method")
    replay.add_argument("--json", action="store_true", help="print the calibration file")
    replay.add_argument(
        "--mag-axes",
        type=signed_axes,
        metavar="AXES",
        help=MAG_AXES_HELP + "; recorded with the tumble",
    )
    replay.add_argument(
        "--location",
        type=location,
        metavar="LAT,LON[,ALT_M]",
        help=LOCATION_HELP + " (on the session's date); recorded with its magnetometer's steps",
    )
    units_flag(
        replay,
        "what one unit (g, uT, dps) of a sensor read as in the session's rows, where the "
        "device's counts were not (a sketch printing m/s^2: accel=9.80665); recorded with its "
        "steps",
    )
    sessions_flag(replay)
    replay.set_defaults(run=run_replay)

    listing = commands.add_parser("sessions", help="list sessions with status and metrics")
    sessions_flag(listing)
    listing.add_argument(
        "--json", action="store_true", help="print one JSON list, an object per session"
    )
    listing.set_defaults(run=run_sessions)

    check = commands.add_parser("check", help="verify a session's structure and hashes")
    session_argument(check)
    sessions_flag(check)
    check.add_argument(
        "--json",
        action="store_true",
        help="print the findings as one JSON object (status 1 still means problems)",
    )
    check.set_defaults(run=run_check)

    compare = commands.add_parser(
        "compare", help="the session's tumble by every method, validated on the same samples"
    )
    session_argument(compare)
    sessions_flag(compare)
    compare.add_argument("--json", action="store_true", help="print the comparison as JSON")
    compare.set_defaults(run=run_compare)

    recover = commands.add_parser(
        "recover",
        help="rebuild a session's lost or damaged session.json from its files, or keep the "
        "readable rows of a step's damaged raw file",
    )
    session_argument(recover)
    sessions_flag(recover)
    recover.add_argument(
        "--step",
        help="keep this step's readable rows where its raw file was cut short, garbled or "
        "changed (the file as it was is kept beside them)",
    )
    recover.add_argument(
        "--json", action="store_true", help="print what was rebuilt as one JSON object"
    )
    recover.set_defaults(run=run_recover)


def register_simulate(kinds: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    simulate = kinds.add_parser("session", help="a complete simulated session of every lab step")
    simulate.add_argument("--seed", type=random_seed, default=0, help="random seed (0)")
    simulate.add_argument("--label", default="simulated", help="label in the session id")
    simulate.add_argument(
        "--rate", type=positive_float, default=100.0, help="sample rate, Hz (100)"
    )
    simulate.add_argument(
        "--duration",
        action="append",
        default=[],
        type=named_positive(tuple(SESSION_DURATIONS_S), "tumble=40"),
        metavar="STEP=SECONDS",
        help=f"length of a step ({', '.join(SESSION_DURATIONS_S)})",
    )
    sessions_flag(simulate)
    simulate.set_defaults(run=run_simulate_session)


def run_simulate_session(args: argparse.Namespace) -> int:
    durations = dict(args.duration)
    steps, truth, device = simulate_session(args.seed, durations, args.rate)
    session = Session.create(
        sessions_dir(args), args.label, device, notes=f"simulated by tumblecal, seed {args.seed}"
    )
    atomic_write_text(session.path / "truth.json", json.dumps(truth, indent=2) + "\n")
    for step, recording in steps.items():
        units = {name: column_unit(name) for name in recording.columns}
        with session.begin_step(
            step, recording.columns, recording.rate_hz, units, recording.options
        ) as writer:
            for start in range(0, len(recording.data), BLOCK_ROWS):
                writer.append_block(recording.data[start : start + BLOCK_ROWS])
    replay = replay_session(session)
    print(f"{session.id}: {len(steps)} steps simulated, fitted as revision {replay.revision}")
    print(f"  {session.path}  (ground truth in truth.json)")
    if replay.failed:  # a short --duration may leave a step too little to fit
        raise CalibrationError(replay.failure_summary())
    return 0


def session_for_import(
    args: argparse.Namespace, device: dict[str, Any] | None = None
) -> tuple[Session, bool]:
    """--into names a session (path or id), or a label: the newest session with that label,
    or a new one (recording `device`) when there is none; and whether it was made just now."""
    found = existing_session(args.into, args)
    if found is not None:
        return found, False
    return Session.create(sessions_dir(args), args.into, device or {"driver": "import"}), True


def existing_session(name: str, args: argparse.Namespace) -> Session | None:
    """The session `name` names (a path, an id, or a label's newest), or None for a new label."""
    if (Path(name) / "session.json").is_file() or names_a_path(name):
        return open_session(name, args)
    folder = sessions_dir(args)
    if (folder / name).is_dir() or labelled_sessions(folder, name):
        return open_session(name, args)
    if is_session_id(name):  # an id no session has is a mistyped one, never a new label
        raise SessionError(
            f"no session {name} in {folder}: `tumblecal sessions` lists them; a new session is "
            "named by a label alone (--into bench), its id made from the time"
        )
    return None  # a label no session has yet


def sensor_list(text: str) -> tuple[str, ...]:
    """`--sensor accel`, or `accel,mag`: a sensor per file of one tumble."""
    sensors = tuple(text.split(","))
    unknown = [s for s in sensors if s not in ("accel", "mag", "gyro")]
    if unknown:
        raise argparse.ArgumentTypeError(
            f"{unknown[0]!r} is no sensor: use accel, mag or gyro, or one per file (accel,mag)"
        )
    return sensors


def _import_input(args: argparse.Namespace, step: str, time: TimeSpec) -> StepInput:
    """The files to import: a sensor per file side by side, every sensor a tumble's file
    names, or the one sensor or columns asked for."""
    sensors = args.sensor or ()
    if len(sensors) > 1 or (len(args.files) > 1 and sensors and step not in STEP_SENSOR):
        if step in STEP_SENSOR:
            raise CalibrationError(
                f"--sensor {','.join(sensors)} names a sensor per file of one tumble: a {step} "
                "step takes one sensor"
            )
        if args.columns is not None:
            raise CalibrationError(
                "--columns picks one file's columns: leave it out with a sensor per file"
            )
        return load_side_by_side(step, args.files, sensors, time)
    if not sensors and args.columns is None and step not in STEP_SENSOR:
        return load_tumble(args.step, args.files, time)  # every sensor the file names
    return load_step(args.step, args.files, sensors[0] if sensors else None, args.columns, time)


def _import_options(
    args: argparse.Namespace, step: str, loaded: StepInput
) -> tuple[dict[str, Any], dict[str, float]]:
    """What the step records of the flags given (its units, field, place and axes), each
    refused where the files imported hold no sensor it is for; and the counts per unit the
    files' own units implied."""
    options: dict[str, Any] = {}
    counts = dict(args.units)
    absent = sorted(set(counts) - set(loaded.sensor.split("+")))
    if absent:
        raise CalibrationError(
            f"--units {absent[0]}=...: the {step} step imported holds no {absent[0]} columns "
            f"(it holds {loaded.sensor.replace('+', ' and ')})"
        )
    implied = {s: c for s, c in loaded.counts_per_unit.items() if s not in counts}
    counts = {**implied, **counts}
    if counts:
        options["counts_per_unit"] = counts
    if args.reference is not None:
        if not {"accel", "mag"} & set(loaded.sensor.split("+")):  # a gyro's, or 2D points
            raise CalibrationError(
                f"--reference is the field an accelerometer or magnetometer reads (g or uT), "
                f"and {step} records neither: leave it out"
            )
        if "+" in loaded.sensor:
            raise CalibrationError(
                f"--reference is one sensor's field, and {recording_name(args.files[0])} holds the "
                f"{loaded.sensor.replace('+', ' and ')}: add --sensor"
            )
        options["reference"] = {loaded.sensor: args.reference}
    if args.location is not None:
        if "mag" not in loaded.sensor.split("+"):
            raise CalibrationError(
                f"--location sizes a magnetometer to the Earth's field there, and {step} "
                f"imported holds no magnetometer (it holds {loaded.sensor.replace('+', ' and ')})"
            )
        options["local_field"] = located(args.location, args.reference, "mag")
    if args.mag_axes is not None:
        if step not in TUMBLE_STEPS:
            raise CalibrationError(f"--mag-axes is of a tumble's fit, and this is {step}")
        options["mag_axes"] = args.mag_axes
    return options, implied


def run_import(args: argparse.Namespace) -> int:
    step = check_step(args.step)
    loaded = _import_input(args, step, TimeSpec(args.time_column, args.time_unit, args.rate))
    options, implied = _import_options(args, step, loaded)
    options["source_files"] = [recording_name(path) for path in args.files]
    session, made = session_for_import(args)
    table = loaded.table
    if session.holds(args.step):
        return restate_units(session, args.step, table, options)
    units = {name: column_unit(name) for name in table.columns}
    try:
        with session.begin_step(args.step, table.columns, loaded.rate_hz, units, options) as w:
            w.append_block(table.data)
    except StorageError as error:  # the files imported hold every row: no part copy is kept
        with contextlib.suppress(StorageError):
            session.drop_partial_step(args.step)
            if made:
                session.remove_if_empty()
        raise StorageError(f"{error}; nothing was imported, import again once it fits") from None
    for warning in loaded.skipped_warnings():
        say(f"warning: {warning}")
    print(f"imported {len(table.data)} rows into {session.id} step {args.step} ({session.path})")
    said = loaded.units_said("import again with --units gyro=1", implied)
    if said is not None:
        print(said)
    return 0


def restate_units(session: Session, step: str, table: RawTable, options: dict[str, Any]) -> int:
    """The same rows imported again with --units, --reference or --mag-axes: record what
    they are in."""
    restated = ("counts_per_unit", "reference", "mag_axes")
    units = {key: options[key] for key in restated if key in options}
    if not units:
        raise SessionError(
            f"{session.id} already holds a {step} step; import into another session "
            "(a recorded step is never rewritten), or add --units to correct its units"
        )
    before = session.restate_units(step, table.columns, table.data, units)

    def said(values: dict[str, float] | str | None) -> str:
        if isinstance(values, str):  # the magnetometer's axes
            return values
        return ", ".join(f"{k}={v:g}" for k, v in values.items()) if values else "the device's"

    print(
        f"{session.id} step {step} holds these rows already: recorded "
        + "; ".join(
            f"{key.replace('_', ' ')} {said(value)} (was {said(before[key])})"
            for key, value in units.items()
        )
        + f". `tumblecal replay {session.id}` fits them so"
    )
    return 0


def restated_lines(session: Session, args: argparse.Namespace) -> list[str]:
    """Record what --mag-axes, --location and --units say the session's rows are, and say
    what changed."""
    lines = []
    if args.mag_axes is not None:
        for step, axes in restate_mag_axes(session, args.mag_axes).items():
            lines.append(
                f"{session.id} step {step}: magnetometer axes {args.mag_axes} (was "
                f"{axes or 'its own'})"
            )
    if args.location is not None:
        field = located(args.location, None, "mag", session.created)
        for step, before in restate_local_field(session, field).items():
            sized = session_options(session, step, StepOptions()).reference.get("mag")
            lines.append(
                f"{session.id} step {step}: the field {local_field_text(field)} (was "
                + ("none" if before is None else place(LocalField.from_dict(before)))
                + ")"
                + ("" if sized is None else f"; its recorded {sized:g} uT still sizes it")
            )
    units = dict(args.units)
    for step, counts in (restate_counts(session, units) if units else {}).items():
        lines.append(
            f"{session.id} step {step}: "
            + ", ".join(
                f"{sensor} at {units[sensor]:g} counts per {UNITS[sensor]} (was {was:g})"
                for sensor, was in counts.items()
            )
        )
    return lines


def run_replay(args: argparse.Namespace) -> int:
    session = open_session(args.session, args)
    if args.method != "default" and not any(step in session.steps for step in TUMBLE_STEPS):
        raise SessionError(
            f"{session.id} holds no tumble: --method {args.method} is a tumble's fit method; "
            "leave it out"
        )
    for line in restated_lines(session, args):
        say(line, sys.stderr if args.json else sys.stdout)  # --json: stdout is the file
    replay = replay_session(session, StepOptions(tumble=TumbleOptions(method=args.method)))
    if args.json:
        print(json.dumps(replay.calibration, indent=2))
    else:
        say(describe_replay(replay))
        print(f"wrote {session.path / 'calibration.json'}")
    if replay.failed:  # the rest is written; a script still hears that a step is missing
        raise CalibrationError(replay.failure_summary())
    return 0


def session_summary(path: Path) -> dict[str, Any]:
    session = Session.open(path)
    status = "complete"
    for step, record in session.steps.items():
        if session.being_recorded(step):
            status = "recording"  # a capture is writing it now
            break
        if record.get("status") != "complete":
            status = "incomplete"
    # a raw file changed or cut since its capture: its step can be fitted no more until
    # restored or recovered, whatever the manifest says
    damage = {step: session.raw_damage(step) for step in session.steps}
    missing = [step for step, said in damage.items() if said == "missing"]
    damaged = [step for step, said in damage.items() if said is not None]
    if damaged and status != "recording":
        status = "damaged"
    revisions = session.revisions()
    newest: dict[str, Any] = {}
    if (session.path / "calibration.json").exists():
        for name, sensor in session.read_calibration().get("sensors", {}).items():
            rms = (sensor.get("metrics", {}).get("validation") or {}).get("norm_rms_pct")
            if rms is not None:
                newest[name] = rms
    return {
        "id": session.id,
        "status": status if session.steps else "empty",
        "steps": len(session.steps),
        "damaged_steps": damaged,
        "missing_steps": missing,
        "revision": revisions[-1] if revisions else None,
        "validation_norm_rms_pct": newest,
    }


def listed(path: Path) -> dict[str, Any]:
    """A session's summary for `sessions --json`, or its folder and why it cannot be read."""
    try:
        return {**session_summary(path), "path": str(path)}
    except SessionError as error:
        return {"id": path.name, "status": "unreadable", "path": str(path), "error": str(error)}


def run_sessions(args: argparse.Namespace) -> int:
    folder = sessions_dir(args)
    found = list(find_sessions(folder))
    if args.json:
        print(json.dumps([listed(path) for path in found], indent=2))
        return 0
    if not found:
        print(f"no sessions in {folder}")
        return 0
    infos = [listed(path) for path in found]
    width = max(len("session"), *(len(info["id"]) for info in infos)) + 2  # 80 columns, mostly
    print(f"{'session':<{width}}{'status':<12}{'steps':>5}{'rev':>6}  validation norm RMS")
    for info in infos:
        if "error" in info:
            print(f"{info['id']:<{width}}{info['status']:<12}  {info['error']}")
            continue
        metrics = ", ".join(f"{k} {v:.2f}%" for k, v in info["validation_norm_rms_pct"].items())
        print(
            f"{info['id']:<{width}}{info['status']:<12}{info['steps']:>5}"
            f"{info['revision'] or '-':>6}  {metrics or '-'}"
        )
    for info in (info for info in infos if info.get("damaged_steps")):
        missing = info["missing_steps"]
        if missing:
            print(
                f"{info['id']}: the raw file of {', '.join(missing)} is missing: restore it from "
                f"a copy, or record {'it' if len(missing) == 1 else 'them'} again in a new session"
            )
        steps = [step for step in info["damaged_steps"] if step not in missing]
        if steps:
            step = steps[0] if len(steps) == 1 else "STEP"
            print(
                f"{info['id']}: the raw file of {', '.join(steps)} changed since its capture; "
                f"`tumblecal check {info['id']}` says how, and `tumblecal recover {info['id']} "
                f"--step {step}` keeps its readable rows where no copy is left"
            )
    return 0


def run_compare(args: argparse.Namespace) -> int:
    session = open_session(args.session, args)
    comparisons = compare_methods(session)
    if args.json:
        print(json.dumps({"session": session.id, "sensors": [asdict(c) for c in comparisons]}))
    else:
        say(methods_text(session.id, comparisons))
    return 0


def run_check(args: argparse.Namespace) -> int:
    session = open_session(args.session, args)
    problems, notes = session.verify()
    calibration_problems, calibration_notes = calibration_findings(session)
    problems, notes = problems + calibration_problems, notes + calibration_notes
    incomplete = [s for s, r in session.steps.items() if r.get("status") != "complete"]
    notes += [
        f"`tumblecal capture {step} --into {session.id} --resume` continues {step}"
        for step in incomplete
        if session.resumable(step)
    ]
    if args.json:
        findings = {
            "id": session.id,
            "path": str(session.path),
            "ok": not problems,
            "problems": problems,
            "notes": notes,
            "steps": len(session.steps),
            "incomplete": incomplete,
            "revisions": session.revisions(),
        }
        print(json.dumps(findings, indent=2))
        return 1 if problems else 0
    if problems:
        raise SessionError(f"{session.id}: {len(problems)} problem(s): " + "; ".join(problems))
    note = f", incomplete: {', '.join(incomplete)}" if incomplete else ""
    steps, revisions = len(session.steps), len(session.revisions())
    say(
        f"{session.id}: {steps} step{'s' * (steps != 1)}, hashes match, "
        f"{revisions} revision{'s' * (revisions != 1)}{note}"
    )
    for line in notes:
        say(f"note: {line}")
    return 0


def run_recover(args: argparse.Namespace) -> int:
    if args.step is not None:
        return run_salvage(args)
    recovery = recover_session(session_folder(args.session, args))
    session = recovery.session
    if args.json:
        rebuilt = {
            "id": session.id,
            "path": str(session.path),
            "kept_as": None if recovery.kept_as is None else str(recovery.kept_as),
            "steps": {step: record["status"] for step, record in session.steps.items()},
            "revisions": session.revisions(),
            "findings": list(recovery.findings),
        }
        print(json.dumps(rebuilt, indent=2))
        return 0
    kept = "" if recovery.kept_as is None else f"; the damaged one is kept as {recovery.kept_as}"
    steps, revisions = len(session.steps), len(session.revisions())
    say(
        f"rebuilt {session.id}'s manifest from its files: {steps} step{'s' * (steps != 1)}, "
        f"{revisions} revision{'s' * (revisions != 1)}{kept}"
    )
    for line in recovery.findings:
        say(f"  {line}")
    shown = path_argument(session.path)
    say(f"next: `tumblecal check {shown}`, then `tumblecal replay {shown}`")
    return 0


def run_salvage(args: argparse.Namespace) -> int:
    check_step(args.step)
    session = open_session(args.session, args)
    salvage = salvage_step(session, args.step)
    if args.json:
        kept = {
            "id": session.id,
            "path": str(session.path),
            "step": salvage.step,
            "rows": salvage.rows,
            "left_out_lines": list(salvage.left_out),
            "kept_as": str(salvage.kept_as),
            "damage": salvage.damage,
        }
        print(json.dumps(kept, indent=2))
        return 0
    lines = ", ".join(map(str, salvage.left_out)) or "none"
    print(
        f"kept {salvage.rows} readable rows of {salvage.step} in {session.id}; lines left out: "
        f"{lines}; the file as it was is kept as {salvage.kept_as}"
    )
    shown = path_argument(session.path)
    say(f"next: `tumblecal check {shown}`, then `tumblecal replay {shown}`")
    return 0
