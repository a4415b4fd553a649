"""A calibration applied to samples as they arrive: exact cases by hand."""

import numpy as np

from tumblecal.algorithms.live_check import LiveCheck

COLUMNS = ("t_s", "ax", "ay", "az", "mx", "my", "mz")


def calibration(revision: str = "0002") -> dict:
    """Counts to g at 1000 per g about a (10, 0, 0) offset; mag at 20 per uT, F 50 uT."""
    return {
        "revision": revision,
        "sensors": {
            "accel": {"A": np.eye(3) / 1000, "b": [-0.01, 0, 0], "unit": "g",
                      "reference_magnitude": 1.0},
            "mag": {"A": np.eye(3) / 20, "b": [0, 0, 0], "unit": "uT", "reference_magnitude": 50.0},
            "gyro": {"A": np.eye(3) / 16, "b": [0, 0, 0], "unit": "dps",
                     "reference_magnitude": None},
        },
    }  # fmt: skip


def rows(accel: np.ndarray, mag: np.ndarray) -> np.ndarray:
    return np.column_stack([np.arange(len(accel)) / 100.0, accel, mag])


def test_the_field_sensors_norm_error_is_the_rms_over_every_sample() -> None:
    check = LiveCheck.of(calibration())
    assert check is not None
    assert set(check.maps) == {"accel", "mag"}  # a rate has no field to check against
    assert "will be applied" in check.text()
    mag = np.array([[1100.0, 0, 0], [0, 900.0, 0]])  # 55 and 45 uT: +-10%
    check.add(rows(np.tile([10.0, 0, 1000], (2, 1)), mag), COLUMNS)
    assert np.isclose(check.rms_pct("mag"), 10.0)
    check.add(rows(np.tile([10.0, 0, 1000], (2, 1)), np.array([[0, 0, 1000.0]] * 2)), COLUMNS)
    assert np.isclose(check.rms_pct("mag"), np.sqrt(200 / 4))  # two of four off by 10%
    assert "|m| 50.000 uT (+0.00%)" in check.text()


def test_the_accelerometer_counts_its_still_samples_only() -> None:
    check = LiveCheck.of(calibration())
    assert check is not None
    still = np.tile([10.0, 0, 1010], (60, 1))  # a hold reading 1.01 g
    shaking = still + np.array([[0, 300.0, 0], [0, -300.0, 0]] * 30)  # +-0.3 g each sample
    for block in np.split(np.vstack([still, shaking, still]), 18):  # as blocks of 10 arrive
        check.add(rows(block, np.tile([0, 0, 1000.0], (10, 1))), COLUMNS)
    # a 25-sample window centred on each: a hold's samples within 12 of the shaking see it,
    # and the capture's first and last 12 have no whole window (yet)
    fit = check.maps["accel"]
    assert fit.samples == (60 - 12 - 12) + (60 - 12 - 12)
    assert np.isclose(check.rms_pct("accel"), 1.0)
    assert "accel 1.00% of 72 still" in check.text()


def test_a_noisy_sensors_holds_count_as_still_above_its_own_noise_floor() -> None:
    check = LiveCheck.of(calibration())
    assert check is not None
    rng = np.random.default_rng(0)
    hold = np.array([10.0, 0, 1000]) + rng.normal(0, 50, (400, 3))  # 5% of g on each axis
    for block in np.split(hold, 40):
        check.add(rows(block, np.tile([0, 0, 1000.0], (10, 1))), COLUMNS)
    # its windows spread 8.7% of g, over the 2.5% a quiet sensor's holds are held to
    assert check.maps["accel"].samples > 300
    assert 4 < check.rms_pct("accel") < 6


def test_a_pause_shorter_than_a_hold_is_not_counted_as_one() -> None:
    """As the fit's detector holds a still run to 0.2 s (20 samples at 100 Hz): a pause judged
    still for 15 samples is dropped, holds judged still for 36 and 30 count, though blocks of 10
    cut them all."""
    check = LiveCheck.of(calibration())
    assert check is not None
    shaking = np.tile([10.0, 0, 1000], (30, 1)) + np.array([[0, 300.0, 0], [0, -300.0, 0]] * 15)
    first = np.tile([10.0, 0, 1000], (60, 1))  # 1 g: the capture's first 12 have no window
    pause = np.tile([10.0, 0, 1020], (39, 1))  # 1.02 g: 39 - 24 = 15 windows all of it
    hold = np.tile([10.0, 0, 1010], (54, 1))  # 1.01 g: 54 - 24 = 30 of them
    accel = np.vstack([first, shaking, pause, shaking, hold, shaking])
    for block in np.array_split(accel, 26):
        check.add(rows(block, np.tile([0, 0, 1000.0], (len(block), 1))), COLUMNS)
    fit = check.maps["accel"]
    assert fit.samples == 36 + 30  # with the pause, 81 at 1.05%
    assert np.isclose(check.rms_pct("accel"), np.sqrt(30 / 66))  # 30 of them 1% off


def test_a_log_in_other_units_is_said_to_be_one() -> None:
    check = LiveCheck.of(calibration())
    assert check is not None
    check.add(rows(np.tile([10.0, 0, 1000], (2, 1)), np.array([[0, 0, 1000.0]] * 2)), COLUMNS)
    assert check.mismatches() == []  # 50 uT, as the fit's field
    check.add(rows(np.tile([10.0, 0, 1000], (6, 1)), np.array([[0, 0, 400.0]] * 6)), COLUMNS)
    # (2 x 1 + 6 x 0.4) / 8 = 0.55 of the field: past 1 / 1.25
    (said,) = check.mismatches()
    assert said.startswith("mag: the corrected magnitudes average 0.55 times the 50 uT ")


def test_a_sensor_turned_without_a_pause_has_no_still_sample() -> None:
    """As the fit's detector judges it: turned at 75 deg/s, its calmest windows are the turn,
    and half its samples counted as still against that floor."""
    check = LiveCheck.of(calibration())
    assert check is not None
    angle = np.radians(75) * np.arange(3000) / 100
    tilt = 0.55 * angle
    gravity = np.column_stack(
        [np.cos(angle) * np.cos(tilt), np.sin(angle) * np.cos(tilt), np.sin(tilt)]
    )
    accel = np.round(1000 * gravity + np.random.default_rng(7).normal(0, 10, gravity.shape))
    for block in np.split(accel, 60):
        check.add(rows(block, np.tile([0, 0, 1000.0], (len(block), 1))), COLUMNS)
    assert check.maps["accel"].samples == 0
