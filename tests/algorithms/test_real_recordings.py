"""Real recordings: held against Magneto's published answer and against the other methods."""

import numpy as np
import pytest

from tests.real_data import MAGNETO, TUMBLES
from tumblecal.algorithms.foreign import parse_magneto_output
from tumblecal.algorithms.tables import read_table
from tumblecal.algorithms.tumble import TumbleOptions, fit_tumble


@pytest.mark.parametrize("sensor", sorted(MAGNETO))
def test_corrected_norms_agree_with_magneto(real_data, sensor: str) -> None:
    recording, answer = MAGNETO[sensor]
    folder = real_data / "icm20948-magneto"
    raw = read_table(folder / recording).data
    magneto = parse_magneto_output((folder / answer).read_text(), sensor)
    F = magneto.reference_magnitude
    # every sample, as Magneto fitted them
    ours = fit_tumble(raw, sensor, F, "counts", TumbleOptions(holdout=0, static_only=False))
    ratio = np.linalg.norm(ours.apply(raw), axis=1) / np.linalg.norm(magneto.apply(raw), axis=1) - 1
    assert 100 * np.sqrt(np.mean(ratio**2)) < 0.5


def test_magneto_output_is_read_as_printed(real_data) -> None:
    text = (real_data / "icm20948-magneto" / "cal_mag_1.lis").read_text()
    magneto = parse_magneto_output(text, "mag")
    assert magneto.reference_magnitude == 369.4
    np.testing.assert_allclose(magneto.A[0], [1.12823, -0.01142, 0.00980])
    np.testing.assert_allclose(-np.linalg.solve(magneto.A, magneto.b), [-156.70, -52.79, -141.07])


@pytest.mark.parametrize(("path", "sensor"), TUMBLES)
def test_default_validates_no_worse_than_the_plain_methods(
    real_data, path: str, sensor: str
) -> None:
    raw = read_table(real_data / path).data[:, :3]
    default = fit_tumble(raw, sensor, 1.0, "normalised")
    held = raw[default.rows["validation"]]  # the same samples for every method: still ones
    rms = {"default": default.metrics["validation"]["norm_rms_pct"]}
    for method in ("ils", "li-griffiths", "minmax"):
        result = fit_tumble(raw, sensor, 1.0, "normalised", TumbleOptions(method=method))
        norms = np.linalg.norm(result.apply(held), axis=1)
        rms[method] = 100 * np.sqrt(np.mean((norms - 1) ** 2))
    # within 1% of the best plain method on every recording (measured: at most 0.4% worse)
    assert rms["default"] <= min(rms["ils"], rms["li-griffiths"], rms["minmax"]) * 1.01, rms


@pytest.mark.parametrize(("path", "sensor"), TUMBLES)
def test_every_time_split_gives_a_calibration(real_data, path: str, sensor: str) -> None:
    # the blocks held out change with the seed; none may turn a good recording into a refusal
    raw = read_table(real_data / path).data[:, :3]
    for seed in range(20):
        result = fit_tumble(raw, sensor, 1.0, "normalised", TumbleOptions(seed=seed))
        assert "validation" in result.metrics, seed
        # a correction that shrinks the samples towards one point has a residual near zero too
        corrected = result.apply(raw)
        spread = np.linalg.norm(corrected - corrected.mean(axis=0), axis=1).mean()
        assert spread > 0.5, (seed, spread)


def test_clustered_still_samples_fall_back_to_every_sample(real_data) -> None:
    # in this split the still training samples all face one side
    raw = read_table(real_data / "ece167-bno055" / "AccelUncal.csv").data[:, :3]
    result = fit_tumble(raw, "accel", 1.0, "normalised", TumbleOptions(seed=36))
    assert not result.metrics["fit"]["static_only"]
    assert any("still holds gave no calibration" in w for w in result.warnings)
    assert result.metrics["drift"]["still_only"]  # its drift is still read at rest


def test_a_validation_part_without_still_samples_is_said(real_data) -> None:
    raw = read_table(real_data / "ece167-bno055" / "AccelUncal.csv").data[:, :3]
    result = fit_tumble(raw, "accel", 1.0, "normalised", TumbleOptions(seed=7))
    assert result.metrics["fit"]["static_only"]
    assert len(result.rows["validation"]) == result.split["validation_samples"]
    message = "only 0 of the 768 validation samples are still"
    assert any(w.startswith(message) for w in result.warnings), result.warnings


def test_a_recording_that_fits_no_ellipsoid_well_is_calibrated_and_called_poor(real_data) -> None:
    # the course's MagCal: the magnetometer after the student's correction, norms 130 to 625
    # counts; every geometric fit once slid to A -> 0 on it and the default refused it
    raw = read_table(real_data / "ece167-bno055" / "MagCal.csv").data[:, :3]
    result = fit_tumble(raw, "mag", 1.0, "normalised")
    corrected = result.apply(raw)
    assert np.linalg.norm(corrected - corrected.mean(axis=0), axis=1).mean() > 0.5
    assert result.metrics["validation"]["norm_rms_pct"] > 4.5
    assert any(w.startswith("validation norm RMS") for w in result.warnings)


@pytest.mark.parametrize(("path", "sensor"), TUMBLES)
def test_only_the_course_magnetometer_read_weaker_as_it_went(
    real_data, path: str, sensor: str
) -> None:
    # MagUncal's field fell by 15% in the second half (its radius per third: 443, 411 and 369
    # counts, fitted alone): something magnetic near the bench changed while it was recorded
    raw = read_table(real_data / path).data[:, :3]
    result = fit_tumble(raw, sensor, 1.0, "normalised")
    drifted = [w for w in result.warnings if "second half of the recording" in w]
    if path.endswith("MagUncal.csv"):
        assert result.metrics["drift"]["change_pct"] < -10
        assert drifted
        assert "weaker" in drifted[0]
    elif path.endswith("icm_20948_cal_acc.csv"):  # no sample still: an accelerometer's is unread
        assert result.metrics["drift"]["change_pct"] is None
        assert not drifted
    else:
        assert abs(result.metrics["drift"]["change_pct"]) < 3
        assert not drifted
