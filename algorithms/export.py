"""The calibration file in other tools' shapes: a C header, the BNO055's own profile, ROS YAML.

References
----------
.. [1] Bosch BST-BNO055-DS000, section 3.6.4: the calibration profile, registers 0x55-0x6A
   (offsets the chip subtracts, int16 little-endian; accel and mag radius).
.. [2] imu_calib (D. Koch): `corrected = SM * raw - bias`, saved as YAML `SM` (9) and `bias` (3).
"""

from collections.abc import Mapping
from typing import Any

import numpy as np

from tumblecal.algorithms.ellipsoid import map_size
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.local_field import LocalField, place
from tumblecal.algorithms.simulate import BNO055_COUNTS, device_counts
from tumblecal.algorithms.steps import MISMATCH_RATIO, UNITS

STANDARD_GRAVITY = 9.80665
PROFILE_FIELDS = (  # register order [1]
    ("acc_offset", "accel", 3),
    ("mag_offset", "mag", 3),
    ("gyr_offset", "gyro", 3),
    ("acc_radius", "accel", 1),
    ("mag_radius", "mag", 1),
)


# the radius registers' ranges [1], LSB; a fit past one by over MISMATCH_RATIO is of counts
# that are not the chip's (an ICM-20948's 16384 per g read as the BNO055's 1000)
RADIUS_RANGE = {"acc_radius": 1000, "mag_radius": 960}
# the offset registers' ranges [1], LSB, at the chip's default ranges (4 g, which its fusion
# modes also use, and 2000 dps); the chip cannot take an offset past one, and a clipped one
# would leave the rest of the bias in every reading
OFFSET_RANGE = {"acc_offset": 4000, "mag_offset": 6400, "gyr_offset": 32000}

# the lab steps whose fit gives each sensor's calibration
STEPS_GIVING = {
    "accel": "tumble or six-position",
    "mag": "tumble or minmax",
    "gyro": "gyro-bias or nine-axis tumble",
}


def _sensor(
    calibration: Mapping[str, Any], name: str, needed_by: str = "this format"
) -> tuple[np.ndarray, np.ndarray]:
    sensors = calibration.get("sensors", {})
    if name not in sensors:
        raise CalibrationError(
            f"{needed_by} needs a {name} calibration, and this one has none: record a "
            f"{STEPS_GIVING[name]} step into the session, then replay it"
        )
    return np.array(sensors[name]["A"], dtype=float), np.array(sensors[name]["b"], dtype=float)


def _floats(values: np.ndarray) -> str:
    """C float literals: an exponent form always has the point C needs before the `f`."""
    return ", ".join(f"{v:.9e}f" for v in np.ravel(values))


def c_header(calibration: Mapping[str, Any]) -> str:
    """`static const float` arrays for each sensor, with the model in a comment."""
    lines = [
        f"/* tumblecal calibration: session {calibration['session']}, revision "
        f"{calibration['revision']}, created {calibration['created_utc']}",
        " * model: corrected = A * raw + b, i.e. out[i] = b[i] + sum_j A[i][j] * raw[j]",
        " * raw in sensor counts; corrected in g (accel), uT (mag), dps (gyro) */",
        "#ifndef TUMBLECAL_CALIBRATION_H",
        "#define TUMBLECAL_CALIBRATION_H",
        "",
    ]
    for name, sensor in calibration["sensors"].items():
        A, b = _sensor(calibration, name)
        rows = ", ".join("{" + _floats(row) + "}" for row in A)
        axes = sensor.get("details", {}).get("axes")
        turned = (
            "" if axes is None else f", in the accelerometer's axes (the magnetometer's {axes})"
        )
        lines += [
            f"/* {name}: {sensor['algorithm']['name']}, raw {sensor['raw_unit']} -> "
            f"{sensor['unit']}{turned} */",
            f"static const float tumblecal_{name}_A[3][3] = {{{rows}}};",
            f"static const float tumblecal_{name}_b[3] = {{{_floats(b)}}};",
            "",
        ]
        if "local_field" in sensor.get("details", {}):
            lines += field_constants(LocalField.from_dict(sensor["details"]["local_field"]))
    lines.append("#endif /* TUMBLECAL_CALIBRATION_H */")
    return "\n".join(lines) + "\n"


def field_constants(field: LocalField) -> list[str]:
    """The field the magnetometer is sized to, as firmware wants it: its strength, and the
    declination that turns a magnetic heading into a true one."""
    return [
        f"/* the field where it turned: {field.model} at {place(field)}, {field.year:.2f} */",
        f"static const float tumblecal_mag_field_uT = {field.total_ut:.9g}f;",
        f"static const float tumblecal_mag_inclination_deg = {field.inclination_deg:.9g}f;",
        "/* true heading = magnetic heading + declination (east of true north) */",
        f"static const float tumblecal_mag_declination_deg = {field.declination_deg:.9g}f;",
        "",
    ]


def profile_fields(data: bytes) -> dict[str, list[int]]:
    """The 22 profile bytes read back as PROFILE_FIELDS: int16 little-endian, in register order."""
    values = [
        int.from_bytes(data[k : k + 2], "little", signed=True) for k in range(0, len(data), 2)
    ]
    fields: dict[str, list[int]] = {}
    for field, _, size in PROFILE_FIELDS:
        fields[field], values = values[:size], values[size:]
    return fields


def bno055_profile(calibration: Mapping[str, Any], chip: bytes | None = None) -> dict[str, Any]:
    """The 22 profile bytes of registers 0x55-0x6A [1], computed from the fit.

    Offsets are the raw values that correct to zero (`-inv(A) b`), and radii the fitted field
    radius, converted from the session's counts to the chip's LSB (1 mg, 1/16 uT, 1/16 dps).

    `chip`, the chip's own 22 bytes, fills in the fields of a sensor the calibration lacks (a
    session with a tumble and no gyro-bias keeps the chip's gyro offsets); without it such a
    calibration is refused. The fields so kept are listed under "kept_from_chip".
    """
    counts = device_counts(calibration.get("device", {}))
    sensors = calibration.get("sensors", {})
    theirs = profile_fields(chip) if chip is not None else {}
    values: dict[str, list[int]] = {}
    kept: list[str] = []
    clipped: list[str] = []
    for field, name, size in PROFILE_FIELDS:
        if name not in sensors and field in theirs:
            values[field] = theirs[field]
            kept.append(field)
            continue
        if name not in sensors:
            raise CalibrationError(
                f"the BNO055 profile needs a {name} calibration, and this one has none: record "
                f"a {STEPS_GIVING[name]} step into the session and replay it, or write the rest "
                f"to the chip with `tumblecal profile --write`, which keeps the chip's own {name} "
                "fields"
            )
        A, b = _sensor(calibration, name)
        to_lsb = BNO055_COUNTS[name] / counts[name]
        if size == 3:
            raw = -np.linalg.solve(A, b) * to_lsb
            _offset_in_range(field, name, raw, counts[name])
        else:
            reference = sensors[name]["reference_magnitude"]
            raw = np.array([reference / map_size(A) * to_lsb])
            raw = _in_range(field, name, float(raw[0]), counts[name], clipped)
        values[field] = [int(v) for v in np.clip(np.round(raw), -32768, 32767)]
    if len(kept) == len(PROFILE_FIELDS):
        raise CalibrationError(
            "the calibration has no accel, mag or gyro fit for the chip's profile: record a "
            "tumble (or six-position, minmax, gyro-bias) step into the session, then replay it"
        )
    data = b"".join(
        int(v).to_bytes(2, "little", signed=True)
        for field, _, _ in PROFILE_FIELDS
        for v in values[field]
    )
    return {
        "format": "tumblecal-bno055-profile",
        "format_version": 1,
        "session": calibration["session"],
        "revision": calibration["revision"],
        "registers": {"first": "0x55", "last": "0x6A", "count": len(data)},
        "bytes": list(data),
        "hex": data.hex(" ").upper(),
        "fields": values,
        "kept_from_chip": kept,
        "clipped": clipped,
        "units": {
            "acc": "1 mg per LSB (UNIT_SEL bit 0 = 1)",
            "mag": "1/16 uT per LSB",
            "gyr": "1/16 dps per LSB",
            "radius": "LSB of the same unit",
        },
        "write": "write in CONFIG mode (OPR_MODE 0); each value takes effect when its last byte "
        "is written",
        "note": "the chip applies offsets and radii only: the fit's scale and cross-axis terms "
        "are not part of the profile",
    }


def _in_range(
    field: str, sensor: str, radius: float, per_unit: float, clipped: list[str]
) -> np.ndarray:
    """A radius (LSB) within its register's range; one a little past it is clipped to it, and
    said in `clipped`; one far past it is refused, its counts being no BNO055's."""
    limit = RADIUS_RANGE[field]
    if abs(radius) > MISMATCH_RATIO * limit:
        unit = UNITS[sensor]
        raise CalibrationError(
            f"the {field.replace('_', ' ')} comes to {radius:.0f} LSB, far past the chip's "
            f"+-{limit}: the calibration's counts are not the BNO055's ({per_unit:g} per {unit} "
            "here), and its profile would be off by as much; write a calibration recorded from "
            f"the chip, or give the log's counts (import --units {sensor}=N) and replay it"
        )
    if abs(radius) > limit:
        clipped.append(f"the {field.replace('_', ' ')} from {radius:.0f} to the chip's {limit} LSB")
        return np.array([np.sign(radius) * limit])
    return np.array([radius])


def _offset_in_range(field: str, sensor: str, offset: np.ndarray, per_unit: float) -> None:
    """Refuse an offset (LSB) past its register's range, saying why it may be."""
    limit = OFFSET_RANGE[field]
    worst = int(np.argmax(np.abs(offset)))
    if abs(offset[worst]) <= limit:
        return
    unit = UNITS[sensor]
    said = (
        f"the {field.replace('_', ' ')} on {'xyz'[worst]} comes to {offset[worst]:.0f} LSB "
        f"({offset[worst] / BNO055_COUNTS[sensor]:.0f} {unit}), past the chip's +-{limit} "
        f"({limit / BNO055_COUNTS[sensor]:g} {unit}), so the chip cannot take it"
    )
    if sensor == "mag" and abs(offset[worst]) <= MISMATCH_RATIO * limit:
        raise CalibrationError(
            f"{said}: a magnet or steel that moves with the board? Move the sensor away from "
            "it and record again, or correct with the calibration file (export --format json "
            "or c-header) rather than the chip's profile"
        )
    raise CalibrationError(
        f"{said}: the calibration's counts are not the BNO055's ({per_unit:g} per {unit} "
        "here); write a calibration recorded from the chip, or give the log's counts (import "
        f"--units {sensor}=N) and replay it"
    )


def ros_yaml(calibration: Mapping[str, Any]) -> str:
    """imu_calib's accelerometer file [2]: `corrected = SM * raw - bias`, both in m/s^2.

    ROS drivers publish m/s^2, so SM and bias act on the nominally scaled reading
    `raw_mps2 = counts / counts_per_g * g0`: SM = counts_per_g * A, bias = -g0 * b.
    """
    A, b = _sensor(calibration, "accel", "imu_calib's YAML")
    counts_per_g = device_counts(calibration.get("device", {}))
    SM = counts_per_g["accel"] * A
    bias = -STANDARD_GRAVITY * b
    return "\n".join(
        [
            f"# tumblecal calibration: session {calibration['session']}, revision "
            f"{calibration['revision']}",
            "# imu_calib model: corrected = SM * raw - bias, raw and corrected in m/s^2",
            f"# (tumblecal's corrected = A @ counts + b with SM = {counts_per_g['accel']:g} A, "
            f"bias = -{STANDARD_GRAVITY} b)",
            "SM: [" + ", ".join(f"{v:.9g}" for v in SM.ravel()) + "]",
            "bias: [" + ", ".join(f"{v:.9g}" for v in bias) + "]",
            "",
        ]
    )
