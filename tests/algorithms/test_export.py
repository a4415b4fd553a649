"""The BNO055 profile's radii and offsets against its registers' ranges: exact cases by hand."""

import numpy as np
import pytest

from tumblecal.algorithms.errors import CalibrationError
from tumblecal.algorithms.export import bno055_profile


def calibration(accel_counts_per_g: float = 1000.0, field_ut: float = 45.0) -> dict:
    """Spheres about the origin: the accelerometer's radius in counts is its counts per g, the
    magnetometer's 16 counts per uT times the field."""
    return {
        "session": "s",
        "revision": "0001",
        "sensors": {
            "accel": {"A": np.eye(3) / accel_counts_per_g, "b": [0, 0, 0],
                      "reference_magnitude": 1.0},
            "mag": {"A": np.eye(3) / 16, "b": [0, 0, 0], "reference_magnitude": field_ut},
            "gyro": {"A": np.eye(3) / 16, "b": [0, 0, 0], "reference_magnitude": None},
        },
    }  # fmt: skip


def test_radii_within_the_registers_ranges_are_written_as_fitted() -> None:
    profile = bno055_profile(calibration())
    assert profile["fields"]["acc_radius"] == [1000]  # the range's edge: 1 g at 1 mg per LSB
    assert profile["fields"]["mag_radius"] == [720]  # 45 uT at 16 per uT
    assert profile["clipped"] == []


def test_a_radius_a_little_past_its_range_is_clipped_to_it_and_said() -> None:
    profile = bno055_profile(calibration(field_ut=62.5))  # 1000 LSB, past the chip's 960
    assert profile["fields"]["mag_radius"] == [960]
    assert profile["bytes"][20:22] == list((960).to_bytes(2, "little"))
    assert profile["clipped"] == ["the mag radius from 1000 to the chip's 960 LSB"]


def test_counts_that_are_not_the_chips_are_refused() -> None:
    """An ICM-20948's 16384 counts per g, read as the BNO055's 1000: its profile's radius was
    written as 16384 LSB, and its offsets 16 times too large."""
    with pytest.raises(CalibrationError, match=r"acc radius comes to 16384 LSB, far past the "):
        bno055_profile(calibration(accel_counts_per_g=16384))
    with pytest.raises(
        CalibrationError, match=r"mag radius comes to 1280 LSB.*import --units mag="
    ):
        bno055_profile(calibration(field_ut=80.0))


def offset_by(sensor: str, axis: int, lsb: float) -> dict:
    """`calibration()` with the raw reading that corrects to zero moved `lsb` along `axis`."""
    result = calibration()
    A = np.asarray(result["sensors"][sensor]["A"])
    offset = np.zeros(3)
    offset[axis] = lsb
    result["sensors"][sensor]["b"] = list(-A @ offset)
    return result


def test_offsets_up_to_their_registers_ranges_are_written_as_fitted() -> None:
    """The ranges at the chip's default 4 g and 2000 dps: 4000 mg, 6400/16 uT, 32000/16 dps."""
    for field, sensor, limit in [
        ("acc_offset", "accel", 4000),
        ("mag_offset", "mag", 6400),
        ("gyr_offset", "gyro", 32000),
    ]:
        assert bno055_profile(offset_by(sensor, 1, -limit))["fields"][field] == [0, -limit, 0]


def test_an_offset_past_its_registers_range_is_refused_not_clipped() -> None:
    """A clipped offset would leave the rest of the bias in every reading the chip gives."""
    with pytest.raises(
        CalibrationError,
        match=r"mag offset on z comes to 7000 LSB \(438 uT\), past the chip's \+-6400 \(400 uT\)"
        r", so the chip cannot take it: a magnet or steel",
    ):
        bno055_profile(offset_by("mag", 2, 7000))
    # far past: counts that are not the chip's, as 16 per uT read where the log had 160
    with pytest.raises(CalibrationError, match=r"mag offset on x comes to -9000 LSB.*--units mag="):
        bno055_profile(offset_by("mag", 0, -9000))
    with pytest.raises(CalibrationError, match=r"acc offset on y comes to 5000 LSB \(5 g\), past"):
        bno055_profile(offset_by("accel", 1, 5000))
    with pytest.raises(CalibrationError, match=r"gyr offset on x comes to 40000 LSB \(2500 dps\)"):
        bno055_profile(offset_by("gyro", 0, 40000))
