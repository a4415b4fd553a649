"""Each lab step as one fit over a raw table in the session layout.

The layouts (columns of `raw/<step>.csv`):

    ellipse2d           x, y
    six-position        t_s, ax, ay, az, side    side 1..6 = +x -x +y -y +z -z, 0 moving
                        or axis, reading, expected (the course's one-axis holds, axis 0..2)
    minmax              mx, my, mz
    gyro-bias           gx[, gy, gz]
    gyro-drift          t_s, gx, gy, gz
    gyro-scale          t_s, gx, gy, gz, turn    turn 1, 2, 3: one known-angle turn each
    tumble              t_s, ax, ay, az and/or mx, my, mz   [gx, gy, gz: the gyroscope's
                        scale and misalignment from the turns between its holds]

`fit_step` is what `tumblecal fit` and `tumblecal replay` both run, so a session replays exactly
as its steps were fitted from files.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.axes import in_axes
from tumblecal.algorithms.ellipse2d import fit_ellipse_iterated, fit_ellipse_lab
from tumblecal.algorithms.ellipsoid import map_size
from tumblecal.algorithms.errors import CalibrationError, UnitMismatchError
from tumblecal.algorithms.gyro import (
    TURN_REST_S,
    bias_temperature_slope,
    gyro_bias,
    gyro_drift,
    gyro_scale,
    integrated_angle_deg,
    turn_spans,
)
from tumblecal.algorithms.gyro_tumble import TumbleRates, fit_gyro_tumble
from tumblecal.algorithms.local_field import LocalField, dip_check, strength_warning
from tumblecal.algorithms.metrics import axes_check, dip_angles_deg, dip_summary
from tumblecal.algorithms.result import Algorithm, Calibration
from tumblecal.algorithms.session.names import SIDE_CODES
from tumblecal.algorithms.session.raw import RawTable
from tumblecal.algorithms.simulate import BNO055_COUNTS
from tumblecal.algorithms.six_position import fit_accel_axes, fit_accel_six_sides, fit_minmax
from tumblecal.algorithms.stillness import rate_from_times
from tumblecal.algorithms.tables import PLANE_COLUMNS, SENSOR_COLUMNS
from tumblecal.algorithms.tumble import FittedField, TumbleOptions, fit_tumble
from tumblecal.algorithms.tumble_rows import find_holds

UNITS = {"accel": "g", "mag": "uT", "gyro": "dps"}
TUMBLE_STEPS = ("tumble", "tumble-validation")  # the ellipsoid fit's recordings
# the sensor each step's fit reads; a tumble's reads the accelerometer, the magnetometer or both
STEP_SENSOR = {
    "ellipse2d": "xy",
    "six-position": "accel",
    "minmax": "mag",
    "gyro-bias": "gyro",
    "gyro-drift": "gyro",
    "gyro-scale": "gyro",
}
SENSOR_WORDS = {"accel": "accelerometer", "mag": "magnetometer", "gyro": "gyroscope"}
# the steps that turn the sensor through every direction, and whose coverage they need
COVERAGE_SENSORS = {
    "tumble": ("accel", "mag"),
    "tumble-validation": ("accel", "mag"),
    "minmax": ("mag",),
}
# the Earth's field at its surface, uT (the World Magnetic Model's least and greatest)
EARTH_FIELD_UT = (22.0, 67.0)
# a field that reads this far off (either way) is not that sensor in those units: a tumble
# leaves a few % at worst, a wrong unit a factor (mg for counts, 1/16 uT for 1/0.15). Said of
# gravity at a step's nominal counts per g, and of a calibration applied to a log
MISMATCH_RATIO = 1.25
RESIDUAL_COLUMNS = ("sensor", "unit", "row", "x", "y", "z", "norm", "residual")
# the BNO055 reads its temperature in whole degC. A MEMS gyroscope's bias moves by hundredths of
# a dps per degC, so a swing past this during a gyroscope's step moves it by several times the
# standard error of a 10 s rest's mean (about 0.003 dps)
TEMPERATURE_SWING_C = 2.0


def unrecordable(step: str, columns: Sequence[str]) -> str | None:
    """What rows of `columns` lack for `step`'s fit: a sensor's three axes (a gyroscope's rest
    or turn, one of them), else None."""
    sensors = [STEP_SENSOR[step]] if step in STEP_SENSOR else ["accel", "mag"]
    if sensors == ["xy"]:
        return None if set(PLANE_COLUMNS) <= set(columns) else "the points' x and y"
    for sensor in sensors:
        needed = set(SENSOR_COLUMNS[sensor])
        if needed <= set(columns) or (sensor == "gyro" and needed & set(columns)):
            return None
    return " or ".join(
        f"the {SENSOR_WORDS[sensor]}'s {', '.join(SENSOR_COLUMNS[sensor])}" for sensor in sensors
    )


@dataclass(frozen=True)
class StepOptions:
    """Everything a step's fit may need; recorded with the fits that use it."""

    tumble: TumbleOptions = field(default_factory=TumbleOptions)  # its rate_hz serves every step
    counts_per_unit: Mapping[str, float] = field(default_factory=lambda: dict(BNO055_COUNTS))
    reference: Mapping[str, float] = field(default_factory=dict)  # field magnitude per sensor
    # which the tumble fits, where present; the gyroscope where the accelerometer is too
    sensors: tuple[str, ...] = ("accel", "mag", "gyro")
    radius: float = 1.0
    iterated: bool = False
    known_angle_deg: float = 180.0
    rest_s: float = TURN_REST_S
    gyro_bias_counts: tuple[float, ...] | None = None
    # the magnetometer's axes that are the accelerometer's x, y, z ("x, -y, -z", `axes`): its
    # tumble calibration then corrects into the accelerometer's axes
    mag_axes: str | None = None
    # the World Magnetic Model's field where the steps were recorded (`LocalField.to_dict`):
    # the magnetometer is sized to its strength, and a tumble's dip is held against it
    local_field: Mapping[str, Any] | None = None

    @property
    def field_model(self) -> LocalField | None:
        return None if self.local_field is None else LocalField.from_dict(dict(self.local_field))

    @property
    def sizing_model(self) -> LocalField | None:
        """The model's field, where it sizes the magnetometer: no field is given."""
        return None if "mag" in self.reference else self.field_model

    @property
    def mag_reference(self) -> float | None:
        """The magnetometer's field in uT: given, else the model's, else None (read off the
        fit)."""
        if "mag" in self.reference:
            return float(self.reference["mag"])
        model = self.sizing_model
        return None if model is None else model.total_ut


@dataclass(frozen=True, eq=False)
class StepFit:
    """A step's calibrations by sensor, per-sample residual tables, and cross-checks."""

    step: str
    calibrations: dict[str, Calibration]
    # "train", "validation": one (sensor, rows (n, 6)) block per sensor, see RESIDUAL_COLUMNS
    residuals: dict[str, list[tuple[str, NDArray[np.float64]]]] = field(default_factory=dict)
    cross_checks: dict[str, Any] = field(default_factory=dict)


def reference_magnitude(sensor: str, options: StepOptions) -> float | FittedField:
    """The field magnitude: given, 1 g, the model's field at the place, or the mag's fitted
    size at nominal sensitivity."""
    if sensor == "accel":
        return float(options.reference.get("accel", 1.0))
    given = options.mag_reference
    return FittedField(options.counts_per_unit[sensor]) if given is None else given


def _times(table: RawTable) -> NDArray[np.float64] | None:
    return table.get("t_s")[:, 0] if table.has("t_s") else None


def residual_block(
    sensor: str, rows: NDArray[np.intp], corrected: NDArray[np.float64], calibration: Calibration
) -> tuple[str, NDArray[np.float64]]:
    """One sensor's residuals: ("sensor,unit", rows (n, 6) of row, x, y, z, norm,
    norm - reference), the corrected values in the calibration's unit, which each line says."""
    norms = np.linalg.norm(corrected, axis=1)
    padded = np.zeros((len(corrected), 3))
    padded[:, : corrected.shape[1]] = corrected
    reference = calibration.reference_magnitude
    residual = norms - reference if reference is not None else norms
    return f"{sensor},{calibration.unit}", np.column_stack([rows, padded, norms, residual])


def _plain(step: str, sensor: str, calibration: Calibration, raw: NDArray[np.float64]) -> StepFit:
    """A step fitted on every row: its residuals are all training residuals."""
    block = residual_block(sensor, np.arange(len(raw)), calibration.apply(raw), calibration)
    return StepFit(step, {sensor: calibration}, {"train": [block]})


def fit_step(
    step: str, table: RawTable, options: StepOptions, validation: RawTable | None = None
) -> StepFit:
    """Fit one step of the lab on its raw table (see the module docstring for layouts); where
    the rows carry the chip's `temp`, each calibration says the temperature it was made at."""
    fit = with_sensitivity(_fit_step(step, table, options, validation), options)
    return with_temperature(step, fit, table)


@dataclass(frozen=True)
class WithoutBias:
    """How a gyro-scale given a bias fares without it, each turn's own rest giving its bias."""

    fits: bool
    unit: float | None  # the counts per dps its turns read as, where they fail on their unit


def without_given_bias(step: str, table: RawTable, options: StepOptions) -> WithoutBias | None:
    """The gyro-scale fitted once more without the bias it was given (None where it was given
    none): a rest logged in another unit than the turns fails them, and skews what unit they
    read as."""
    if step != "gyro-scale" or options.gyro_bias_counts is None:
        return None
    try:
        fit_step(step, table, replace(options, gyro_bias_counts=None))
    except UnitMismatchError as error:
        return WithoutBias(False, error.counts_per_unit)
    except ValueError:
        return WithoutBias(False, None)
    return WithoutBias(True, None)


def bias_blamed(options: StepOptions, given: str, alone: WithoutBias | None) -> str | None:
    """Where each turn's own rest fits a gyro-scale the bias given (`given` says whose)
    failed: that said, as where the rest and the turns were logged in two units (the course's
    rests in the chip's counts, its turns in dps)."""
    if alone is None or not alone.fits or options.gyro_bias_counts is None:
        return None
    bias = ", ".join(f"{v / options.counts_per_unit['gyro']:.3g}" for v in options.gyro_bias_counts)
    return (
        f"with {given} bias of {bias} dps; each turn's own rest before it gives a fit: are the "
        "rest and the turns in one unit?"
    )


def unit_without_bias(error: UnitMismatchError, alone: WithoutBias | None) -> tuple[float, bool]:
    """The counts per unit a failed fit's log reads in, and whether it took leaving the given
    bias out to read it."""
    if alone is not None and alone.unit is not None and alone.unit != error.counts_per_unit:
        return alone.unit, True
    return error.counts_per_unit, False


# counts per g, and per uT, of the units logs of the physical values come in
ACCEL_UNITS = {1.0: "g", 9.80665: "m/s^2", 1000.0: "mg"}
MAG_UNITS = {1.0: "uT", 0.01: "gauss", 10.0: "mG", 1000.0: "nT"}


def likely_unit(counts_per_unit: float, units: dict[float, str]) -> tuple[float, str] | None:
    """The unit (its counts per g or uT, and name) within 10% of `counts_per_unit`, if any."""
    value = min(units, key=lambda unit: abs(np.log(counts_per_unit / unit)))
    return (value, units[value]) if abs(counts_per_unit / value - 1) < 0.1 else None


def gravity_warning(counts_per_g: float, per_unit: float) -> str | None:
    """Why `per_unit` counts per g cannot be an accelerometer's whose gravity reads
    `counts_per_g` counts, else None."""
    if 1 / MISMATCH_RATIO <= counts_per_g / per_unit <= MISMATCH_RATIO:
        return None
    unit = likely_unit(counts_per_g, ACCEL_UNITS)
    about = f"{counts_per_g:.0f}" if counts_per_g >= 100 else f"{counts_per_g:.3g}"
    given = about if unit is None else f"{unit[0]:g}"
    named = "" if unit is None else f", as a log in {unit[1]} reads"
    return (
        f"gravity reads {counts_per_g / per_unit:.3g} g at {per_unit:g} counts per g: the log's "
        f"counts are another sensitivity, about {about} per g{named}; a fit is sized to 1 g "
        "and stands, but what reads the counts at the nominal sensitivity (the app, the BNO055 "
        f"profile) is off: give its counts per g, --units accel={given} (capture, import, "
        f"replay) or fit --counts-per-unit {given}"
    )


def field_warning(field_ut: float, per_unit: float) -> str | None:
    """Why `per_unit` counts per uT cannot be a magnetometer's whose field reads `field_ut` at
    them (outside the Earth's), else None."""
    low, high = EARTH_FIELD_UT
    if low <= field_ut <= high:
        return None
    counts = field_ut * per_unit
    units = [u for u in MAG_UNITS if u != per_unit and low <= counts / u <= high]
    named, given = "", "N"
    if len(units) == 1:  # one unit the field is the Earth's in
        (per_ut,) = units
        named = (
            f": at {per_ut:g} per uT, as a log in {MAG_UNITS[per_ut]} reads, it is "
            f"{counts / per_ut:.1f} uT"
        )
        given = f"{per_ut:g}"
    return (
        f"the field reads {field_ut:.1f} uT at {per_unit:g} counts per uT, outside the Earth's "
        f"{low:g} to {high:g} uT: the log's counts are another sensitivity (or iron is "
        f"near){named}, and the calibration's uT are off by as much: give the place with "
        "--location LAT,LON (the World Magnetic Model's field there) or the field with "
        "--reference, or the sensor's counts per uT, "
        f"--units mag={given} (capture, import, replay) or fit --counts-per-unit {given}"
    )


def sensitivity_warning(calibration: Calibration, options: StepOptions) -> str | None:
    """Why the counts per unit the step reads its raw values at cannot be this sensor's: an
    accelerometer whose gravity is not about 1 g at them, or a field outside the Earth's.

    The fit stands either way (a tumble is sized to its reference magnitude); what reads the
    counts at the nominal sensitivity (the field's size, the app, the chip's profile) does not.
    """
    sensor, A = calibration.sensor, calibration.A
    per_unit = options.counts_per_unit.get(sensor)
    if sensor not in ("accel", "mag") or per_unit is None or A.shape != (3, 3):
        return None
    if sensor == "accel" and "accel" not in options.reference:
        return gravity_warning(1 / map_size(A), per_unit)  # A is sized to 1 g
    field = calibration.reference_magnitude
    if sensor != "mag" or "mag" in options.reference or field is None:
        return None
    model = options.sizing_model
    if model is None:
        return field_warning(field, per_unit)
    return strength_warning(model, field / (map_size(A) * per_unit), per_unit)  # A: uT/count


def with_sensitivity(fit: StepFit, options: StepOptions) -> StepFit:
    """`fit` with each calibration's sensitivity warning, and the magnetometer's local field
    in its details where the field it is sized to is the model's."""
    calibrations = {}
    for sensor, calibration in fit.calibrations.items():
        warning = sensitivity_warning(calibration, options)
        if warning is not None:
            calibration = replace(calibration, warnings=(*calibration.warnings, warning))
        model = options.sizing_model
        if sensor == "mag" and model is not None:
            details = {**calibration.details, "local_field": model.to_dict()}
            calibration = replace(calibration, details=details)
        calibrations[sensor] = calibration
    return replace(fit, calibrations=calibrations)


def with_temperature(step: str, fit: StepFit, table: RawTable) -> StepFit:
    """`fit` with the temperature over the step in each calibration's details, and a warning
    where a gyroscope's step saw it change: its bias moves with temperature."""
    if not table.has("temp") or not len(table.data):
        return fit
    temp = table.get("temp")[:, 0]
    low, high, mean = float(temp.min()), float(temp.max()), float(temp.mean())
    calibrations = {}
    for sensor, calibration in fit.calibrations.items():
        warnings = calibration.warnings
        if sensor == "gyro" and high - low > TEMPERATURE_SWING_C:
            then = (
                "part of the drift is the bias following it"
                if step == "gyro-drift"
                else f"this bias holds near {mean:.1f} degC"
            )
            warnings += (
                f"the chip's temperature went from {low:g} to {high:g} degC during {step}: a "
                f"MEMS gyroscope's bias moves with its temperature, so {then}; let the board "
                "warm up first, or record at the temperature it will run at",
            )
        details = {
            **calibration.details,
            "temperature_degC": {"mean": mean, "min": low, "max": high},
        }
        calibrations[sensor] = replace(calibration, details=details, warnings=warnings)
    return replace(fit, calibrations=calibrations)


def _fit_step(
    step: str, table: RawTable, options: StepOptions, validation: RawTable | None = None
) -> StepFit:
    if step == "ellipse2d":
        fit = fit_ellipse_iterated if options.iterated else fit_ellipse_lab
        xy = table.get("x", "y")
        return _plain(step, "xy", fit(xy, options.radius), xy)
    if step == "six-position":
        if table.has("axis", "reading", "expected"):
            axis, reading, expected = table.get("axis", "reading", "expected").T
            axes = [(reading[axis == a], expected[axis == a]) for a in range(3)]
            calibration = fit_accel_axes(axes)
            return StepFit(step, {"accel": calibration})
        raw = table.get(*SENSOR_COLUMNS["accel"])
        expected = None
        if table.has("side"):
            side = table.get("side")[:, 0].astype(int)
            expected = np.zeros_like(raw)
            for code, name in enumerate(SIDE_CODES, start=1):
                expected[side == code, "xyz".index(name[1])] = 1.0 if name[0] == "+" else -1.0
        rate = rate_from_times(_times(table), options.tumble.rate_hz)
        calibration = fit_accel_six_sides(raw, expected, rate_hz=rate)
        return _plain(step, "accel", calibration, raw)
    if step == "minmax":
        raw = table.get(*SENSOR_COLUMNS["mag"])
        magnitude = options.mag_reference
        if magnitude is None:  # half the mean range at nominal sensitivity
            magnitude = float(np.mean(np.ptp(raw, axis=0)) / 2 / options.counts_per_unit["mag"])
        return _plain(step, "mag", fit_minmax(raw, magnitude, UNITS["mag"]), raw)
    if step in ("gyro-bias", "gyro-drift", "gyro-scale"):
        return _fit_gyro_step(step, table, options)
    if step in TUMBLE_STEPS:
        return _fit_tumble_step(step, table, options, validation)
    raise CalibrationError(f"no fit for step {step!r}")


def _gyro_rates(table: RawTable) -> tuple[NDArray[np.float64], list[str]]:
    """The rate columns the recording has (a course rest may hold one axis), and their names."""
    names = [name for name in SENSOR_COLUMNS["gyro"] if name in table.columns]
    if not names:
        raise CalibrationError("no gyroscope columns (gx, gy, gz) in the recording")
    return table.get(*names), names


def _need_times(table: RawTable, step: str) -> NDArray[np.float64]:
    times = _times(table)
    if times is None:
        raise CalibrationError(f"{step} needs timestamps: give a time column or a rate")
    return times


def _given_bias(
    options: StepOptions, axes: list[str]
) -> tuple[tuple[float, ...] | None, list[str]]:
    """The given bias of the axes recorded, and the axes it lacks; None where it lacks any (the
    rest's own, or each turn's own, then stands in for all of them)."""
    bias = options.gyro_bias_counts  # x, y, z
    if bias is None:
        return None, []
    lacking = bias_lacking(bias, axes)
    if lacking:
        return None, lacking
    return tuple(bias[SENSOR_COLUMNS["gyro"].index(axis)] for axis in axes), []


def _fit_gyro_step(step: str, table: RawTable, options: StepOptions) -> StepFit:
    rates, axes = _gyro_rates(table)
    counts = options.counts_per_unit["gyro"]
    bias, lacking = _given_bias(options, axes)
    fit = _fit_gyro_rates(step, table, rates, axes, counts, bias, options)
    if lacking:
        own = "its own mean" if step == "gyro-drift" else "each turn's own first rest"
        calibration = fit.calibrations["gyro"]
        note = (
            f"the gyro-bias rest holds no {', '.join(lacking)} rates, so {own} gave every axis's "
            "bias: record (or import) the rest of every axis the step has"
        )
        noted = replace(calibration, warnings=(*calibration.warnings, note))
        fit = replace(fit, calibrations={"gyro": noted})
    return fit


def _fit_gyro_rates(
    step: str,
    table: RawTable,
    rates: NDArray[np.float64],
    axes: list[str],
    counts: float,
    bias: tuple[float, ...] | None,
    options: StepOptions,
) -> StepFit:
    # a rest's residuals would be its raw rates again: gyro steps keep none
    if step == "gyro-bias":
        return StepFit(step, {"gyro": gyro_bias(rates, counts, axes=axes)})
    if step == "gyro-drift":
        times = _need_times(table, step)
        drift = gyro_drift(rates, times, counts, bias, axes=axes)
        slope = (
            bias_temperature_slope(rates / counts, table.get("temp")[:, 0])
            if table.has("temp")
            else None
        )
        if slope is not None:  # a long rest as the chip warms: how its bias follows
            drift = replace(drift, details={**drift.details, "bias_vs_temperature": slope})
        return StepFit(step, {"gyro": drift})
    times = _need_times(table, step)
    # `gyro_scale` cuts each marked part at the rests between its turns, as `turn_rows` does
    turns = [(rates[part], times[part]) for part in _marked_parts(table)]
    calibration = gyro_scale(turns, options.known_angle_deg, counts, bias, options.rest_s)
    return StepFit(step, {"gyro": calibration})


def _marked_parts(table: RawTable) -> list[NDArray[np.intp]]:
    """A gyro-scale recording's rows of each marked turn (`turn` 1, 2, ...), or all its rows
    where none is marked."""
    turn = table.get("turn")[:, 0] if table.has("turn") else np.ones(len(table.data))
    return [np.flatnonzero(turn == k) for k in np.unique(turn[turn > 0])]


def turn_rows(
    table: RawTable, times: NDArray[np.float64], options: StepOptions
) -> list[NDArray[np.intp]]:
    """The rows of each turn of a gyro-scale recording at `times`, as its fit takes them: each
    marked part (`_marked_parts`) cut at the rests between turns where it holds more than one
    (see `turn_spans`)."""
    rates, axes = _gyro_rates(table)
    bias, _ = _given_bias(options, axes)
    rows = []
    for part in _marked_parts(table):
        spans = turn_spans(
            rates[part],
            times[part],
            options.known_angle_deg,
            options.counts_per_unit["gyro"],
            bias,
            options.rest_s,
        )
        rows += [part[begin:end] for begin, end in spans]
    return rows


def calibrated_angles(
    step: str, table: RawTable, calibration: Calibration, options: StepOptions
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """What a rest's or a turn's calibrated rates integrate to, as the lab plots it: times (n,)
    and the angle (n, d) in degrees, for the rest (its drift) or for each turn its fit took (its
    known angle, once scaled), of the axes the recording has."""
    rates, _ = _gyro_rates(table)
    times = _need_times(table, step)
    parts = turn_rows(table, times, options) if step == "gyro-scale" else [np.arange(len(rates))]
    return [
        (times[rows], integrated_angle_deg(calibration.apply(rates[rows]), times[rows]))
        for rows in parts
    ]


def _fit_tumble_step(
    step: str, table: RawTable, options: StepOptions, validation: RawTable | None
) -> StepFit:
    calibrations: dict[str, Calibration] = {}
    residuals: dict[str, list[tuple[str, NDArray[np.float64]]]] = {"train": [], "validation": []}
    corrected: dict[str, dict[str, tuple[NDArray[np.intp], NDArray[np.float64]]]] = {}
    if options.sensors == ("gyro",):
        return _gyro_tumble_step(step, table, options, validation)
    fields = [s for s in options.sensors if s != "gyro"]
    present = [s for s in fields if table.has(*SENSOR_COLUMNS[s])]
    if not present:
        raise CalibrationError(
            f"the {step} recording has no {' or '.join(fields)} columns (ax,ay,az / mx,my,mz)"
        )
    for sensor in present:
        raw = table.get(*SENSOR_COLUMNS[sensor])
        held = None
        if validation is not None and validation.has(*SENSOR_COLUMNS[sensor]):
            held = validation
        calibration = fit_tumble(
            raw,
            sensor,
            reference_magnitude(sensor, options),
            UNITS[sensor],
            options.tumble,
            t_s=_times(table),
            validation=None if held is None else held.get(*SENSOR_COLUMNS[sensor]),
            validation_t_s=None if held is None else _times(held),
        )
        if sensor == "mag" and options.mag_axes is not None:
            calibration = in_axes(calibration, options.mag_axes)
        calibrations[sensor] = calibration
        sources = {
            "train": raw,
            "validation": raw if held is None else held.get(*SENSOR_COLUMNS[sensor]),
        }
        corrected[sensor] = {}
        for name, rows in calibration.rows.items():
            values = calibration.apply(sources[name][rows])
            corrected[sensor][name] = (rows, values)
            residuals[name].append(residual_block(sensor, rows, values, calibration))
    cross_checks = {}
    if len(corrected) == 2:
        for name in ("train", "validation"):
            accel_rows, accel = corrected["accel"][name]
            mag_rows, mag = corrected["mag"][name]
            common, in_accel, in_mag = np.intersect1d(accel_rows, mag_rows, return_indices=True)
            if len(common) < 2:
                continue
            cross_checks[f"dip_{name}"] = dip_summary(accel[in_accel], mag[in_mag])
            axes = (
                axes_check(accel[in_accel], mag[in_mag], options.mag_axes)
                if name == "train"
                else None
            )
            if axes is not None:
                cross_checks["axes"] = axes
            model = options.field_model
            if name == "train" and model is not None and "mag_axes" not in (axes or {}):
                # turned axes give another dip, which the axes check has said
                dips = dip_angles_deg(accel[in_accel], mag[in_mag])
                cross_checks["field_model"] = dip_check(model, dips)
    if "gyro" in options.sensors and "accel" in calibrations and table.has(*GYRO_TUMBLE_COLUMNS):
        try:
            calibrations["gyro"] = tumble_gyro(table, calibrations["accel"], options, validation)
        except CalibrationError as error:  # the fields' fits stand without it
            cross_checks["gyro"] = {"warning": f"no gyroscope calibration from the tumble: {error}"}
    return StepFit(step, calibrations, residuals, cross_checks)


GYRO_TUMBLE_COLUMNS = ("t_s", *SENSOR_COLUMNS["accel"], *SENSOR_COLUMNS["gyro"])


def _tumble_rates(table: RawTable, accel: Calibration, options: StepOptions) -> TumbleRates:
    """A tumble's rates, and the turns between its holds that the calibrated accelerometer
    reads gravity turn by."""
    raw = table.get(*SENSOR_COLUMNS["accel"])
    times = table.get("t_s")[:, 0]
    holds = find_holds(raw, times, options.tumble.rate_hz, options.tumble.seed)
    counts = options.counts_per_unit["gyro"]
    return TumbleRates.of(
        table.get(*SENSOR_COLUMNS["gyro"]), times, accel.apply(raw), holds.still, counts
    )


def tumble_gyro(
    table: RawTable, accel: Calibration, options: StepOptions, validation: RawTable | None
) -> Calibration:
    """The gyroscope's calibration from a tumble's turns between holds (`gyro_tumble`), in the
    axes `accel` corrects into, with the bias of its holds."""
    held = None
    if validation is not None and validation.has(*GYRO_TUMBLE_COLUMNS):
        held = _tumble_rates(validation, accel, options)
    calibration = fit_gyro_tumble(
        _tumble_rates(table, accel, options),
        options.counts_per_unit["gyro"],
        held,
        options.tumble.holdout,
        options.tumble.seed,
    )
    frame = {"A": accel.A.tolist(), "b": accel.b.tolist(), "algorithm": accel.algorithm.to_dict()}
    return replace(calibration, details={**calibration.details, "accel": frame})


def _gyro_tumble_step(
    step: str, table: RawTable, options: StepOptions, validation: RawTable | None
) -> StepFit:
    """The gyroscope alone from a tumble (`fit tumble --sensor gyro`): the accelerometer is
    fitted for the axes it gives, and not kept."""
    lacking = [name for name in GYRO_TUMBLE_COLUMNS if not table.has(name)]
    if lacking:
        raise CalibrationError(
            f"the gyroscope's fit from a {step} needs its times, accelerometer and gyroscope "
            f"(t_s, ax, ay, az, gx, gy, gz), and the recording has no {', '.join(lacking)}"
        )
    accel = fit_tumble(
        table.get(*SENSOR_COLUMNS["accel"]),
        "accel",
        reference_magnitude("accel", options),
        UNITS["accel"],
        options.tumble,
        t_s=_times(table),
    )
    return StepFit(step, {"gyro": tumble_gyro(table, accel, options, validation)})


def combine_gyro(bias: Calibration | None, scale: Calibration | None) -> Calibration | None:
    """One gyro calibration: A is the scale (from the turns), b = -A @ bias (from the rest)."""
    if bias is None and scale is None:
        return None
    if bias is None or scale is None:
        return bias or scale
    A = scale.A
    bias_counts = np.asarray(bias.details["bias_counts"], dtype=float)
    if len(bias_counts) != A.shape[0]:
        return scale
    return Calibration(
        sensor="gyro",
        A=A,
        b=-A @ bias_counts,
        raw_unit=scale.raw_unit,
        unit=scale.unit,
        reference_magnitude=None,
        algorithm=Algorithm(
            "gyro-bias+scale",
            {"bias": bias.algorithm.to_dict(), "scale": scale.algorithm.to_dict()},
            scale.algorithm.version,  # the fits' own, not this code's: a revision is rechecked
        ),
        metrics={"bias": dict(bias.metrics), "scale": dict(scale.metrics)},
        details={"bias_counts": bias_counts.tolist(), "scale": scale.details.get("scale")},
    )


# a tumble's turns and the known-angle turns read a gyroscope's scale this far apart (%), or
# further: one of them is off (a turn short of its angle, a tumble too quick for its rate)
SCALES_APART_PCT = 1.0


def gyro_scales_check(tumble: Calibration, turns: Calibration) -> dict[str, Any]:
    """Each turned axis's scale (A's diagonal over the nominal) as a tumble's turns between holds
    and as gyro-scale's known-angle turns read it: two measures of one gyroscope, how far apart
    (%), and a warning past SCALES_APART_PCT."""
    axes = list(turns.details["measured_angle_deg"])
    ours = dict(zip("xyz", tumble.details["scale"], strict=True))
    theirs = dict(zip("xyz", turns.details["scale"], strict=True))
    apart = {axis: 100 * (ours[axis] / theirs[axis] - 1) for axis in axes}
    check: dict[str, Any] = {
        "tumble": {axis: ours[axis] for axis in axes},
        "known_angle_turns": {axis: theirs[axis] for axis in axes},
        "apart_pct": apart,
    }
    worst = max(axes, key=lambda axis: abs(apart[axis]), default=None)
    if worst is not None and abs(apart[worst]) > SCALES_APART_PCT:
        check["warning"] = (
            f"the tumble's turns read the gyroscope's {worst} scale {apart[worst]:+.1f}% apart "
            "from gyro-scale's known-angle turns: one is off (a turn short of its angle, or the "
            "tumble turned too fast for its rate); the calibration takes the known-angle turns'"
        )
    return check


def bias_lacking(bias_counts: Sequence[float], axes: Sequence[str]) -> list[str]:
    """The rate axes of `axes` a gyro-bias (x, y, z, as `gyro_bias_counts` gives it) has no
    bias for: its rest did not record them."""
    return [axis for axis in axes if np.isnan(bias_counts[SENSOR_COLUMNS["gyro"].index(axis)])]


def gyro_bias_counts(fit: StepFit | None) -> tuple[float, ...] | None:
    """The bias a gyro-bias fit found, x, y, z, for the drift and scale steps that follow it:
    NaN on an axis its rest did not record (a course rest of one axis)."""
    if fit is None:
        return None
    details = fit.calibrations["gyro"].details
    found = dict(zip(details["axes"], details["bias_counts"], strict=True))
    return tuple(float(found.get(axis, np.nan)) for axis in SENSOR_COLUMNS["gyro"])
