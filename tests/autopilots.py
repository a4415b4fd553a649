"""ArduPilot's and PX4's own corrections, written from their code, for the tests to apply the
parameters tumblecal writes as each autopilot would."""

import numpy as np


def ardupilot_compass(values: dict, mag_mgauss: np.ndarray) -> np.ndarray:
    """AP_Compass_Backend::correct_field: the offsets added, the scale factor, then the
    symmetric matrix of DIA and ODI."""
    ofs = np.array([values[f"COMPASS_OFS_{a}"] for a in "XYZ"])
    dia = [values[f"COMPASS_DIA_{a}"] for a in "XYZ"]
    odi = [values[f"COMPASS_ODI_{a}"] for a in "XYZ"]
    matrix = np.array(
        [[dia[0], odi[0], odi[1]], [odi[0], dia[1], odi[2]], [odi[1], odi[2], dia[2]]]
    )
    return (values["COMPASS_SCALE"] * (mag_mgauss + ofs)) @ matrix.T


def px4_magnetometer(values: dict, mag_gauss: np.ndarray, n: int = 0) -> np.ndarray:
    """calibration::Magnetometer::Correct, before its rotation: `_scale * (data - _offset)`."""
    off = np.array([values[f"CAL_MAG{n}_{a}OFF"] for a in "XYZ"])
    scale = np.diag([values[f"CAL_MAG{n}_{a}SCALE"] for a in "XYZ"])
    for (i, j), axis in zip(((0, 1), (0, 2), (1, 2)), "XYZ", strict=True):
        scale[i, j] = scale[j, i] = values[f"CAL_MAG{n}_{axis}ODIAG"]
    return (mag_gauss - off) @ scale.T


def per_axis(values: dict, offset: str, scale: str, reading: np.ndarray) -> np.ndarray:
    """Both autopilots' accelerometer correction, `(accel - offset) * scale` axis by axis;
    `offset` and `scale` name the parameters with `{}` for the axis."""
    offsets = np.array([values[offset.format(a)] for a in "XYZ"])
    scales = np.array([values[scale.format(a)] for a in "XYZ"])
    return (reading - offsets) * scales


def qgc_rows(text: str) -> list[list[str]]:
    """QGroundControl's ParameterManager::readParametersFromStream: each line not starting
    with # split on tabs (system id, component, name, value, MAVLink type)."""
    return [line.split("\t") for line in text.splitlines() if not line.startswith("#")]
