"""A simulated session's calibration exported for ArduPilot and PX4, read back by their ground
stations' readers and applied as each autopilot's own code applies it."""

import json

import numpy as np
from pymavlink.mavparm import MAVParmDict

from tests.autopilots import ardupilot_compass, per_axis, px4_magnetometer, qgc_rows
from tests.conftest import run_cli
from tumblecal.algorithms.ellipsoid import fibonacci_sphere
from tumblecal.algorithms.simulate import device_counts


def distortion_pct(corrected: np.ndarray, magnitude: float) -> float:
    return float(100 * np.sqrt(np.mean((np.linalg.norm(corrected, axis=1) / magnitude - 1) ** 2)))


def test_a_sessions_parameters_correct_its_sensors_as_its_calibration_file_does(tmp_path):
    where = ("--sessions-dir", str(tmp_path / "s"))
    made = run_cli("simulate", "session", "--seed", "5", "--label", "sim", *where)
    assert made.returncode == 0, made.stderr
    (folder,) = (tmp_path / "s").iterdir()
    truth = json.loads((folder / "truth.json").read_text())["sensors"]
    calibration = json.loads((folder / "calibration.json").read_text())
    out = {name: tmp_path / f"sim.{name}" for name in ("ardupilot", "px4")}
    for name, path in out.items():
        result = run_cli("export", "sim", "--format", name, "-o", str(path), *where)
        assert result.returncode == 0, result.stderr
        assert f"wrote {name} of" in result.stdout
        assert "stay in the calibration file" in result.stdout  # the notes are said
    ardupilot = MAVParmDict()
    assert ardupilot.load(str(out["ardupilot"]))
    px4 = {row[2]: float(row[3]) for row in qgc_rows(out["px4"].read_text())}

    # noise-free readings of the simulated magnetometer in every direction
    mag, counts = truth["mag"], device_counts(calibration["device"])
    F = mag["reference_magnitude"]
    reading_ut = (F * fibonacci_sphere(2000)) @ np.array(mag["D"]).T + np.array(mag["B"]) * F
    fit = calibration["sensors"]["mag"]
    reference = fit["reference_magnitude"]
    own = distortion_pct(reading_ut * counts["mag"] @ np.array(fit["A"]).T + fit["b"], reference)
    left = {
        "ardupilot": distortion_pct(ardupilot_compass(ardupilot, reading_ut * 10), reference * 10),
        "px4": distortion_pct(px4_magnetometer(px4, reading_ut / 100), reference / 100),
    }
    uncalibrated = distortion_pct(reading_ut, reference)
    for name, pct in left.items():
        assert abs(pct - own) < 1e-3, (name, pct, own)  # float32 parameters, the same fit
    assert own < 1.0 < 10 < uncalibrated, (own, uncalibrated)

    # the accelerometer, scaled axis by axis: the fit's cross-axis terms left out
    accel = truth["accel"]
    reading_g = fibonacci_sphere(2000) @ np.array(accel["D"]).T + np.array(accel["B"])
    fit = calibration["sensors"]["accel"]
    own = distortion_pct(reading_g * counts["accel"] @ np.array(fit["A"]).T + fit["b"], 1.0)
    ap = per_axis(ardupilot, "INS_ACCOFFS_{}", "INS_ACCSCAL_{}", reading_g * 9.80665)
    qgc = per_axis(px4, "CAL_ACC0_{}OFF", "CAL_ACC0_{}SCALE", reading_g * 9.80665)
    for corrected in (ap, qgc):
        per_axis_left = distortion_pct(corrected, 9.80665)
        assert own < per_axis_left < distortion_pct(reading_g, 1.0) / 3, (own, per_axis_left)

    # the gyroscope's offset, the holds' bias, in rad/s
    bias_rps = np.radians(truth["gyro"]["bias_dps"])
    np.testing.assert_allclose([ardupilot[f"INS_GYROFFS_{a}"] for a in "XYZ"], bias_rps,
                               atol=0.002)  # fmt: skip
    np.testing.assert_allclose([px4[f"CAL_GYRO0_{a}OFF"] for a in "XYZ"], bias_rps, atol=0.002)


def test_an_instance_the_autopilot_lacks_is_refused_in_one_line(tmp_path) -> None:
    where = ("--sessions-dir", str(tmp_path / "s"))
    assert run_cli("simulate", "session", "--label", "sim", *where).returncode == 0
    out = tmp_path / "x.param"
    refused = run_cli("export", "sim", "--format", "ardupilot", "--instance", "0", "-o",
                      str(out), *where)  # fmt: skip
    assert refused.returncode == 1
    assert refused.stderr.strip().splitlines() == [
        "tumblecal: error: ArduPilot numbers its sensors 1 to 3, not 0: give --instance in its "
        "numbering"
    ]
    assert not out.exists()
    second = run_cli("export", "sim", "--format", "px4", "--instance", "1", "--vehicle-id", "3",
                     "-o", "-", *where)  # fmt: skip
    assert second.returncode == 0, second.stderr
    rows = qgc_rows(second.stdout)
    assert {row[0] for row in rows} == {"3"}
    assert {row[2][: row[2].index("_", 4)] for row in rows} == {"CAL_MAG1", "CAL_ACC1", "CAL_GYRO1"}


def test_the_flags_of_another_format_are_refused(tmp_path) -> None:
    for flags, said in (
        (("--format", "json", "--instance", "2"), "--instance is for --format ardupilot or px4"),
        (("--format", "ardupilot", "--vehicle-id", "2"), "--vehicle-id is for --format px4"),
        (("--format", "c-header", "--library", "pjrc"), "--library is for --format motioncal"),
    ):
        refused = run_cli("export", "any", *flags, "-o", str(tmp_path / "x"))
        assert refused.returncode == 1
        assert said in refused.stderr
        assert not (tmp_path / "x").exists()
