"""`tumblecal fit STEP FILE...`: every lab step on its CSV input, printed as text or JSON."""

import argparse
import json
import shutil
import sys
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from rich.text import Text

from tumblecal.algorithms.errors import CalibrationError, UnitMismatchError
from tumblecal.algorithms.gyro_tumble import against_truth
from tumblecal.algorithms.result import Calibration
from tumblecal.algorithms.session.files import read_json_file
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.simulate import BNO055_COUNTS, SensorTruth
from tumblecal.algorithms.steps import (
    StepOptions,
    bias_blamed,
    bias_lacking,
    calibrated_angles,
    fit_step,
    gyro_bias_counts,
    unit_without_bias,
    without_given_bias,
)
from tumblecal.algorithms.tables import SENSOR_COLUMNS
from tumblecal.algorithms.tumble import METHODS, TumbleOptions
from tumblecal.tui.arguments import (
    LOCATION_HELP,
    MAG_AXES_HELP,
    holdout_share,
    located,
    location,
    nonzero_float,
    positive_float,
    random_seed,
    signed_axes,
)
from tumblecal.tui.output import say
from tumblecal.tui.plots import PLOT_ROWS, angle_plot, circle_plot, rest_allan_plot
from tumblecal.tui.report import summary
from tumblecal.tui.step_inputs import StepInput, TimeSpec, load_step, load_tumble, recording_name

CIRCLE_ROWS = 16  # the 2D ellipse's plot: 16 lines by 33 columns


def _output_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def _time_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--time-column",
        help="time column (default: t_s/t_ms by name, or the "
        "4th of four unnamed columns, in ms, as the course logs)",
    )
    parser.add_argument("--time-unit", choices=("s", "ms"), default=None, help="of the time column")
    parser.add_argument(
        "--rate", type=positive_float, help="sample rate, Hz, where there is no time"
    )


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    fit = commands.add_parser(
        "fit",
        help="fit one calibration step from recorded files",
        description="Fit one calibration step from recorded files; a FILE of - is read from "
        "standard input.",
    )
    steps = fit.add_subparsers(dest="step", metavar="STEP", required=True)

    tumble = steps.add_parser(
        "tumble",
        help="ellipsoid calibration of the accel or mag; or the gyro from the turns between "
        "the tumble's holds",
    )
    tumble.add_argument(
        "files",
        type=Path,
        nargs=1,
        metavar="FILE",
        help="CSV/text log or .npy array (n, 3); - for stdin",
    )
    tumble.add_argument(
        "--sensor",
        choices=("accel", "mag", "gyro"),
        required=True,
        help="which sensor; gyro reads t_s, ax..az and gx..gz by name, and its scale and "
        "misalignment come from the turns between the tumble's holds",
    )
    tumble.add_argument("--columns", help="three columns, by 0-based number or name (e.g. 0,1,2)")
    tumble.add_argument(
        "--reference",
        type=positive_float,
        help="field magnitude in output units (accel 1 g; mag: default from --counts-per-unit)",
    )
    tumble.add_argument("--location", type=location, metavar="LAT,LON[,ALT_M]", help=LOCATION_HELP)
    tumble.add_argument(
        "--counts-per-unit",
        type=positive_float,
        help="nominal sensitivity, counts per g or per uT (BNO055: 1000, 16)",
    )
    tumble.add_argument(
        "--method", choices=METHODS, default="default", help="(default: robust, gated, refined)"
    )
    held = tumble.add_mutually_exclusive_group()
    held.add_argument("--validation", type=Path, help="a separate validation recording")
    held.add_argument(
        "--holdout", type=holdout_share, default=0.3, help="share held out for validation"
    )
    tumble.add_argument(
        "--split", choices=("time", "random"), default="time", help="whole time blocks or samples"
    )
    tumble.add_argument("--seed", type=random_seed, default=0, help="seed of the split (0)")
    tumble.add_argument("--rate", type=positive_float, help="sample rate when untimed, Hz (100)")
    tumble.add_argument("--mag-axes", type=signed_axes, metavar="AXES", help=MAG_AXES_HELP)
    tumble.add_argument(
        "--truth",
        type=Path,
        help="a simulated recording's F.truth.json (with --sensor gyro, a simulated session's "
        "truth.json): say how close the fit lands to it",
    )
    _output_flag(tumble)
    tumble.set_defaults(run=run_fit)

    ellipse = steps.add_parser("ellipse2d", help="the lab's 2D ellipse -> circle")
    ellipse.add_argument("files", type=Path, nargs=1, metavar="FILE", help="x, y points")
    ellipse.add_argument("--columns", help="two columns (default: x, y, else the first two)")
    ellipse.add_argument("--radius", type=positive_float, default=1.0, help="R of the circle (1)")
    ellipse.add_argument("--iterated", action="store_true", help="the course's iterated 2D fit")
    ellipse.add_argument(
        "--plot", action="store_true", help="also draw the points and their correction"
    )
    _output_flag(ellipse)
    ellipse.set_defaults(run=run_fit)

    six = steps.add_parser(
        "six-position",
        help="accelerometer from still holds: three files of (reading, expected) per axis, or one "
        "file of ax,ay,az holds on all six sides",
    )
    six.add_argument(
        "files",
        type=Path,
        nargs="+",
        help="AccelX.csv ... (reading, expected) or one six-side file",
    )
    six.add_argument("--columns", help="ax,ay,az columns of a six-side file")
    _time_flags(six)
    _output_flag(six)
    six.set_defaults(run=run_fit)

    minmax = steps.add_parser("minmax", help="magnetometer bias and scale from axis extremes")
    minmax.add_argument("files", type=Path, nargs="+", help="e.g. MagX.csv MagY.csv MagZ.csv")
    minmax.add_argument("--columns", help="mx,my,mz columns")
    minmax.add_argument("--reference", type=positive_float, help="field magnitude, uT")
    minmax.add_argument("--location", type=location, metavar="LAT,LON[,ALT_M]", help=LOCATION_HELP)
    minmax.add_argument(
        "--counts-per-unit",
        type=positive_float,
        help="counts per uT (BNO055: 16)",
    )
    _output_flag(minmax)
    minmax.set_defaults(run=run_fit)

    for name, helptext in (
        ("gyro-bias", "gyroscope bias from a rest (one file per axis, or one of gx,gy,gz)"),
        ("gyro-drift", "bias drift over a long rest, with Allan deviation"),
        (
            "gyro-scale",
            "scale from turns by a known angle: a file per turn, or turns with a rest between",
        ),
    ):
        gyro = steps.add_parser(name, help=helptext)
        gyro.add_argument("files", type=Path, nargs="+", help="gx, gy, gz logs (course: + t_ms)")
        gyro.add_argument("--columns", help="gx,gy,gz columns")
        gyro.add_argument(
            "--counts-per-dps",
            type=positive_float,
            help="(BNO055: 16)",
        )
        _time_flags(gyro)
        if name != "gyro-bias":
            gyro.add_argument(
                "--bias-from",
                type=Path,
                action="append",
                help="a rest giving the bias (once per file: one-axis rests, GyroX.csv ...)",
            )
        if name == "gyro-scale":
            gyro.add_argument(
                "--angle", type=nonzero_float, default=180.0, help="known angle, deg (180)"
            )
        _output_flag(gyro)
        if name != "gyro-bias":
            gyro.add_argument(
                "--plot",
                action="store_true",
                help="also draw the angle the calibrated rates integrate to, against time "
                "(on stderr with --json)",
            )
        gyro.set_defaults(run=run_fit)


def step_options(
    args: argparse.Namespace, sensor: str, implied: Mapping[str, float] | None = None
) -> StepOptions:
    """The fit's options from the flags this step has; the counts per unit are the BNO055's,
    else those the file's format `implied`, else the flags'."""
    flags: dict[str, Any] = vars(args)
    counts = {**BNO055_COUNTS, **(implied or {})}
    if flags.get("counts_per_unit") is not None:
        counts[sensor] = flags["counts_per_unit"]
    if flags.get("counts_per_dps") is not None:
        counts["gyro"] = flags["counts_per_dps"]
    changes: dict[str, Any] = {"counts_per_unit": counts, "sensors": (sensor,)}
    if flags.get("reference") is not None:
        changes["reference"] = {sensor: flags["reference"]}
    if flags.get("location") is not None:
        changes["local_field"] = located(flags["location"], flags.get("reference"), sensor)
    for flag, option in (
        ("radius", "radius"),
        ("iterated", "iterated"),
        ("angle", "known_angle_deg"),
        ("mag_axes", "mag_axes"),
    ):
        if flags.get(flag) is not None:
            changes[option] = flags[flag]
    tumble = {
        option: flags[flag]
        for flag, option in (
            ("method", "method"),
            ("holdout", "holdout"),
            ("split", "split_mode"),
            ("seed", "seed"),
            ("rate", "rate_hz"),
        )
        if flags.get(flag) is not None
    }
    return StepOptions(tumble=TumbleOptions(**tumble), **changes)


def load_truth(path: Path, sensor: str) -> tuple[SensorTruth, float]:
    """A sensor's truth and the noise fraction from a file `tumblecal simulate tumble` wrote."""
    data = read_json_file(path, "truth file")
    sensors = data.get("sensors")
    noise = data.get("noise_fraction")
    if not isinstance(sensors, dict) or not isinstance(noise, int | float) or noise < 0:
        raise CalibrationError(
            f"{path}: not a simulator's truth file (it needs 'sensors' and 'noise_fraction'); "
            "give the F.truth.json that `tumblecal simulate tumble` wrote beside F.csv"
        )
    if not isinstance(sensors.get(sensor), dict):
        raise CalibrationError(f"{path}: holds no truth for the {sensor}")
    try:
        return SensorTruth.from_dict(sensors[sensor]), float(noise)
    except CalibrationError as error:
        raise CalibrationError(f"{path}: {error}") from None


def load_gyro_truth(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The true A of a simulated gyroscope and of its accelerometer, whose corrected axes the
    gyroscope's tumble fit corrects into, from a session's truth.json (`simulate session`)."""
    sensors = read_json_file(path, "truth file").get("sensors")
    try:
        return np.array(sensors["gyro"]["A"], dtype=float), np.array(
            sensors["accel"]["A"], dtype=float
        )
    except (KeyError, TypeError, ValueError):
        raise CalibrationError(
            f"{path}: holds no truth of a gyroscope and its accelerometer; give the truth.json "
            "of a session `tumblecal simulate session` wrote"
        ) from None


def run_fit(args: argparse.Namespace) -> int:
    # the gyroscope from a tumble's turns: its own columns, truth file and validation
    gyro_tumble = args.step == "tumble" and args.sensor == "gyro"
    truth = gyro_truth = None
    if getattr(args, "truth", None) is not None and gyro_tumble:
        gyro_truth = load_gyro_truth(args.truth)
    elif getattr(args, "truth", None) is not None:
        truth = load_truth(args.truth, args.sensor)
        if args.reference is None and args.counts_per_unit is None and args.location is None:
            args.reference = truth[0].reference_magnitude  # the field the simulation used
    time = TimeSpec(
        getattr(args, "time_column", None),
        getattr(args, "time_unit", None),
        getattr(args, "rate", None),
    )
    if gyro_tumble:
        loaded = _gyro_tumble_input(args, args.files, time)
    else:
        loaded = load_step(args.step, args.files, getattr(args, "sensor", None), args.columns, time)
    if getattr(args, "mag_axes", None) is not None and loaded.sensor != "mag":
        raise CalibrationError(
            f"--mag-axes turns the magnetometer's calibration, and this fit is of the "
            f"{loaded.sensor}: leave it out, or fit with --sensor mag"
        )
    options = step_options(args, loaded.sensor, loaded.counts_per_unit)
    warnings = loaded.skipped_warnings()
    flag = "counts_per_dps" if loaded.sensor == "gyro" else "counts_per_unit"
    said = loaded.units_said("fit again with --counts-per-dps 1")
    if said is not None and getattr(args, flag, None) is None:
        warnings.append(said)
    validation = _validation_input(args, loaded, time, gyro_tumble, warnings)
    if getattr(args, "bias_from", None) is not None:
        options = replace(
            options, gyro_bias_counts=_bias_from(args, loaded, options, time, warnings)
        )
    try:
        fit = fit_step(args.step, loaded.table, options, validation)
    except CalibrationError as error:
        raise CalibrationError(failed_fit(args.step, loaded.table, options, error)) from None
    calibration = fit.calibrations[loaded.sensor]
    calibration = replace(calibration, warnings=(*warnings, *calibration.warnings))
    close = None
    if truth is not None:
        sensor_truth, noise = truth
        train = loaded.table.get(*SENSOR_COLUMNS[loaded.sensor])[calibration.rows["train"]]
        close = sensor_truth.held_against(calibration.A, calibration.b, train, noise)
    elif gyro_truth is not None:
        accel_A = np.array(calibration.details["accel"]["A"])
        close = against_truth(calibration.A, accel_A, *gyro_truth, options.counts_per_unit["gyro"])
    if close is not None:
        calibration = replace(calibration, details={**calibration.details, "truth": close})
    show_fit(args, loaded.table, calibration, options)
    return 0


def show_fit(
    args: argparse.Namespace, table: RawTable, calibration: Calibration, options: StepOptions
) -> None:
    """The fit as JSON or a summary, and with `--plot` the recording's plot after it."""
    if args.json:
        print(json.dumps(calibration.to_dict(), indent=2))
    else:
        say(summary(calibration))
    if not getattr(args, "plot", False):
        return
    file = sys.stderr if args.json else None  # the JSON on stdout stays whole
    if args.step == "ellipse2d":
        points = table.get("x", "y")
        plot = circle_plot(points, calibration.apply(points), args.radius, CIRCLE_ROWS)
        print_plot(plot, file)
    else:
        print_angle_plots(args.step, table, calibration, options, file)


def _validation_input(
    args: argparse.Namespace,
    loaded: StepInput,
    time: TimeSpec,
    gyro_tumble: bool,
    warnings: list[str],
) -> RawTable | None:
    """The `--validation` recording's table, where one is given; its skipped lines are said in
    `warnings`."""
    if getattr(args, "validation", None) is None:
        return None
    if args.split != "time":
        raise CalibrationError(
            f"--split {args.split} is how --holdout splits one recording, and --validation "
            "gives the validation samples: leave --split out"
        )
    if gyro_tumble:
        other = _gyro_tumble_input(args, [args.validation], time)
    else:
        other = load_step(args.step, [args.validation], loaded.sensor, args.columns, time)
    warnings += other.skipped_warnings()
    return other.table


def _bias_from(
    args: argparse.Namespace,
    loaded: StepInput,
    options: StepOptions,
    time: TimeSpec,
    warnings: list[str],
) -> tuple[float, ...]:
    """The gyroscope's bias in counts from the `--bias-from` rest, for every axis the fitted
    recording has."""
    # a bias needs no times: the --rate of untimed turns is not the rest's
    rest = load_step("gyro-bias", args.bias_from, None, args.columns, replace(time, rate_hz=None))
    warnings += rest.skipped_warnings()
    bias = gyro_bias_counts(fit_step("gyro-bias", rest.table, options))
    assert bias is not None  # a fit gives one
    lacking = bias_lacking(bias, [a for a in SENSOR_COLUMNS["gyro"] if loaded.table.has(a)])
    if lacking:  # asked for, never passed over
        raise CalibrationError(
            f"--bias-from gives no {', '.join(lacking)} rates, which the {args.step} has: "
            "give a rest of them too (--bias-from once per file)"
        )
    return bias


# what the gyroscope's fit from a tumble does not take: it reads its columns by name, has one
# method, and sizes nothing to a field
GYRO_TUMBLE_REFUSED = {
    "columns": "reads t_s, ax, ay, az, gx, gy, gz by name",
    "reference": "is sized to no field",
    "location": "is sized to no field",
}


def _gyro_tumble_input(args: argparse.Namespace, files: list[Path], time: TimeSpec) -> StepInput:
    """A tumble of the accelerometer and gyroscope, for the gyroscope's fit from its turns."""
    for flag, why in GYRO_TUMBLE_REFUSED.items():
        if getattr(args, flag, None) is not None:
            raise CalibrationError(
                f"--{flag} is not for --sensor gyro, whose fit {why}: leave it out"
            )
    if args.method != "default":
        raise CalibrationError(
            f"--method {args.method} is an ellipsoid fit of the accel or mag; the gyroscope's fit "
            "from the tumble has one method: leave --method out"
        )
    loaded = load_tumble("tumble", files, time, fields=False)
    has = loaded.sensor.split("+")
    if not {"accel", "gyro"} <= set(has) or not loaded.table.has("t_s"):
        named = ("t_s", *SENSOR_COLUMNS["accel"], *SENSOR_COLUMNS["gyro"])
        raise CalibrationError(
            f"the gyroscope's fit from a tumble reads the columns {', '.join(named)} by name, "
            f"and {recording_name(files[0])} has {', '.join(loaded.table.columns)}: log them "
            "with that header"
            + ("" if loaded.table.has("t_s") else " (or give the rate with --rate)")
        )
    return replace(loaded, sensor="gyro")


def failed_fit(step: str, table: RawTable, options: StepOptions, error: CalibrationError) -> str:
    """A failed fit's message, with what to try: the turns' own rests where --bias-from's bias
    fails them (a rest logged in another unit), and the unit the turns read in alone."""
    alone = without_given_bias(step, table, options)  # fitted once, read twice
    blamed = bias_blamed(options, "--bias-from's", alone)
    if blamed is not None:
        return (
            f"{error} ({blamed} If not, leave --bias-from out, or give a rest logged as they are)"
        )
    if not isinstance(error, UnitMismatchError):
        return str(error)
    read, skewed = unit_without_bias(error, alone)
    if skewed:  # a rest in another unit skews the unit the turns read in with its bias
        return (
            f"{error}; without --bias-from's bias the turns read as {read:g} counts/dps: give "
            f"--counts-per-dps {read:g} and leave --bias-from out, or give a rest logged as "
            "they are"
        )
    return f"{error}; if so, give --counts-per-dps {read:g}"


def print_angle_plots(
    step: str,
    table: RawTable,
    calibration: Calibration,
    options: StepOptions,
    file: TextIO | None = None,
) -> None:
    """The lab's plot of a rest (its drift) or of each turn (its known angle once scaled), at
    the terminal's width: axes by letter, so it reads in any log or pipe."""
    width = shutil.get_terminal_size().columns
    axes = "".join(axis[-1] for axis in calibration.details.get("axes", ["x", "y", "z"]))
    paths = calibrated_angles(step, table, calibration, options)
    for number, (t_s, angle) in enumerate(paths, start=1):
        title = (
            "the drift: angle of the calibrated rates (deg) against time"
            if step == "gyro-drift"
            else f"turn {number} of {len(paths)}: angle of the calibrated rates (deg)"
        )
        print_plot(angle_plot(title, t_s, angle, width, PLOT_ROWS, axes), file)
    allan = rest_allan_plot(calibration, width)
    if allan is not None:
        print_plot(allan, file)


def print_plot(plot: Text, file: TextIO | None) -> None:
    """A plot after a blank line, in plain characters: a log or a pipe reads it as a terminal."""
    print("", *(line.rstrip() for line in plot.plain.splitlines()), sep="\n", file=file)
