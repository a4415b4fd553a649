"""Re-fit every step of a session from its raw data, as a new revision, and combine the result.

A replay reads only the session's raw files and manifest, so the same session replays to the
same numbers anywhere; each replay adds a revision and never touches the earlier ones.
"""

import shlex
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from tumblecal.algorithms.errors import (
    CalibrationError,
    DegenerateDataError,
    TooFewSamplesError,
    UnitMismatchError,
)
from tumblecal.algorithms.local_field import reads_mag
from tumblecal.algorithms.metrics import norm_rms_pct
from tumblecal.algorithms.result import Calibration, jsonable
from tumblecal.algorithms.session.directory import Session
from tumblecal.algorithms.session.errors import SessionError
from tumblecal.algorithms.session.files import FORMAT_VERSION, read_json_file
from tumblecal.algorithms.session.names import STEPS, iso_utc, tool_version, utc_now
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.steps import (
    RESIDUAL_COLUMNS,
    SENSOR_COLUMNS,
    TUMBLE_STEPS,
    StepFit,
    StepOptions,
    bias_blamed,
    combine_gyro,
    fit_step,
    gyro_bias_counts,
    gyro_scales_check,
    unit_without_bias,
    without_given_bias,
)
from tumblecal.algorithms.tumble import TumbleOptions

CALIBRATION_FORMAT = "tumblecal-calibration"
FIT_FORMAT = "tumblecal-fit"
# which step's fit a sensor's calibration comes from, best first
CALIBRATION_SOURCES = {"accel": ("tumble", "six-position"), "mag": ("tumble", "minmax")}


@dataclass(frozen=True, eq=False)
class Replay:
    """What a replay produced: the revision, the fits by step, the calibration file, notes, and
    the steps that could not be fitted, each with why."""

    revision: str
    fits: dict[str, StepFit]
    calibration: dict[str, Any]
    notes: tuple[str, ...]
    failed: dict[str, str] = field(default_factory=dict)

    def failure_summary(self) -> str:
        """One line naming the steps not fitted and why, and where the others went."""
        return (
            f"{len(self.failed)} step(s) not fitted ({failure_reasons(self.failed)}); revision "
            f"{self.revision} holds the other {len(self.fits)}"
        )


def failure_reasons(failed: dict[str, str]) -> str:
    """`step: why; step: why` of the steps a replay could not fit."""
    return "; ".join(f"{step}: {why}" for step, why in failed.items())


def session_options(
    session: Session, step: str, base: StepOptions, recorded: Mapping[str, Any] | None = None
) -> StepOptions:
    """`base`, with the device's sensitivities and the step's recorded options over it (or
    `recorded`, as a fit of it kept them); a step from another source than the session's has
    its own device in its options."""
    recorded = session.steps[step].get("options", {}) if recorded is None else recorded
    device = recorded.get("device") or session.device
    changes: dict[str, Any] = {}
    if "counts_per_unit" in device:
        changes["counts_per_unit"] = {**base.counts_per_unit, **device["counts_per_unit"]}
    if "reference" in device:
        changes["reference"] = {**device["reference"], **base.reference}
    known = {f.name for f in fields(StepOptions)}
    changes.update({k: v for k, v in recorded.items() if k in known and k not in changes})
    if "counts_per_unit" in recorded:
        changes["counts_per_unit"] = {
            **changes.get("counts_per_unit", base.counts_per_unit),
            **recorded["counts_per_unit"],
        }
    if "reference" in recorded:
        changes["reference"] = {**changes.get("reference", base.reference), **recorded["reference"]}
    return replace(base, **changes)


def restate_mag_axes(session: Session, name: str) -> dict[str, str | None]:
    """Record the magnetometer axes `name` the session's tumbles are to be calibrated into
    (`StepOptions.mag_axes`); gives each tumble step's axes before."""
    tumbles = [step for step in TUMBLE_STEPS if step in session.steps]
    if not tumbles:
        raise SessionError(f"{session.id} holds no tumble: --mag-axes is of a tumble's fit")
    return {step: session.restate_option(step, "mag_axes", name) for step in tumbles}


def restate_local_field(
    session: Session, field: Mapping[str, Any]
) -> dict[str, Mapping[str, Any] | None]:
    """Record the field where the session's magnetometer steps were recorded
    (`StepOptions.local_field`); gives each such step's field before."""
    steps = [step for step, record in session.steps.items() if reads_mag(record.get("columns", ()))]
    if not steps:
        raise SessionError(
            f"{session.id} holds no magnetometer step: --location sizes a magnetometer to the "
            "field there; leave it out"
        )
    return {step: session.restate_option(step, "local_field", dict(field)) for step in steps}


def restate_counts(session: Session, units: Mapping[str, float]) -> dict[str, dict[str, float]]:
    """Record the counts per unit (`StepOptions.counts_per_unit`) that every step holding one of
    `units`' sensors reads its rows at, as a sketch's m/s^2 logged as counts needs; gives each
    step's counts before (the device's where the step stated none)."""
    held = {
        step: {
            sensor: counts
            for sensor, counts in units.items()
            if set(SENSOR_COLUMNS[sensor]) & set(record.get("columns", ()))
        }
        for step, record in session.steps.items()
    }
    for sensor in units:
        if not any(sensor in counts for counts in held.values()):
            raise SessionError(
                f"--units {sensor}=...: no step of {session.id} holds {sensor} columns; leave it "
                "out"
            )
    before: dict[str, dict[str, float]] = {}
    for step, counts in held.items():
        if counts:
            read_at = session_options(session, step, StepOptions()).counts_per_unit
            before[step] = {sensor: read_at[sensor] for sensor in counts}
            stated = session.steps[step].get("options", {}).get("counts_per_unit") or {}
            session.restate_option(step, "counts_per_unit", {**stated, **counts})
    return before


def suggested_mag_axes(replay: Replay) -> str | None:
    """The magnetometer axes the tumble's dip check names, where it names a turn."""
    tumble = replay.fits.get("tumble")
    return None if tumble is None else tumble.cross_checks.get("axes", {}).get("mag_axes")


def fit_session(
    session: Session, base: StepOptions
) -> tuple[dict[str, StepFit], list[str], dict[str, str]]:
    """Fit every recorded step in the lab's order: the fits, notes, and the steps that failed
    with why. One step that cannot be fitted (six-position holds on three sides so far) keeps
    none of the others from their fits."""
    fits: dict[str, StepFit] = {}
    notes: list[str] = []
    failed: dict[str, str] = {}
    for step in STEPS:
        if step not in session.steps or (step == "tumble-validation" and "tumble" in session.steps):
            continue
        table = session.read_raw(step)
        notes += list(table.notes)
        if session.being_recorded(step):
            notes.append(
                f"{step}: still being recorded; fitted the {len(table.data)} rows it holds so "
                "far (replay again once that capture ends)"
            )
        elif session.steps[step].get("status") != "complete":
            notes.append(
                f"{step}: the capture was interrupted; fitted the {len(table.data)} rows it holds"
            )
        options = session_options(session, step, base)
        if step in ("gyro-drift", "gyro-scale") and "gyro-bias" in fits:
            # the rest's bias, in this step's counts (imported logs may differ in unit)
            rest = session_options(session, "gyro-bias", base).counts_per_unit["gyro"]
            bias = gyro_bias_counts(fits["gyro-bias"])
            if bias is not None:
                ratio = options.counts_per_unit["gyro"] / rest
                options = replace(options, gyro_bias_counts=tuple(ratio * v for v in bias))
        validation = None
        if step == "tumble" and "tumble-validation" in session.steps:
            validation = session.read_raw("tumble-validation")
            notes += list(validation.notes)
        try:
            fits[step] = fit_step(step, table, options, validation)
        except ValueError as error:  # CalibrationError, or numpy's on data it cannot take
            failed[step] = str(error) + what_to_try(session, step, error, table, options)
    return fits, notes, failed


def what_to_try(
    session: Session, step: str, error: ValueError, table: RawTable, options: StepOptions
) -> str:
    """What a failed step's message adds in a session: the import that records a log's unit,
    that the rest's bias, not the turns, is what fails them, or the capture that records more
    into a step too short or one-sided to fit (a side missed, a flat tumble)."""
    if session.being_recorded(step):  # its rows are the start of a capture going on now
        return f" ({step} is still being recorded: replay again once that capture ends)"
    alone = without_given_bias(step, table, options)
    if isinstance(error, UnitMismatchError):
        files = session.steps[step].get("options", {}).get("source_files")
        if files:
            read, skewed = unit_without_bias(error, alone)
            said = (
                f"without gyro-bias's bias the turns read as {read:g} counts/dps; "
                if skewed
                else ""
            )
            units = f"{error.sensor}={read:g}"
            command = ["tumblecal", "import", *files, "--step", step, "--into", session.id]
            return f"; {said}if so, `{shlex.join([*command, '--units', units])}` records it"
    blamed = bias_blamed(options, "gyro-bias's", alone)
    if blamed is not None:
        return f" ({blamed} An import's --units records it)"
    # a gyro-scale fails on its turns as they are (two about one axis): more would not mend it
    short = isinstance(error, DegenerateDataError | TooFewSamplesError) and step != "gyro-scale"
    if short and not isinstance(error, UnitMismatchError) and session.can_add_to(step):
        return (
            f" (`tumblecal capture {step} --into {session.id} --resume`, or space in the app, "
            "records more into it)"
        )
    return ""


def fit_document(session: Session, step: StepFit, method: str, created: str) -> dict[str, Any]:
    """A step's fit as its revision keeps it, with the rows it fitted (and a tumble's, those it
    was validated on) named by file and hash: enough to rebuild the manifest from."""
    record = session.steps[step.step]
    document = {
        "format": FIT_FORMAT,
        "format_version": FORMAT_VERSION,
        "step": step.step,
        "session": session.id,
        "created_utc": created,
        "tool_version": tool_version(),
        "method": method,
        "step_options": record.get("options", {}),
        "raw": raw_record(record),
        "sensors": {name: c.to_dict() for name, c in step.calibrations.items()},
        "cross_checks": step.cross_checks,
    }
    if step.step == "tumble" and "tumble-validation" in session.steps:
        held = session.steps["tumble-validation"]
        document["validated_on"] = {
            "step": "tumble-validation",
            "step_options": held.get("options", {}),
            "raw": raw_record(held),
        }
    return jsonable(document)


def raw_record(record: Mapping[str, Any]) -> dict[str, Any]:
    """A step's raw file as a fit records it: which, its hash, status and row count."""
    return {
        "file": record["raw"],
        "sha256": record.get("sha256"),
        "status": record.get("status"),
        "samples": record.get("samples"),
    }


def whole_gyro(calibration: Calibration | None) -> Calibration | None:
    """A gyro fit of all three axes, or None: the calibration file's A is 3 x 3, and a rest
    recorded about fewer axes (the course's one file per axis) corrects no sensor whole."""
    return calibration if calibration is not None and calibration.A.shape == (3, 3) else None


def partial_gyro_note(fits: dict[str, StepFit], revision: str) -> str | None:
    """What became of a gyro-bias fit of fewer than three axes, for the replay's notes."""
    bias = fits["gyro-bias"].calibrations.get("gyro") if "gyro-bias" in fits else None
    if bias is None or whole_gyro(bias) is not None:
        return None
    kept = "the turns' scale alone" if "gyro-scale" in fits else "no gyro"
    return (
        f"gyro-bias holds {', '.join(bias.details.get('axes', ()))} only, and a calibration "
        f"file's gyro needs gx, gy, gz: it has {kept}; revision {revision} holds the bias fit"
    )


def calibration_sensors(
    calibrations: Mapping[str, Mapping[str, Calibration]], revision: str
) -> dict[str, Any]:
    """The calibration file's sensors: the best fit of each, by step, and where it came from."""
    sensors: dict[str, Any] = {}
    for sensor, sources in CALIBRATION_SOURCES.items():
        for step in sources:
            if sensor in calibrations.get(step, {}):
                sensors[sensor] = {
                    **calibrations[step][sensor].to_dict(),
                    "source": {"step": step, "revision": revision},
                }
                break

    def gyro_of(step: str) -> Calibration | None:
        return calibrations.get(step, {}).get("gyro")

    tumbled = gyro_of("tumble")
    if tumbled is not None and gyro_of("gyro-scale") is None:
        # the turns between the tumble's holds give its scale and misalignment, and the holds
        # its bias then: known-angle turns, where recorded, are the lab's own measure of scale
        sensors["gyro"] = {**tumbled.to_dict(), "source": {"step": "tumble", "revision": revision}}
        return sensors
    gyro = combine_gyro(whole_gyro(gyro_of("gyro-bias")), gyro_of("gyro-scale"))
    if gyro is not None:
        steps = [s for s in ("gyro-bias", "gyro-scale") if s in calibrations]
        sensors["gyro"] = {
            **gyro.to_dict(),
            "source": {"step": "+".join(steps), "revision": revision},
        }
    return sensors


def calibration_device(
    session: Session,
    sensors: Mapping[str, Mapping[str, Any]],
    recorded: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, Any]:
    """The session's device, with the counts per unit each sensor's calibration read its raw
    values at where they are not the device's (an imported log's `--units`, a step's restated
    ones): what an export converts the counts with. `recorded` gives the steps' options as
    their fits kept them; else the steps' own."""
    device = dict(session.device)
    assumed = {**StepOptions().counts_per_unit, **device.get("counts_per_unit", {})}
    counts = dict(device.get("counts_per_unit", {}))
    for name, sensor in sensors.items():
        step = sensor["source"]["step"].split("+")[0]  # a gyro's bias and scale read alike
        options = None if recorded is None else recorded.get(step, {})
        read_at = session_options(session, step, StepOptions(), options).counts_per_unit
        if name in assumed and read_at[name] != assumed[name]:
            counts[name] = read_at[name]
    return {**device, "counts_per_unit": counts} if counts else device


def calibration_cross_checks(
    tumble_checks: Mapping[str, Any], calibrations: Mapping[str, Mapping[str, Calibration]]
) -> dict[str, Any]:
    """The calibration file's cross checks: the tumble's, and where both the tumble and
    gyro-scale gave the gyroscope, how far apart their scales are."""
    checks = dict(tumble_checks)
    tumbled, turned = (calibrations.get(step, {}).get("gyro") for step in ("tumble", "gyro-scale"))
    if tumbled is not None and turned is not None:
        checks["gyro_scales"] = gyro_scales_check(tumbled, turned)
    return checks


def calibration_document(
    session: Session, fits: dict[str, StepFit], revision: str, created: str
) -> dict[str, Any]:
    """The calibration file: the best fit of each sensor, and where it came from."""
    calibrations = {step: fit.calibrations for step, fit in fits.items()}
    sensors = calibration_sensors(calibrations, revision)
    return jsonable(
        {
            "format": CALIBRATION_FORMAT,
            "format_version": FORMAT_VERSION,
            "created_utc": created,
            "tool_version": tool_version(),
            "session": session.id,
            "revision": revision,
            "device": calibration_device(session, sensors),
            "sensors": sensors,
            "cross_checks": calibration_cross_checks(
                fits["tumble"].cross_checks if "tumble" in fits else {}, calibrations
            ),
        }
    )


def calibration_findings(session: Session) -> tuple[list[str], list[str]]:
    """Is calibration.json what its revision's fits give (problems), and is that revision still
    of the raw data as it now is (notes)? An unreadable file is `Session.verify`'s to report."""
    try:
        calibration = session.read_calibration()
    except SessionError:
        return [], []
    return _calibration_findings(session, calibration)


def _calibration_findings(
    session: Session, calibration: Mapping[str, Any]
) -> tuple[list[str], list[str]]:
    revision = str(calibration["revision"])
    rewrite = f"`tumblecal replay {session.id}` writes it again"
    if not (session.path / "fits" / revision).is_dir():
        return [f"calibration.json names revision {revision}, which fits/ lacks: {rewrite}"], []
    try:
        documents, calibrations = _revision_fits(session, revision)
    except SessionError as error:
        return [f"calibration.json comes from a fit that cannot be read ({error})"], []
    expected = calibration_sensors(calibrations, revision)
    problems = []
    for name in sorted(set(calibration["sensors"]) | set(expected)):
        given, fitted = calibration["sensors"].get(name), expected.get(name)
        if given == fitted:
            continue
        if fitted is None:
            problems.append(f"calibration.json has a {name} that revision {revision} lacks")
        elif given is None:
            problems.append(f"calibration.json lacks the {name} that revision {revision} gives")
        else:
            problems.append(
                f"calibration.json's {name} is not revision {revision}'s "
                f"{fitted['source']['step']} fit (they differ at {first_difference(given, fitted)})"
            )
    if problems:
        return [
            f"{'; '.join(problems)}: it was changed after the replay that wrote it; {rewrite}, "
            "or restore it from a copy"
        ], []
    used = {step for sensor in expected.values() for step in sensor["source"]["step"].split("+")}
    changes = [change_since(session, step, documents[step]) for step in sorted(used)]
    if "tumble" in used:
        changes.append(validation_change(session, documents["tumble"]))
    notes = [
        f"calibration.json is of revision {revision}, fitted before {change}: {rewrite}"
        for change in changes
        if change
    ]
    newest = session.revisions()[-1]
    if newest != revision:
        notes.append(f"calibration.json is of revision {revision}; the newest is {newest}")
    return problems, notes


def validation_change(session: Session, tumble: Mapping[str, Any]) -> str | None:
    """What changed in the tumble's validation recording since its fit `tumble`, or None: one
    recorded since (the fit was validated on a held-out part), resumed or restated."""
    if "tumble-validation" not in session.steps:
        return None
    held = tumble.get("validated_on")
    if held is not None:
        return change_since(session, "tumble-validation", held)
    separate = any(
        fit.get("split", {}).get("mode") == "separate" for fit in tumble.get("sensors", {}).values()
    )  # a fit from before fits named their validation recording: it was validated on it
    return None if separate else "tumble-validation was recorded (it validated on a held-out part)"


def change_since(session: Session, step: str, document: Mapping[str, Any]) -> str | None:
    """What changed in a step since its fit `document` was made, or None."""
    record = session.steps.get(step, {})
    if document.get("raw", {}).get("sha256") != record.get("sha256"):
        return f"raw/{step}.csv changed (resumed, recorded again or salvaged)"
    if "step_options" in document and document["step_options"] != record.get("options", {}):
        return f"{step}'s options changed (its units restated)"
    return None


def _revision_fits(
    session: Session, revision: str
) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Calibration]]]:
    """A revision's fit documents by step, and their calibrations by step and sensor."""
    folder = session.path / "fits" / revision
    documents = {
        path.stem: read_json_file(path, "fit")
        for path in sorted(folder.glob("*.json"))
        if path.stem in STEPS
    }
    try:
        calibrations = {
            step: {name: Calibration.from_dict(c) for name, c in document["sensors"].items()}
            for step, document in documents.items()
        }
    except (KeyError, TypeError, ValueError) as error:
        raise SessionError(
            f"revision {revision}'s fits are not ones tumblecal wrote ({error!r})"
        ) from error
    return documents, calibrations


def newest_fits(session: Session) -> dict[str, dict[str, Calibration]]:
    """The calibrations of the session's newest revision, by step and sensor; none before its
    first replay."""
    revisions = session.revisions()
    return _revision_fits(session, revisions[-1])[1] if revisions else {}


def revision_calibration(session: Session, revision: str) -> dict[str, Any]:
    """The calibration file an earlier replay wrote, rebuilt from its revision's fits (which
    never change): for exporting or comparing a revision that calibration.json no longer is.
    Refused, saying why, if the revision's files changed since."""
    revisions = session.revisions()
    if revision.isdigit():  # 1 names 0001
        revision = f"{int(revision):04d}"
    if revision not in revisions:
        raise SessionError(
            f"{session.id} has no revision {revision or 'named'}: it has "
            f"{', '.join(revisions) or 'none yet (`tumblecal replay` writes the first)'}"
        )
    problems = session.revision_problems(revision)
    if problems:
        raise SessionError(problems[0])
    documents, calibrations = _revision_fits(session, revision)
    if not documents:
        raise SessionError(f"{session.id}: revision {revision} holds no fit")
    first = next(iter(documents.values()))
    sensors = calibration_sensors(calibrations, revision)
    kept = {step: document.get("step_options", {}) for step, document in documents.items()}
    return jsonable(
        {
            "format": CALIBRATION_FORMAT,
            "format_version": FORMAT_VERSION,
            "created_utc": first["created_utc"],
            "tool_version": first["tool_version"],
            "session": session.id,
            "revision": revision,
            "device": calibration_device(session, sensors, kept),
            "sensors": sensors,
            "cross_checks": calibration_cross_checks(
                documents["tumble"]["cross_checks"] if "tumble" in documents else {}, calibrations
            ),
        }
    )


def checked_calibration(session: Session) -> dict[str, Any]:
    """calibration.json for a tool or the chip to use: refused, saying why, if it is not what
    its revision's fits give."""
    calibration = session.read_calibration()
    problems, _ = _calibration_findings(session, calibration)
    if problems:
        raise SessionError(f"{session.id}: {problems[0]}")
    return calibration


def first_difference(one: Any, two: Any, at: str = "") -> str:
    """Where two JSON values first differ, as a path such as `b` or `metrics/train/rms_pct`."""
    if isinstance(one, dict) and isinstance(two, dict):
        for key in sorted(set(one) | set(two)):
            if one.get(key) != two.get(key):
                return first_difference(one.get(key), two.get(key), f"{at}/{key}" if at else key)
    if isinstance(one, list) and isinstance(two, list) and len(one) == len(two):
        for index, (a, b) in enumerate(zip(one, two, strict=True)):
            if a != b:
                return first_difference(a, b, f"{at}[{index}]")
    return at


COMPARED_METHODS = ("default", "ils", "li-griffiths", "minmax")


@dataclass(frozen=True)
class MethodComparison:
    """One sensor's tumble fitted by each method, each validated on the same samples: the
    default's validation samples (for an accelerometer, the still ones)."""

    sensor: str
    samples: int  # the common validation samples
    still: bool  # they are the still ones (the default fitted an accelerometer's holds, and
    # validated on the still samples: not where too few of them were)
    train_pct: dict[str, float]  # each method's norm RMS % on the default's training samples
    validation_pct: dict[str, float]  # and on its validation samples
    failed: dict[str, str]  # the methods that could not fit it, with why


def compare_methods(session: Session) -> list[MethodComparison]:
    """The session's tumble fitted by every method, nothing written: what the default's fit
    gains over the course's ILS, Li-Griffiths and min/max on this data, as the bench shows it
    on the public recordings."""
    if "tumble" not in session.steps:
        raise SessionError(f"{session.id} has no tumble step to compare the methods on")
    table = session.read_raw("tumble")
    validation = (
        session.read_raw("tumble-validation") if "tumble-validation" in session.steps else None
    )
    fits: dict[str, StepFit] = {}
    failed: dict[str, str] = {}
    for method in COMPARED_METHODS:
        # the ellipsoid fits alone: the gyroscope's from the tumble has no methods to compare
        fitted = StepOptions(TumbleOptions(method=method), sensors=("accel", "mag"))
        options = session_options(session, "tumble", fitted)
        try:
            fits[method] = fit_step("tumble", table, options, validation)
        except ValueError as error:
            failed[method] = str(error)
    if "default" not in fits:
        raise CalibrationError(f"the default fit of the tumble failed: {failed['default']}")
    held_in = validation if validation is not None else table
    comparisons = []
    for sensor, default in fits["default"].calibrations.items():
        held = held_in.get(*SENSOR_COLUMNS[sensor])[default.rows["validation"]]
        trained = table.get(*SENSOR_COLUMNS[sensor])[default.rows["train"]]
        ours = {method: fit.calibrations[sensor] for method, fit in fits.items()}
        comparisons.append(
            MethodComparison(
                sensor,
                len(held),
                bool(default.split.get("stillness", {}).get("validation_still")),
                {m: norm_rms_pct(c, trained) for m, c in ours.items()},
                {m: norm_rms_pct(c, held) for m, c in ours.items()},
                failed,
            )
        )
    return comparisons


def replay_session(session: Session, options: StepOptions | None = None) -> Replay:
    """Fit every step, write the fits as a new revision, and rewrite calibration.json."""
    base = options or StepOptions()
    fits, notes, failed = fit_session(session, base)
    if not fits and failed:
        raise CalibrationError(failure_reasons(failed))
    if not fits:
        raise CalibrationError(
            f"{session.path}: no recorded steps to fit; capture or import one first"
        )
    created = iso_utc(utc_now())
    documents = {
        step: fit_document(session, fit, base.tumble.method, created) for step, fit in fits.items()
    }
    residuals = {
        f"{step}-{name}": (RESIDUAL_COLUMNS, rows)
        for step, fit in fits.items()
        for name, rows in fit.residuals.items()
        if rows
    }
    revision = session.write_revision(documents, residuals)
    calibration = calibration_document(session, fits, revision, created)
    session.write_calibration(calibration)
    partial = partial_gyro_note(fits, revision)
    return Replay(revision, fits, calibration, (*notes, *filter(None, [partial])), failed)
