"""ArduPilot's and PX4's calibration parameters, and the parameter files their ground stations
load: a calibration file's fits as each autopilot corrects its sensors.

ArduPilot [1] corrects the compass as `M @ (SCALE * (mag_mGauss + OFS))`, M the symmetric
matrix of COMPASS_DIA (its diagonal) and COMPASS_ODI (its (0,1), (0,2), (1,2)), in the vehicle's
axes; the accelerometer as `(accel_m/s^2 - INS_ACCOFFS) * INS_ACCSCAL`, axis by axis, and the
gyroscope as `gyro_rad/s - INS_GYROFFS`, both in the sensor's axes. PX4 [2] corrects the
magnetometer as `S @ (mag_gauss - CAL_MAGn_OFF)`, S the symmetric matrix of SCALE and ODIAG;
the accelerometer as `(accel_m/s^2 - CAL_ACCn_OFF) * CAL_ACCn_SCALE`, and the gyroscope as
`gyro_rad/s - CAL_GYROn_OFF`, all in the sensor's axes, turned into the vehicle's after.

Each offset is the reading that corrects to zero and each matrix the fit's gain at the
autopilot's units, so a fit lands whole where the autopilot's form holds it: the magnetometer's
without the turn a symmetric matrix cannot carry, the accelerometer's without its cross-axis
terms, the gyroscope's as its offset alone (the rest is said, and stays in the calibration
file). ArduPilot's own calibrator leaves M near 1 and puts the field's size in COMPASS_SCALE
[1]; so does this.

References
----------
.. [1] ArduPilot `AP_Compass_Backend::correct_field`, `CompassCalibrator::fix_radius`,
   `AP_InertialSensor_Backend::_rotate_and_correct_accel` and `_rotate_and_correct_gyro`.
.. [2] PX4 `calibration::Magnetometer::Correct`, `Accelerometer::Correct`, `Gyroscope::Correct`
   (src/lib/sensor_calibration).
"""

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumblecal.algorithms.ellipsoid import map_size
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.onboard import (
    firmware_gain,
    fit_of,
    refuse_turned_axes,
    symmetric_gain,
    zero_reading,
)
from tumblecal.algorithms.simulate import device_counts

STANDARD_GRAVITY = 9.80665  # both autopilots' GRAVITY_MSS and CONSTANTS_ONE_G
RADIANS_PER_DEGREE = math.pi / 180
MGAUSS_PER_UT = 10.0
GAUSS_PER_UT = 0.01
AXES = "XYZ"
# AP_COMPASS_OFFSETS_MAX_DEFAULT: a longer COMPASS_OFS fails ArduPilot's pre-arm check
ARDUPILOT_OFFSETS_MAX_MGAUSS = 1800.0
ARDUPILOT_SCALE_LIMIT = 1.5  # COMPASS_MAX_SCALE_FACTOR: a COMPASS_SCALE past it is not applied
OFF_DIAGONAL = ((0, 1), (0, 2), (1, 2))  # the X, Y and Z off-diagonal entries, both autopilots
# what the counts a calibration states are held to: the autopilot's driver converts its sensor's
# counts at their nominal size, so a fit of other counts would scale its readings wrongly
FIRMWARE_COUNTS = "the autopilot's driver reads the sensor at its nominal counts"


@dataclass(frozen=True)
class Parameter:
    name: str
    value: float  # in the units its autopilot's form states (Names.forms)


@dataclass(frozen=True)
class Names:
    """An autopilot's parameters for one sensor instance: each vector's name with `{}` where
    its axis goes, and the forms it corrects each sensor in."""

    mag_offset: str
    mag_diagonal: str
    mag_off_diagonal: str
    mag_scale: str | None  # ArduPilot's field size; PX4 has none
    mag_orientation: str
    accel_offset: str
    accel_scale: str
    gyro_offset: str
    forms: dict[str, str]
    ids: str  # how the vehicle matches the parameters to its sensors


def _ardupilot_names(instance: int) -> Names:
    """ArduPilot's spellings: the first instance has no number, and the first gyroscope's
    offsets are GYROFFS where the others' are GYR2OFFS and GYR3OFFS."""
    n = "" if instance == 1 else str(instance)
    gyro = "INS_GYROFFS" if instance == 1 else f"INS_GYR{n}OFFS"
    return Names(
        f"COMPASS_OFS{n}_{{}}", f"COMPASS_DIA{n}_{{}}", f"COMPASS_ODI{n}_{{}}",
        f"COMPASS_SCALE{n}", f"COMPASS_ORIENT{n}",
        f"INS_ACC{n}OFFS_{{}}", f"INS_ACC{n}SCAL_{{}}", f"{gyro}_{{}}",
        {
            "mag": f"compass {instance}: COMPASS_DIA{n}/ODI{n} @ (COMPASS_SCALE{n} * "
            f"(mag_mGauss + COMPASS_OFS{n})), in the vehicle's axes: these are the sensor's "
            f"own, right where COMPASS_ORIENT{n} (or, for an internal compass, "
            "AHRS_ORIENTATION) is 0",
            "accel": f"accelerometer {instance}: (accel_m/s^2 - INS_ACC{n}OFFS) * "
            f"INS_ACC{n}SCAL, in the sensor's axes",
            "gyro": f"gyroscope {instance}: gyro_rad/s - {gyro}, in the sensor's axes",
        },
        f"the values go to the sensors the vehicle numbers {instance} (COMPASS_DEV_ID{n}, "
        f"INS_ACC{n}_ID, INS_GYR{n}_ID); the file sets no ID",
    )  # fmt: skip


def _px4_names(instance: int) -> Names:
    """PX4's spellings, the axis before the field: CAL_MAG0_XOFF, CAL_MAG0_XODIAG, ..."""
    mag, acc, gyro = f"CAL_MAG{instance}", f"CAL_ACC{instance}", f"CAL_GYRO{instance}"
    return Names(
        f"{mag}_{{}}OFF", f"{mag}_{{}}SCALE", f"{mag}_{{}}ODIAG", None, f"{mag}_ROT",
        f"{acc}_{{}}OFF", f"{acc}_{{}}SCALE", f"{gyro}_{{}}OFF",
        {
            "mag": f"magnetometer {instance}: {mag}_SCALE/ODIAG @ (mag_gauss - {mag}_OFF), "
            "in the sensor's axes",
            "accel": f"accelerometer {instance}: (accel_m/s^2 - {acc}_OFF) * {acc}_SCALE, in "
            "the sensor's axes",
            "gyro": f"gyroscope {instance}: gyro_rad/s - {gyro}_OFF, in the sensor's axes",
        },
        f"the values go to the sensors whose {mag}_ID, {acc}_ID and {gyro}_ID the vehicle "
        "gives them; the file sets no ID",
    )  # fmt: skip


@dataclass(frozen=True)
class Autopilot:
    name: str
    instances: range  # in the autopilot's own numbering
    names: Callable[[int], Names]
    soft_iron: str  # its parameters that hold the magnetometer's symmetric matrix


ARDUPILOT = Autopilot("ArduPilot", range(1, 4), _ardupilot_names, "COMPASS_DIA, COMPASS_ODI")
PX4 = Autopilot("PX4", range(0, 4), _px4_names, "CAL_MAGn_SCALE, CAL_MAGn_ODIAG")
AUTOPILOTS = {"ardupilot": ARDUPILOT, "px4": PX4}


@dataclass(frozen=True)
class ParameterSet:
    """The parameters of a calibration's sensors for one autopilot's instance, and what they
    leave out."""

    autopilot: Autopilot
    instance: int
    parameters: tuple[Parameter, ...]
    sensors: tuple[str, ...]  # the calibration's sensors the parameters set
    notes: tuple[str, ...]

    def values(self) -> dict[str, float]:
        return {p.name: p.value for p in self.parameters}


def _vector(name: str, values: NDArray[np.float64]) -> list[Parameter]:
    """Three parameters, the axis put where `name` has its `{}`."""
    # + 0.0: a zero offset is written 0, not -0
    return [
        Parameter(name.format(axis), float(v) + 0.0) for axis, v in zip(AXES, values, strict=True)
    ]


def _gain_and_offset(
    fit: Mapping[str, Any], counts: float, sensor: str, per_unit: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A sensor's gain at the autopilot's units, and the reading that corrects to zero in
    them (`per_unit` of them to one g or dps)."""
    A, b = fit_of(fit)
    gain = firmware_gain(A, counts, sensor, FIRMWARE_COUNTS)
    return gain, zero_reading(A, b) / counts * per_unit


def autopilot_parameters(
    calibration: Mapping[str, Any], autopilot: Autopilot, instance: int | None = None
) -> ParameterSet:
    """The parameters of `calibration` (the calibration file's dict) for `autopilot`'s sensor
    `instance` (its first by default): those of each sensor the calibration has; the vehicle
    keeps its own for the rest."""
    instance = autopilot.instances[0] if instance is None else instance
    if instance not in autopilot.instances:
        raise CalibrationError(
            f"{autopilot.name} numbers its sensors {autopilot.instances[0]} to "
            f"{autopilot.instances[-1]}, not {instance}: give --instance in its numbering"
        )
    ardupilot = autopilot is ARDUPILOT
    names = autopilot.names(instance)
    counts = device_counts(calibration.get("device", {}))
    sensors = calibration.get("sensors", {})
    parameters: list[Parameter] = []
    notes: list[str] = []
    if "mag" in sensors:
        carrier = f"{autopilot.name}'s soft iron ({autopilot.soft_iron})"
        turn_there = f"set the magnetometer's orientation on the vehicle ({names.mag_orientation})"
        refuse_turned_axes(sensors["mag"], carrier, turn_there)
        A, b = fit_of(sensors["mag"])
        gain = firmware_gain(A, counts["mag"], "mag", FIRMWARE_COUNTS)
        soft = symmetric_gain(gain, carrier, notes)
        zero_ut = zero_reading(gain, b)
        size = map_size(soft)
        if names.mag_scale is not None:  # M @ (scale * (mag + ofs)), M of size 1 [1]
            matrix, offset = soft / size, -zero_ut * MGAUSS_PER_UT
        else:
            matrix, offset = soft, zero_ut * GAUSS_PER_UT
        parameters += _vector(names.mag_offset, offset)
        parameters += _vector(names.mag_diagonal, np.diag(matrix))
        parameters += _vector(
            names.mag_off_diagonal, np.array([matrix[i, j] for i, j in OFF_DIAGONAL])
        )
        if names.mag_scale is not None:
            parameters.append(Parameter(names.mag_scale, size))
            length = float(np.linalg.norm(offset))
            if length > ARDUPILOT_OFFSETS_MAX_MGAUSS:
                notes.append(
                    f"{names.mag_offset.format('')[:-1]} is {length:.0f} mGauss long, past "
                    f"{ARDUPILOT_OFFSETS_MAX_MGAUSS:g}, ArduPilot's default COMPASS_OFFS_MAX: "
                    "its pre-arm check says 'Compass offsets too high' until that is raised"
                )
    if "accel" in sensors:
        gain, offset = _gain_and_offset(
            sensors["accel"], counts["accel"], "accel", STANDARD_GRAVITY
        )
        parameters += _vector(names.accel_offset, offset)
        parameters += _vector(names.accel_scale, np.diag(gain))
        cross = 100 * float(np.max(np.abs(gain - np.diag(np.diag(gain)))))
        notes.append(
            f"{autopilot.name} scales the accelerometer axis by axis: its cross-axis terms "
            f"(up to {cross:.2f}% here) stay in the calibration file"
        )
        if ardupilot:  # AP_InertialSensor::accel_calibrated_ok_all
            notes.append(
                "ArduPilot arms only where the accelerometer's saved id is the sensor's, which "
                "its own calibration saves and this file does not: on a vehicle never "
                "calibrated, its pre-arm check says '3D Accel calibration needed'"
            )
    if "gyro" in sensors:
        gain, offset = _gain_and_offset(sensors["gyro"], counts["gyro"], "gyro", RADIANS_PER_DEGREE)
        parameters += _vector(names.gyro_offset, offset)
        spread = 100 * float(np.max(np.abs(gain - np.eye(3))))
        notes.append(
            f"{autopilot.name} corrects the gyroscope's offset alone: its scale and cross-axis "
            f"terms (up to {spread:.2f}% here) stay in the calibration file"
        )
        if ardupilot:
            notes.append(
                "ArduPilot measures the gyroscope's offsets again at each boot unless "
                "INS_GYR_CAL is 0 (never)"
            )
    return ParameterSet(
        autopilot,
        instance,
        tuple(parameters),
        tuple(s for s in ("mag", "accel", "gyro") if s in sensors),
        tuple(notes),
    )


def uncalibrated_parameters(autopilot: Autopilot, instance: int) -> dict[str, float]:
    """The calibration parameters of a vehicle's sensor `instance` never calibrated: zero
    offsets, unit scales and matrices, and ArduPilot's COMPASS_SCALE 0 (not applied)."""
    identity: dict[str, Any] = {"A": np.eye(3).tolist(), "b": [0.0] * 3}
    uncalibrated = {
        "device": {"counts_per_unit": {"accel": 1.0, "mag": 1.0, "gyro": 1.0}},
        "sensors": {"mag": {**identity, "reference_magnitude": 1.0}, "accel": identity,
                    "gyro": identity},
    }  # fmt: skip
    values = autopilot_parameters(uncalibrated, autopilot, instance).values()
    names = autopilot.names(instance)
    if names.mag_scale is not None:
        values[names.mag_scale] = 0.0
    return values


def vehicle_maps(
    values: Mapping[str, float], autopilot: Autopilot, instance: int, counts: Mapping[str, float]
) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """A vehicle's own calibration parameters for its sensor `instance` as `corrected = A @ raw
    + b` of raw counts (`counts` per g, uT, dps, the session's), in g, uT and dps: the sensors
    whose parameters `values` holds all of. ArduPilot's COMPASS_SCALE outside its
    1/1.5..1.5 is not applied, as ArduPilot does not apply it."""
    names = autopilot.names(instance)

    def vector(name: str) -> NDArray[np.float64] | None:
        wanted = [name.format(axis) for axis in AXES]
        return np.array([values[n] for n in wanted]) if all(n in values for n in wanted) else None

    maps = {}
    offset, diagonal = vector(names.mag_offset), vector(names.mag_diagonal)
    off_diagonal = vector(names.mag_off_diagonal)
    if offset is not None and diagonal is not None and off_diagonal is not None:
        matrix = np.diag(diagonal)
        for (i, j), value in zip(OFF_DIAGONAL, off_diagonal, strict=True):
            matrix[i, j] = matrix[j, i] = value
        if names.mag_scale is not None:  # M @ (scale * (raw_uT * 10 + ofs)) / 10
            size = values.get(names.mag_scale, 0.0)
            size = size if 1 / ARDUPILOT_SCALE_LIMIT <= size <= ARDUPILOT_SCALE_LIMIT else 1.0
            maps["mag"] = (matrix * size / counts["mag"], matrix @ offset * size / MGAUSS_PER_UT)
        else:  # S @ (raw_uT / 100 - off) * 100
            maps["mag"] = (matrix / counts["mag"], -matrix @ offset / GAUSS_PER_UT)
    offset, factors = vector(names.accel_offset), vector(names.accel_scale)
    if offset is not None and factors is not None:  # (raw_g * g0 - off) * factors / g0
        maps["accel"] = (np.diag(factors) / counts["accel"], -factors * offset / STANDARD_GRAVITY)
    offset = vector(names.gyro_offset)
    if offset is not None:  # raw_dps - off in dps
        maps["gyro"] = (np.eye(3) / counts["gyro"], -offset / RADIANS_PER_DEGREE)
    return maps


def parameter_value(value: float) -> str:
    """A parameter's value as the autopilot holds it, a float32: its shortest decimal that
    reads back as the same float32, never in an exponent form."""
    return np.format_float_positional(np.float32(value), unique=True, trim="-")


MAV_PARAM_TYPE_REAL32 = 9  # every calibration parameter's type, as QGroundControl's files say it
AUTOPILOT_COMPONENT = 1  # MAV_COMP_ID_AUTOPILOT1


LOADS = {
    "ArduPilot": "MAVProxy's `param load FILE`, or Mission Planner's Full Parameter List, Load "
    "from file",
    "PX4": "QGroundControl's Parameters, Tools, Load from file",
}


def calibration_comments(calibration: Mapping[str, Any], parameters: ParameterSet) -> list[str]:
    """What a file of `calibration`'s parameters says of them: where they come from, each
    sensor's form, and what they leave out."""
    kept = [s for s in ("mag", "accel", "gyro") if s not in parameters.sensors]
    names = parameters.autopilot.names(parameters.instance)
    return [
        f"tumblecal calibration for {parameters.autopilot.name}: session "
        f"{calibration['session']}, revision {calibration['revision']}, created "
        f"{calibration.get('created_utc', 'unknown')}",
        *(names.forms[sensor] for sensor in parameters.sensors),
        names.ids,
        *(["the vehicle keeps its own " + ", ".join(kept)] if kept else []),
        *parameters.notes,
    ]


def parameter_file(parameters: ParameterSet, comments: list[str], vehicle_id: int = 1) -> str:
    """The parameters as their autopilot's ground stations load them, after `#` comments (and
    a line that says how to load them). ArduPilot's `.param`: NAME,VALUE a line, as Mission
    Planner and MAVProxy read it (neither takes a comment after a value). PX4's,
    QGroundControl's: a line a parameter of the vehicle's system id, its component, name,
    value and MAVLink type, tab-separated; QGroundControl refuses a file whose system id is not
    the vehicle's."""
    said = [f"# {line}" for line in [*comments, f"load: {LOADS[parameters.autopilot.name]}"]]
    if parameters.autopilot is ARDUPILOT:
        lines = said + [f"{p.name},{parameter_value(p.value)}" for p in parameters.parameters]
    else:
        lines = [f"# Onboard parameters for Vehicle {vehicle_id}", "#", *said, "#"]
        lines.append("# Vehicle-Id\tComponent-Id\tName\tValue\tType")
        lines += [
            f"{vehicle_id}\t{AUTOPILOT_COMPONENT}\t{p.name}\t{parameter_value(p.value)}\t"
            f"{MAV_PARAM_TYPE_REAL32}"
            for p in parameters.parameters
        ]
    return "\n".join(lines) + "\n"
