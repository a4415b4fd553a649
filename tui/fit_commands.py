"""`tumblecal fit STEP FILE...`: every lab step on its CSV input, printed as text or JSON."""

import argparse
import json
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.ellipse2d import fit_ellipse_iterated, fit_ellipse_lab
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.gyro import gyro_bias, gyro_drift, gyro_scale
from tumblecal.algorithms.result import Calibration
from tumblecal.algorithms.simulate import BNO055_COUNTS
from tumblecal.algorithms.six_position import fit_accel_axes, fit_accel_six_sides, fit_minmax
from tumblecal.algorithms.tables import Table, read_table
from tumblecal.algorithms.tumble import METHODS, TumbleOptions, fit_tumble
from tumblecal.tui.report import summary

UNITS = {"accel": "g", "mag": "uT", "gyro": "dps"}


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the result as JSON")


def register(commands: "argparse._SubParsersAction[argparse.ArgumentParser]") -> None:
    fit = commands.add_parser("fit", help="fit one calibration step from recorded files")
    steps = fit.add_subparsers(dest="step", metavar="STEP", required=True)

    tumble = steps.add_parser(
        "tumble", help="ellipsoid calibration of an accelerometer or magnetometer"
    )
    tumble.add_argument("file", type=Path, help="CSV/text log or .npy array (n, 3)")
    tumble.add_argument("--sensor", choices=("accel", "mag"), required=True)
    tumble.add_argument("--columns", help="three columns, by 0-based number or name (e.g. 0,1,2)")
    tumble.add_argument(
        "--reference",
        type=float,
        help="field magnitude in output units (accel 1 g; mag: default from --counts-per-unit)",
    )
    tumble.add_argument(
        "--counts-per-unit",
        type=float,
        help="nominal sensitivity, counts per g or per uT (BNO055: 1000, 16)",
    )
    tumble.add_argument("--method", choices=METHODS, default="default")
    held = tumble.add_mutually_exclusive_group()
    held.add_argument("--validation", type=Path, help="a separate validation recording")
    held.add_argument("--holdout", type=float, default=0.3, help="share held out for validation")
    tumble.add_argument("--split", choices=("time", "random"), default="time")
    tumble.add_argument("--seed", type=int, default=0, help="seed of the split (0)")
    tumble.add_argument("--rate", type=float, default=100.0, help="sample rate when untimed, Hz")
    _common(tumble)
    tumble.set_defaults(run=run_tumble)

    ellipse = steps.add_parser("ellipse2d", help="the lab's 2D ellipse -> circle")
    ellipse.add_argument("file", type=Path)
    ellipse.add_argument("--columns", help="two columns (default: the first two)")
    ellipse.add_argument("--radius", type=float, default=1.0, help="R of the circle (1)")
    ellipse.add_argument("--iterated", action="store_true", help="the course's iterated 2D fit")
    _common(ellipse)
    ellipse.set_defaults(run=run_ellipse)

    six = steps.add_parser(
        "six-position",
        help="accelerometer from still holds: three files of (reading, expected) per axis, or one "
        "file of ax,ay,az holds on all six sides",
    )
    six.add_argument("files", type=Path, nargs="+")
    six.add_argument("--columns", help="ax,ay,az columns of a six-side file")
    six.add_argument("--rate", type=float, default=100.0, help="sample rate when untimed, Hz")
    _common(six)
    six.set_defaults(run=run_six_position)

    minmax = steps.add_parser(
        "minmax", help="magnetometer bias and scale from each axis's extremes"
    )
    minmax.add_argument("files", type=Path, nargs="+", help="e.g. MagX.csv MagY.csv MagZ.csv")
    minmax.add_argument("--columns")
    minmax.add_argument("--reference", type=float, help="field magnitude, uT")
    minmax.add_argument("--counts-per-unit", type=float, default=BNO055_COUNTS["mag"])
    _common(minmax)
    minmax.set_defaults(run=run_minmax)

    for name, helptext, runner in (
        ("gyro-bias", "gyroscope bias from a rest", run_gyro_bias),
        ("gyro-drift", "bias drift over a long rest, with Allan deviation", run_gyro_drift),
        ("gyro-scale", "scale from turns by a known angle", run_gyro_scale),
    ):
        gyro = steps.add_parser(name, help=helptext)
        gyro.add_argument("files", type=Path, nargs="+")
        gyro.add_argument("--columns", help="gx,gy,gz columns")
        gyro.add_argument("--counts-per-dps", type=float, default=BNO055_COUNTS["gyro"])
        gyro.add_argument(
            "--time-column",
            help="time column (default: t_s/t_ms by name, or the "
            "4th of four unnamed columns, in ms, as the course logs)",
        )
        gyro.add_argument("--time-unit", choices=("s", "ms"), default=None)
        gyro.add_argument(
            "--rate", type=float, help="sample rate, Hz, when there is no time column"
        )
        if name == "gyro-drift":
            gyro.add_argument("--bias-from", type=Path, help="a short rest giving the bias")
        if name == "gyro-scale":
            gyro.add_argument("--angle", type=float, default=180.0, help="known angle, deg (180)")
            gyro.add_argument("--bias-from", type=Path, help="a rest giving the bias")
        _common(gyro)
        gyro.set_defaults(run=runner)


def emit(args: argparse.Namespace, calibration: Calibration, tables: list[Table]) -> int:
    warnings = list(calibration.warnings)
    for table in tables:
        if table.skipped:
            line, reason = table.skipped[0]
            warnings.insert(
                0,
                f"skipped {len(table.skipped)} line(s) of {table.source} "
                f"(first: line {line}, {reason})",
            )
    calibration = Calibration(**{**calibration.__dict__, "warnings": tuple(warnings)})
    if args.json:
        print(json.dumps(calibration.to_dict(), indent=2))
    else:
        print(summary(calibration))
    return 0


def default_magnitude(
    sensor: str,
    samples: NDArray[np.float64],
    counts_per_unit: float | None,
    reference: float | None,
) -> float:
    """The reference magnitude: given, 1 g, or the mag's median radius at nominal sensitivity."""
    if reference is not None:
        return reference
    if sensor == "accel":
        return 1.0
    radius = np.median(np.linalg.norm(samples - np.median(samples, axis=0), axis=1))
    return float(radius / (counts_per_unit or BNO055_COUNTS["mag"]))


def run_tumble(args: argparse.Namespace) -> int:
    table = read_table(args.file)
    raw = table.select(args.columns, args.sensor)
    tables = [table]
    validation = validation_t = None
    if args.validation is not None:
        other = read_table(args.validation)
        validation, validation_t = other.select(args.columns, args.sensor), other.times_s()
        tables.append(other)
    magnitude = default_magnitude(args.sensor, raw, args.counts_per_unit, args.reference)
    options = TumbleOptions(
        method=args.method,
        holdout=args.holdout,
        split_mode=args.split,
        seed=args.seed,
        rate_hz=args.rate,
    )
    calibration = fit_tumble(
        raw,
        args.sensor,
        magnitude,
        UNITS[args.sensor],
        options,
        t_s=table.times_s(),
        validation=validation,
        validation_t_s=validation_t,
    )
    return emit(args, calibration, tables)


def run_ellipse(args: argparse.Namespace) -> int:
    table = read_table(args.file)
    indices = [table.column(c) for c in args.columns.split(",")] if args.columns else [0, 1]
    xy = table.data[:, indices]
    fit = fit_ellipse_iterated if args.iterated else fit_ellipse_lab
    return emit(args, fit(xy, args.radius), [table])


def run_six_position(args: argparse.Namespace) -> int:
    tables = [read_table(path) for path in args.files]
    if len(tables) == 3 and all(t.data.shape[1] == 2 for t in tables):
        axes = [(t.data[:, 0], t.data[:, 1]) for t in tables]
        return emit(args, fit_accel_axes(axes), tables)
    if len(tables) == 1:
        table = tables[0]
        times = table.times_s()
        rate = args.rate if times is None else float(1 / np.median(np.diff(times)))
        return emit(
            args, fit_accel_six_sides(table.select(args.columns, "accel"), rate_hz=rate), tables
        )
    raise CalibrationError(
        "six-position takes three files of (reading, expected), one per axis, or one file of "
        "ax,ay,az holds on all six sides"
    )


def run_minmax(args: argparse.Namespace) -> int:
    tables = [read_table(path) for path in args.files]
    raw = np.vstack([t.select(args.columns, "mag") for t in tables])
    magnitude = default_magnitude("mag", raw, args.counts_per_unit, args.reference)
    if args.reference is None:  # half the mean range at nominal sensitivity
        magnitude = float(np.mean(np.ptp(raw, axis=0)) / 2 / args.counts_per_unit)
    return emit(args, fit_minmax(raw, magnitude, "uT"), tables)


def _gyro_table(
    path: Path, args: argparse.Namespace
) -> tuple[Table, NDArray[np.float64], NDArray[np.float64] | None]:
    table = read_table(path)
    width = table.data.shape[1]
    if args.columns:
        rates = table.select(args.columns)
    elif width < 3:
        rates = table.data[:, :1]  # the course's one-axis rests: rate, 0
    else:
        rates = table.select(None, "gyro")
    times: NDArray[np.float64] | None = None
    unit_scale = {"s": 1.0, "ms": 1e-3}
    if args.time_column:
        times = table.data[:, table.column(args.time_column)] * unit_scale[args.time_unit or "s"]
    elif (named := table.times_s()) is not None:
        times = named
    elif width == 4 and table.columns is None:
        times = table.data[:, 3] * unit_scale[args.time_unit or "ms"]
    elif args.rate:
        times = np.arange(len(rates)) / args.rate
    return table, rates, times


def run_gyro_bias(args: argparse.Namespace) -> int:
    loaded = [_gyro_table(path, args) for path in args.files]
    rates = [r for _, r, _ in loaded]
    if all(r.shape[1] == 1 for r in rates) and len(rates) in (2, 3):
        n = min(len(r) for r in rates)
        combined = np.hstack([r[:n] for r in rates])  # one file per axis, in order x, y, z
    else:
        combined = np.vstack(rates)
    return emit(args, gyro_bias(combined, args.counts_per_dps), [t for t, _, _ in loaded])


def _need_times(times: NDArray[np.float64] | None, path: Path) -> NDArray[np.float64]:
    if times is None:
        raise CalibrationError(f"{path}: no time column; give --time-column or --rate")
    return times


def run_gyro_drift(args: argparse.Namespace) -> int:
    if len(args.files) != 1:
        raise CalibrationError("gyro-drift takes one long rest recording")
    table, rates, times = _gyro_table(args.files[0], args)
    bias = None
    tables = [table]
    if args.bias_from:
        rest_table, rest, _ = _gyro_table(args.bias_from, args)
        bias = rest.mean(axis=0)
        tables.append(rest_table)
    result = gyro_drift(rates, _need_times(times, args.files[0]), args.counts_per_dps, bias)
    return emit(args, result, tables)


def run_gyro_scale(args: argparse.Namespace) -> int:
    loaded = [_gyro_table(path, args) for path in args.files]
    turns = [
        (rates, _need_times(times, path))
        for (_, rates, times), path in zip(loaded, args.files, strict=True)
    ]
    bias = None
    tables = [t for t, _, _ in loaded]
    if args.bias_from:
        rest_table, rest, _ = _gyro_table(args.bias_from, args)
        bias = rest.mean(axis=0)
        tables.append(rest_table)
    return emit(args, gyro_scale(turns, args.angle, args.counts_per_dps, bias), tables)
