"""The BNO055 profile's radii against the chip's register ranges: exact cases by hand."""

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
