"""ArduPilot's and PX4's calibration parameters, against sensors of known distortion, corrected
as each autopilot's own code corrects them, and read back as their ground stations read them."""

import numpy as np
import pytest
from pymavlink.mavparm import MAVParmDict
from scipy.spatial.transform import Rotation

from tests.autopilots import ardupilot_compass, per_axis, px4_magnetometer, qgc_rows
from tumblecal.algorithms.autopilot import (
    ARDUPILOT,
    PX4,
    autopilot_parameters,
    calibration_comments,
    parameter_file,
    parameter_value,
    vehicle_maps,
)
from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.simulate import BNO055_COUNTS

G0 = 9.80665
SOFT = np.array([[1.08, 0.03, -0.02], [0.03, 0.95, 0.01], [-0.02, 0.01, 1.02]])
HARD_UT = np.array([12.0, -30.0, 5.5])
FIELD_UT = 48.0
ACCEL_D = np.diag([1.02, 0.99, 1.01])
ACCEL_BIAS_G = np.array([0.03, -0.02, 0.05])
GYRO_BIAS_DPS = np.array([0.5, -0.3, 0.2])


def calibration_of(mag_D=SOFT, mag_h_ut=HARD_UT, accel_D=ACCEL_D, gyro=True) -> dict:
    """A calibration file's dict whose fits are the exact inverses of known sensors read in
    the BNO055's counts: `raw = counts * (D @ value + bias)`."""

    def exact(D: np.ndarray, bias: np.ndarray, sensor: str) -> dict:
        inverse = np.linalg.inv(D)
        return {"A": (inverse / BNO055_COUNTS[sensor]).tolist(), "b": (-inverse @ bias).tolist()}

    sensors = {
        "mag": {**exact(mag_D, mag_h_ut, "mag"), "reference_magnitude": FIELD_UT},
        "accel": {**exact(accel_D, ACCEL_BIAS_G, "accel"), "reference_magnitude": 1.0},
    }
    if gyro:
        sensors["gyro"] = exact(np.eye(3), GYRO_BIAS_DPS, "gyro")
    return {"session": "s", "revision": "0001", "created_utc": "t", "device": {},
            "sensors": sensors}  # fmt: skip


def directions(n: int = 300) -> np.ndarray:
    return Rotation.random(n, random_state=3).apply([1.0, 0.0, 0.0])


def test_each_autopilot_corrects_a_symmetric_magnetometer_to_the_field() -> None:
    field_ut = FIELD_UT * directions()
    reading_ut = field_ut @ SOFT.T + HARD_UT
    calibration = calibration_of()
    ardupilot = autopilot_parameters(calibration, ARDUPILOT).values()
    corrected = ardupilot_compass(ardupilot, reading_ut * 10)  # the driver's mGauss
    np.testing.assert_allclose(corrected, field_ut * 10, atol=1e-9)
    np.testing.assert_allclose(ardupilot["COMPASS_OFS_X"], -HARD_UT[0] * 10)
    # its calibrator's split: the matrix of size 1, the field's size in COMPASS_SCALE
    dia = [ardupilot[f"COMPASS_DIA_{a}"] for a in "XYZ"]
    assert ardupilot["COMPASS_SCALE"] == pytest.approx(np.cbrt(1 / np.linalg.det(SOFT)))
    assert 0.9 < min(dia) < max(dia) < 1.1
    px4 = autopilot_parameters(calibration, PX4).values()
    np.testing.assert_allclose(px4_magnetometer(px4, reading_ut / 100), field_ut / 100, atol=1e-12)
    np.testing.assert_allclose(px4["CAL_MAG0_XOFF"], HARD_UT[0] / 100)


def test_the_accelerometer_and_gyroscope_go_as_offsets_and_scales_per_axis() -> None:
    gravity_g = directions()
    reading_mss = (gravity_g @ ACCEL_D.T + ACCEL_BIAS_G) * G0
    for autopilot, offset, scale, gyro in (
        (ARDUPILOT, "INS_ACCOFFS_{}", "INS_ACCSCAL_{}", "INS_GYROFFS_{}"),
        (PX4, "CAL_ACC0_{}OFF", "CAL_ACC0_{}SCALE", "CAL_GYRO0_{}OFF"),
    ):
        parameters = autopilot_parameters(calibration_of(), autopilot)
        values = parameters.values()
        corrected = per_axis(values, offset, scale, reading_mss)
        np.testing.assert_allclose(corrected, gravity_g * G0, atol=1e-9)
        np.testing.assert_allclose(
            [values[gyro.format(a)] for a in "XYZ"], np.radians(GYRO_BIAS_DPS), atol=1e-12
        )
        assert parameters.sensors == ("mag", "accel", "gyro")
        assert any("cross-axis terms (up to 0.00% here)" in note for note in parameters.notes)
    assert any("INS_GYR_CAL is 0" in note for note in autopilot_parameters(
        calibration_of(), ARDUPILOT).notes)  # fmt: skip


def test_an_accelerometers_cross_axis_terms_are_left_out_and_said() -> None:
    skewed = ACCEL_D + np.array([[0, 0.01, 0], [0.01, 0, 0], [0, 0, 0]])
    notes = autopilot_parameters(calibration_of(accel_D=skewed), PX4).notes
    cross = 100 * np.max(np.abs(np.linalg.inv(skewed) - np.diag(np.diag(np.linalg.inv(skewed)))))
    assert any(f"(up to {cross:.2f}% here)" in note for note in notes), notes
    assert round(cross, 2) > 0.9


def test_each_instance_has_its_autopilots_own_spelling() -> None:
    names = set(autopilot_parameters(calibration_of(), ARDUPILOT, 2).values())
    assert {"COMPASS_OFS2_X", "COMPASS_DIA2_Y", "COMPASS_ODI2_Z", "COMPASS_SCALE2",
            "INS_ACC2OFFS_X", "INS_ACC2SCAL_Z", "INS_GYR2OFFS_Y"} <= names  # fmt: skip
    assert "INS_GYROFFS_X" in autopilot_parameters(calibration_of(), ARDUPILOT, 1).values()
    px4 = set(autopilot_parameters(calibration_of(), PX4, 3).values())
    assert {"CAL_MAG3_XOFF", "CAL_MAG3_YSCALE", "CAL_MAG3_ZODIAG", "CAL_ACC3_XOFF",
            "CAL_ACC3_ZSCALE", "CAL_GYRO3_YOFF"} <= px4  # fmt: skip
    assert len(px4) == 9 + 6 + 3  # PX4 has no field scale
    for autopilot, wrong in ((ARDUPILOT, 0), (ARDUPILOT, 4), (PX4, 4)):
        with pytest.raises(CalibrationError, match="give --instance in its numbering"):
            autopilot_parameters(calibration_of(), autopilot, wrong)


def test_a_sensor_the_calibration_lacks_is_left_to_the_vehicle() -> None:
    parameters = autopilot_parameters(calibration_of(gyro=False), ARDUPILOT)
    assert not any("GYR" in name for name in parameters.values())
    text = parameter_file(parameters, calibration_comments(calibration_of(gyro=False), parameters))
    assert "# the vehicle keeps its own gyro" in text


def test_what_the_parameters_cannot_carry_is_refused() -> None:
    turned = calibration_of()
    turned["sensors"]["mag"]["details"] = {"axes": "x, -y, -z"}
    with pytest.raises(CalibrationError, match=r"orientation on the vehicle \(COMPASS_ORIENT\)"):
        autopilot_parameters(turned, ARDUPILOT)
    with pytest.raises(CalibrationError, match=r"orientation on the vehicle \(CAL_MAG2_ROT\)"):
        autopilot_parameters(turned, PX4, 2)
    quarter = Rotation.from_rotvec([0, 0, np.pi / 2]).as_matrix()
    with pytest.raises(CalibrationError, match=r"turns its axes by 90\.0 deg"):
        autopilot_parameters(calibration_of(mag_D=SOFT @ quarter), PX4)
    # fitted to the BNO055's 16 counts per uT, stated as MotionCal's 10
    stated = {**calibration_of(), "device": {"counts_per_unit": {"mag": 10.0}}}
    with pytest.raises(CalibrationError, match=r"counts are not the board's \(10 per uT"):
        autopilot_parameters(stated, ARDUPILOT)


def test_values_are_written_as_the_float32_the_autopilot_holds() -> None:
    assert parameter_value(0.1) == "0.1"
    assert parameter_value(-120.0) == "-120"
    assert parameter_value(1.5e-6) == "0.0000015"  # no exponent form
    assert np.float32(float(parameter_value(1 / 3))) == np.float32(1 / 3)


def test_an_ardupilot_file_loads_in_mavproxy_and_mission_planner(tmp_path) -> None:
    calibration = calibration_of()
    parameters = autopilot_parameters(calibration, ARDUPILOT)
    path = tmp_path / "tumblecal.param"
    path.write_text(parameter_file(parameters, calibration_comments(calibration, parameters)))
    loaded = MAVParmDict()
    assert loaded.load(str(path))  # MAVProxy's own reader
    assert set(loaded) == set(parameters.values())
    for name, value in parameters.values().items():
        assert loaded[name] == pytest.approx(value, rel=1e-6)
    # Mission Planner's loadParamFile: it skips lines that start with #, and takes a line
    # that splits into exactly two items on space, comma and tab; one with NOTE: pops up
    text = path.read_text()
    assert "NOTE:" not in text
    taken = [line.replace(",", " ").split() for line in text.splitlines()
             if not line.startswith("#")]  # fmt: skip
    assert all(len(items) == 2 for items in taken)
    assert len(taken) == len(parameters.parameters)


def test_a_px4_file_is_the_one_qgroundcontrol_loads() -> None:
    calibration = calibration_of()
    parameters = autopilot_parameters(calibration, PX4, 1)
    text = parameter_file(parameters, calibration_comments(calibration, parameters), vehicle_id=7)
    assert text.startswith("# Onboard parameters for Vehicle 7\n")
    # the system id is the vehicle's, or QGroundControl refuses the file
    rows = qgc_rows(text)
    assert all(len(row) == 5 for row in rows)
    assert {(row[0], row[1], row[4]) for row in rows} == {("7", "1", "9")}  # REAL32
    read = {row[2]: float(row[3]) for row in rows}
    assert read == pytest.approx(parameters.values(), rel=1e-6)


def test_offsets_past_ardupilots_pre_arm_limit_are_said() -> None:
    near = autopilot_parameters(calibration_of(), ARDUPILOT)  # 33 uT: 330 mGauss
    assert not any("COMPASS_OFFS_MAX" in note for note in near.notes)
    magnet = np.array([150.0, -100.0, 60.0])  # uT: 1900 mGauss long
    far = autopilot_parameters(calibration_of(mag_h_ut=magnet), ARDUPILOT, 2)
    assert any(
        "COMPASS_OFS2 is 1900 mGauss long, past 1800, ArduPilot's default COMPASS_OFFS_MAX" in note
        for note in far.notes
    ), far.notes
    assert not any("COMPASS_OFFS_MAX" in n for n in autopilot_parameters(
        calibration_of(mag_h_ut=magnet), PX4).notes)  # fmt: skip


def test_a_vehicles_parameters_read_back_as_the_calibration_they_came_from() -> None:
    calibration = calibration_of()
    counts = {sensor: BNO055_COUNTS[sensor] for sensor in ("accel", "mag", "gyro")}
    for autopilot, instance in ((ARDUPILOT, 2), (PX4, 1)):
        values = autopilot_parameters(calibration, autopilot, instance).values()
        maps = vehicle_maps(values, autopilot, instance, counts)
        assert set(maps) == {"mag", "accel", "gyro"}
        for sensor, (A, b) in maps.items():
            fit = calibration["sensors"][sensor]
            # the exact sensors' fits are symmetric and, for the accelerometer, diagonal
            np.testing.assert_allclose(A, fit["A"], rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(b, fit["b"], rtol=1e-12, atol=1e-12)
    values = autopilot_parameters(calibration, ARDUPILOT).values()
    unscaled = {**values, "COMPASS_SCALE": 0.0}  # ArduPilot's default: not applied
    A, _ = vehicle_maps(unscaled, ARDUPILOT, 1, counts)["mag"]
    np.testing.assert_allclose(A * values["COMPASS_SCALE"], calibration["sensors"]["mag"]["A"])
    partial = {name: v for name, v in values.items() if not name.startswith("INS_GYR")}
    assert set(vehicle_maps(partial, ARDUPILOT, 1, counts)) == {"mag", "accel"}
